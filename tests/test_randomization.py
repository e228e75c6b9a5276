"""Domain randomization, its curriculum, the noise and the ablation switches
(paper Sec. "Experiment Setup" and "Ablation Studies")."""

import json
import types

from dm_control import composer
from dm_control import mjcf
import numpy as np
import pytest

from dexdlo_suite import dlo as dlo_module
from dexdlo_suite import environment
from dexdlo_suite import randomization as rnd
from dexdlo_suite import rewards
from dexdlo_suite import suite
from dexdlo_suite.tasks import grab
from dexdlo_suite.tasks import observations
from dexdlo_suite.tasks import placement

FULL_OBSERVATION_SIZE = 393
# Paper Table "DLO parameter randomization range" and "Hand-DLO Placement",
# written out here independently of the module under test.
PAPER_TABLE = {
    'radius': (0.017, 0.023), 'length': (1.35, 1.55), 'mass': (0.225, 0.275),
    'friction': (0.3, 0.7),
}
PAPER_STIFFNESS = {'soft': (0.015, 0.025), 'medium': (0.15, 0.25),
                   'stiff': (1.5, 2.5)}
DLO_FIELDS = ('radius', 'length', 'mass', 'friction', 'stiffness')


def _load(task='grab_right', seed=0, **task_kwargs):
  return suite.load('dexdlo', task, task_kwargs=task_kwargs,
                    environment_kwargs={'random_state': seed})


def _draws(successes, stiffness_type='medium', n=400, seed=0):
  random_state = np.random.RandomState(seed)
  fraction = rnd.range_fraction(successes)
  return [rnd.PAPER_RANGES.sample_dlo(random_state, fraction, stiffness_type)
          for _ in range(n)]


def _obs_size(env):
  return sum(int(np.prod(v.shape)) for v in env.observation_spec().values())


# --- The schedule (pure). ---


def test_range_fraction_schedule():
  assert [rnd.range_fraction(n) for n in (0, 5, 10)] == [0.0, 0.0, 0.0]
  assert rnd.range_fraction(55) == pytest.approx(0.5)
  assert rnd.range_fraction(100) == 1.0
  assert rnd.range_fraction(1000) == 1.0
  fractions = [rnd.range_fraction(n) for n in range(10, 101)]
  np.testing.assert_allclose(np.diff(fractions), 1 / 90)


def test_noise_fraction_schedule():
  assert rnd.noise_fraction(0) == rnd.noise_fraction(9) == 0.0
  assert rnd.noise_fraction(10) == pytest.approx(0.01)
  assert rnd.noise_fraction(60) == pytest.approx(0.01 + 0.99 * 0.5)
  assert rnd.noise_fraction(110) == pytest.approx(1.0)
  assert rnd.noise_fraction(500) == 1.0
  fractions = [rnd.noise_fraction(n) for n in range(10, 111)]
  np.testing.assert_allclose(np.diff(fractions), 0.99 / 100)


def test_weight_schedule():
  assert rnd.weight_mass(0) == pytest.approx(0.01)
  assert rnd.weight_mass(1) == pytest.approx(0.02)
  assert rnd.weight_mass(20) == pytest.approx(0.21)
  assert rnd.weight_mass(39) == pytest.approx(0.4)
  assert rnd.weight_mass(40) == rnd.weight_mass(1000) == 0.4
  masses = [rnd.weight_mass(n) for n in range(60)]
  assert all(0 < m <= 0.4 for m in masses)
  assert np.all(np.diff(masses) >= 0)


@pytest.mark.parametrize('bad', [-1, 2.5, '3', True, None])
def test_invalid_success_counts_raise(bad):
  with pytest.raises(ValueError, match='integer >= 0'):
    rnd.range_fraction(bad)
  with pytest.raises(ValueError, match='integer >= 0'):
    rnd.CurriculumState(bad)


# --- Draws (pure). ---


@pytest.mark.parametrize('stiffness_type', sorted(PAPER_STIFFNESS))
def test_draws_stay_inside_the_table_at_every_count(stiffness_type):
  table = dict(PAPER_TABLE, stiffness=PAPER_STIFFNESS[stiffness_type])
  for successes in range(0, 160, 7):
    for draw in _draws(successes, stiffness_type, n=50, seed=successes):
      for field in DLO_FIELDS:
        low, high = table[field]
        assert low - 1e-12 <= getattr(draw, field) <= high + 1e-12, (
            successes, field)


def test_nothing_varies_below_ten_successes():
  centres = rnd.DLOParameters(
      radius=0.020, length=1.45, mass=0.250, friction=0.5, stiffness=0.2)
  for successes in range(11):
    random_state = np.random.RandomState(0)
    before = random_state.get_state()[1].copy()
    fraction = rnd.range_fraction(successes)
    assert rnd.PAPER_RANGES.sample_dlo(random_state, fraction,
                                       'medium') == centres
    offset = rnd.PAPER_RANGES.hand_base_offset.sample(random_state, fraction,
                                                      size=3)
    np.testing.assert_array_equal(offset, np.zeros(3))
    # No random numbers are drawn: the rest of the episode is unchanged.
    np.testing.assert_array_equal(random_state.get_state()[1], before)


def test_spread_grows_with_the_count_and_is_full_at_100():
  def spread(successes):
    draws = _draws(successes, n=2000)
    return {f: np.ptp([getattr(d, f) for d in draws]) for f in DLO_FIELDS}

  table = dict(PAPER_TABLE, stiffness=PAPER_STIFFNESS['medium'])
  spreads = [spread(n) for n in (20, 50, 80, 100, 1000)]
  for field in DLO_FIELDS:
    values = [s[field] for s in spreads]
    assert values[0] < values[1] < values[2] < values[3], field
    full = table[field][1] - table[field][0]
    assert values[3] == pytest.approx(full, rel=0.01), field
    assert values[4] == pytest.approx(full, rel=0.01), field
  low, high = rnd.PAPER_RANGES.radius.bounds(rnd.range_fraction(100))
  assert (low, high) == pytest.approx(PAPER_TABLE['radius'])


def test_same_seed_and_count_give_the_same_draws():
  assert _draws(50, seed=3) == _draws(50, seed=3)
  assert _draws(50, seed=3) != _draws(50, seed=4)
  assert _draws(50, seed=3) != _draws(70, seed=3)


def test_noise_sigmas_are_the_papers():
  assert rnd.OBSERVATION_NOISE_SIGMA == pytest.approx({
      'hand_joint_positions': 0.02, 'hand_joint_velocities': 0.02,
      'dlo_keypoint_positions': 0.010, 'fingertip_positions': 0.003})
  assert rnd.ACTION_NOISE_SIGMA == 0.1
  assert set(rnd.OBSERVATION_NOISE_SIGMA) <= set(observations.OBSERVATION_NAMES)


@pytest.mark.parametrize('kwargs, match', [
    (dict(radius=rnd.Range(0.002, 0.003)), 'radius .* above 0'),
    (dict(length=rnd.Range(0.05, 0.10)), 'length .* above 0'),
    (dict(mass=rnd.Range(0.0, 0.0)), 'mass .* above 0'),
    (dict(friction=rnd.Range(0.1, 0.2)), 'friction .* above 0'),
    (dict(radius=rnd.Range(0.030, 0.003)), 'too thick'),
    (dict(stiffness={'soft': rnd.Range(0.02, 0.05)}), 'missing'),
    (dict(stiffness={'soft': rnd.Range(0.02, 0.05),
                     'medium': rnd.Range(0.2, 0.05),
                     'stiff': rnd.Range(2, 0.5)}), 'soft stiffness'),
])
def test_ranges_outside_physical_limits_raise(kwargs, match):
  with pytest.raises(ValueError, match=match):
    rnd.Ranges(**kwargs)


def test_invalid_range_and_fraction_raise():
  with pytest.raises(ValueError, match='half-width must be >= 0'):
    rnd.Range(0.02, -0.001)
  with pytest.raises(ValueError, match='finite'):
    rnd.Range(float('nan'), 0.1)
  with pytest.raises(ValueError, match=r'in \[0, 1\]'):
    rnd.PAPER_RANGES.radius.bounds(1.5)


# --- The curriculum state. ---


def test_curriculum_state_round_trips():
  state = rnd.CurriculumState(successes=42)
  restored = rnd.CurriculumState.from_dict(json.loads(json.dumps(
      state.to_dict())))
  assert restored == state and restored.successes == 42
  assert restored.range_fraction == rnd.range_fraction(42)
  with pytest.raises(ValueError, match="Unknown CurriculumState fields"):
    rnd.CurriculumState.from_dict({'successes': 1, 'episodes': 3})


def test_task_counts_its_successes_and_state_round_trips():

  class XStartsAtGoal(grab.Grab):

    def _sample_goal(self, physics, random_state):
      return self.step_keypoints(physics)[self.config.controlled_keypoint]

  task = XStartsAtGoal(grab.default_config(grab.RIGHT_KEYPOINT),
                       initial_successes=7)
  env = environment.Environment(task, strip_singleton_obs_buffer_dim=True,
                                recompile_mjcf_every_episode=False)
  assert task.successes == 7 and task.curriculum_state.successes == 7
  for episode in range(2):
    env.reset()
    step = None
    for _ in range(6):
      step = env.step(np.zeros(20))
    assert step.last() and task.success
    assert task.successes == 8 + episode
  saved = task.curriculum_state.to_dict()
  task.curriculum_state = rnd.CurriculumState(0)
  assert task.successes == 0
  task.curriculum_state = rnd.CurriculumState.from_dict(saved)
  assert task.successes == 9
  # A copy: changing it does not change the task.
  copy = task.curriculum_state
  copy.successes = 500
  assert task.successes == 9
  with pytest.raises(ValueError, match='CurriculumState'):
    task.curriculum_state = {'successes': 3}


def test_negative_initial_successes_raise():
  with pytest.raises(ValueError, match='integer >= 0'):
    grab.Grab(grab.default_config(grab.RIGHT_KEYPOINT), initial_successes=-1)


# --- The environment: model changes, placement, noise. ---


@pytest.mark.parametrize('recompile', [False, True])
def test_a_new_dlo_is_in_the_compiled_model(recompile):
  # Without recompiling every episode, one physics is compiled at the first
  # reset and its model updated in place when the DLO changes
  # (tests/test_reshape.py shows it is the recompiled model, bit for bit).
  env = suite.load('dexdlo', 'grab_right', task_kwargs={'initial_successes': 5},
                   environment_kwargs={'random_state': 0,
                                       'recompile_mjcf_every_episode':
                                       recompile})
  env.reset()
  physics = [env.physics]
  env.task.curriculum_state = rnd.CurriculumState(100)
  radii = set()
  for _ in range(3):
    env.reset()
    drawn, dlo = env.task.dlo_parameters, env.task.dlo
    physics.append(env.physics)
    radii.add(drawn.radius)
    capsules = env.physics.bind(dlo.capsules)
    np.testing.assert_allclose(capsules.size[:, 0], drawn.radius)
    assert np.sum(env.physics.bind(dlo.bodies).mass) == pytest.approx(
        drawn.mass)
    np.testing.assert_allclose(env.physics.bind(dlo.joints).stiffness,
                               drawn.stiffness)
    np.testing.assert_allclose(capsules.friction[:, 0], drawn.friction)
  assert len(radii) == 3
  # Back below 10 successes: the centre of the ranges again.
  env.task.curriculum_state = rnd.CurriculumState(0)
  env.reset()
  physics.append(env.physics)
  assert env.task.dlo.radius == dlo_module.RADIUS
  assert env.physics.bind(env.task.dlo.capsules).size[0, 0] == dlo_module.RADIUS
  distinct = len({id(p) for p in physics})
  assert distinct == (len(physics) if recompile else 1)


def test_new_length_keeps_the_placement_consistent():
  straight = rnd.Ranges(dlo_joint_angle=rnd.Range(0.0, 0.0),
                        hand_base_offset=rnd.Range(0.0, 0.0))
  env = _load(initial_successes=1000, ranges=straight)
  env.reset()
  task = env.task
  length = task.dlo_parameters.length
  assert length != dlo_module.LENGTH and task.dlo.length == length
  keypoints = task.step_keypoints(env.physics)
  np.testing.assert_allclose(np.linalg.norm(np.diff(keypoints, axis=0), axis=1),
                             length / dlo_module.NUM_KEYPOINTS, rtol=1e-9)
  placed = keypoints[task.config.placement_keypoint]
  np.testing.assert_allclose(placed, task.upper_palm_position()
                             + [0, 0, placement.DLO_START_HEIGHT], atol=1e-9)
  # The upper palm moves with the drawn radius (one radius beyond the
  # knuckles); the hand did not move.
  knuckle = env.physics.bind(task.hand.surface_site('ff_proximal')).xpos
  assert (task.upper_palm_position() - knuckle)[0] == pytest.approx(
      task.dlo.radius)


def test_placement_varies_within_its_range():
  env = _load(initial_successes=55)  # Half the full range.
  offsets = []
  for _ in range(4):
    env.reset()
    offsets.append(env.task.hand_base_offset)
    hand_frame = mjcf.get_attachment_frame(env.task.hand.mjcf_model)
    np.testing.assert_allclose(env.physics.bind(hand_frame).xpos, offsets[-1])
    quats = env.physics.bind(env.task.dlo.joints).qpos.reshape(-1, 4)
    angles = 2 * np.arccos(np.clip(np.abs(quats[:, 0]), 0, 1))
    assert np.all(angles <= 0.5 * 0.02 * np.sqrt(3) + 1e-9)
    assert np.any(angles > 0)
  offsets = np.array(offsets)
  assert np.all(np.abs(offsets) <= 0.5 * 0.04)
  assert len({tuple(o) for o in offsets}) == 4


@pytest.mark.parametrize('task_name', ['grab_left', 'pull', 'end_tip_control'])
def test_the_dlo_starts_at_the_same_place_on_a_shifted_hand(task_name):
  # The paper's "10 cm above the hand palm" holds in every episode: the
  # hand-base shift moves the DLO (an anchored one by its anchor), the
  # pulley and the weight with the hand.
  fixed = rnd.Ranges(dlo_joint_angle=rnd.Range(0.0, 0.0),
                     radius=rnd.Range(dlo_module.RADIUS, 0.0),
                     length=rnd.Range(dlo_module.LENGTH, 0.0))
  env = _load(task_name, initial_successes=1000, ranges=fixed)
  offsets, on_hand = [], []
  for _ in range(3):
    env.reset()
    task, physics = env.task, env.physics
    offsets.append(task.hand_base_offset)
    palm = task.palm_position(physics)
    placed = [task.step_keypoints(physics)[task.config.placement_keypoint]]
    if task_name == 'pull':
      placed += [physics.bind(task.pulley.string_site).xpos,
                 physics.bind(task.weight.hook_site).xpos]
    on_hand.append(np.concatenate([p - palm for p in placed]))
  assert np.linalg.norm(offsets[1] - offsets[0]) > 0.01
  np.testing.assert_allclose(on_hand, [on_hand[0]] * 3, atol=1e-9)


def test_randomize_false_and_below_ten_are_the_plain_task():
  actions = [np.full(20, 0.1 * i) for i in range(3)]

  def episode(**kwargs):
    env = _load('end_tip_control', seed=3, **kwargs)
    steps = [env.reset()] + [env.step(a) for a in actions]
    return env, [observations.by_name(env.task, s.observation)
                 for s in steps]

  plain_env, plain = episode(randomize=False, initial_successes=1000)
  assert plain_env.task.dlo_parameters.length == dlo_module.LENGTH
  assert plain_env.task.noise_fraction == 0.0
  _, early = episode(initial_successes=9)
  _, late = episode(initial_successes=1000)
  for first, second in zip(plain, early):
    for name in first:
      np.testing.assert_array_equal(first[name], second[name])
  assert not np.array_equal(plain[1]['dlo_keypoint_positions'],
                            late[1]['dlo_keypoint_positions'])


def test_same_seed_and_count_give_the_same_episode():
  def episode(seed):
    env = _load('bend', seed=seed, initial_successes=80)
    steps = [env.reset()] + [env.step(np.full(20, 0.05)) for _ in range(3)]
    return env.task.dlo_parameters, [s.observation for s in steps]

  (params_a, obs_a), (params_b, obs_b) = episode(1), episode(1)
  assert params_a == params_b
  for first, second in zip(obs_a, obs_b):
    for name in first:
      np.testing.assert_array_equal(first[name], second[name])
  assert episode(2)[0] != params_a


# Paper Table "Std of Gaussian Noise", sigma at 100 %: observations (rad,
# rad/s, m, m) and the action (rad).
PAPER_NOISE = {'hand_joint_positions': 0.02, 'hand_joint_velocities': 0.02,
               'dlo_keypoint_positions': 0.010, 'fingertip_positions': 0.003}
PAPER_ACTION_NOISE = 0.1


def _assert_sigma(samples, sigma, name):
  """The root mean square of zero-mean Gaussian `samples` is `sigma` within
  4 of its standard errors, sigma / sqrt(2 n)."""
  samples = np.concatenate(samples)
  bound = 4 * sigma / np.sqrt(2 * len(samples))
  rms = np.sqrt(np.mean(samples ** 2))
  assert abs(rms - sigma) < bound, (name, rms, sigma, bound, len(samples))


def test_noise_reaches_what_the_policy_sees_only():
  env = _load(initial_successes=1000)
  step = env.reset()
  task = env.task
  assert task.noise_fraction == 1.0
  spec = env.action_spec()
  # Every target at the middle of its range, and its noise measured where
  # neither the range nor the 0.4 rad change limit can clip it: on the
  # actuators whose range reaches 4 sigma beyond the target on both sides,
  # from the 10th step of an episode on (the first steps move the targets
  # from their initial values to the middle).
  action = (spec.minimum + spec.maximum) / 2
  wide = (spec.maximum - spec.minimum) / 2 >= 4 * PAPER_ACTION_NOISE
  errors = {name: [] for name in PAPER_NOISE}
  action_errors = []
  steps_in_episode = 0
  for _ in range(120):
    physics = env.physics  # A reset may compile a new one.
    hand = physics.bind(task.hand.joints)
    state = task.step_state
    truth = {
        'hand_joint_positions': hand.qpos,
        'hand_joint_velocities': hand.qvel,
        'dlo_keypoint_positions': state.keypoints,
        'fingertip_positions': state.fingertips,
    }
    observed = observations.by_name(task, step.observation)
    for name in errors:
      errors[name].append((observed[name] - truth[name]).ravel())
    if steps_in_episode >= 10:
      action_errors.append((observed['previous_action'] - action)[wide])
    # Noise-free: the reward and success use the true state.
    np.testing.assert_array_equal(state.keypoints,
                                  task.step_keypoints(physics))
    assert state.distance == pytest.approx(
        np.linalg.norm(state.keypoints[task.config.controlled_keypoint]
                       - task.goal))
    if step.last():
      step, steps_in_episode = env.reset(), 0
    else:
      step, steps_in_episode = env.step(action), steps_in_episode + 1
  for name, sigma in PAPER_NOISE.items():
    _assert_sigma(errors[name], sigma, name)
  # Action noise: the executed target is the action plus N(0, 0.1^2).
  assert wide.sum() >= 10
  _assert_sigma(action_errors, PAPER_ACTION_NOISE, 'action')


@pytest.mark.parametrize('task_name', ['grab_right', 'bend'])
def test_derived_observations_come_from_the_noisy_ones(task_name):
  """A robot sees noisy keypoints and fingertips and computes everything
  else from them: every derived observation agrees with the noisy keypoint
  observation, none with the true keypoints, so one observation does not
  give the exact keypoints back."""
  env = suite.load('dexdlo', task_name,
                   task_kwargs={'initial_successes': 1000},
                   environment_kwargs={'random_state': 0})
  step = env.reset()
  task = env.task
  for _ in range(3):
    step = env.step(np.full(20, 0.05))
  obs = observations.by_name(task, step.observation)
  truth = task.step_state
  keypoints = obs['dlo_keypoint_positions'].reshape(-1, 3)
  fingertips = obs['fingertip_positions'].reshape(-1, 3)
  palm = obs['palm_position']
  # The palm and the goal are exact (not in the paper's noise table).
  np.testing.assert_array_equal(palm, truth.palm)
  np.testing.assert_array_equal(obs['goal_position'], task.goal)
  # What the derived observations imply is the noisy keypoints, not the
  # true ones.
  implied = palm - obs['dlo_to_palm_vectors'].reshape(-1, 3)
  np.testing.assert_allclose(implied, keypoints, atol=1e-12)
  np.testing.assert_allclose(obs['dlo_to_palm_distances'],
                             np.linalg.norm(palm - keypoints, axis=-1))
  np.testing.assert_allclose(
      obs['dlo_to_fingertip_distances'],
      np.linalg.norm(fingertips[None] - keypoints[:, None], axis=-1).ravel())
  x = keypoints[task.config.controlled_keypoint]
  np.testing.assert_allclose(obs['keypoint_to_goal_vector'], task.goal - x)
  np.testing.assert_allclose(obs['keypoint_to_goal_distance'],
                             [task.goal_distance(x, task.goal)])
  # The true keypoints are about one sigma (10 mm) from every estimate
  # (75 samples: a standard error of 1 / sqrt(150) = 8 %, the bounds about
  # 4 of it).
  sigma = rnd.OBSERVATION_NOISE_SIGMA['dlo_keypoint_positions']
  for estimate in (keypoints, implied):
    error = np.std(estimate - truth.keypoints)
    assert 0.7 * sigma < error < 1.3 * sigma
  assert abs(obs['keypoint_to_goal_distance'][0] - truth.distance) > 1e-6


def test_no_noise_below_ten_successes():
  env = _load(initial_successes=9)
  env.reset()
  obs = observations.by_name(env.task, env.step(np.full(20, 0.05)).observation)
  np.testing.assert_array_equal(obs['previous_action'], np.full(20, 0.05))
  np.testing.assert_array_equal(obs['dlo_keypoint_positions'],
                                env.task.step_state.keypoints)


def test_a_plain_composer_environment_gives_the_suites_episodes():
  # The in-place update is the task's: composer.Environment without
  # recompiling gives what suite.load's environment gives.
  def run(make):
    env = make(grab.Grab(grab.default_config(grab.RIGHT_KEYPOINT),
                         initial_successes=100))
    record = []
    for _ in range(3):
      env.reset()
      record.append((env.task.dlo_parameters.radius,
                     env.physics.bind(env.task.dlo.capsules).size.copy(),
                     env.physics.data.qpos.copy()))
      for _ in range(5):
        record.append(env.step(np.zeros(20)).reward)
    return record
  plain = run(lambda task: composer.Environment(
      task, random_state=3, recompile_mjcf_every_episode=False,
      strip_singleton_obs_buffer_dim=True))
  ours = run(lambda task: environment.Environment(
      task, random_state=3, strip_singleton_obs_buffer_dim=True))
  assert len({radius for radius, *_ in plain[::6]}) == 3
  for a, b in zip(plain, ours):
    if isinstance(a, tuple):
      for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    else:
      assert a == b


def test_pull_weight_follows_the_curriculum():
  env = _load('pull', initial_successes=5)
  env.reset()
  assert env.task.weight_mass(env.physics) == pytest.approx(0.06)
  env.task.curriculum_state = rnd.CurriculumState(300)
  env.reset()
  assert env.task.weight_mass(env.physics) == pytest.approx(0.4)
  fixed = _load('pull', initial_successes=5, weight_mass=0.25)
  fixed.reset()
  assert fixed.task.weight_mass(fixed.physics) == pytest.approx(0.25)
  plain = _load('pull', randomize=False)
  plain.reset()
  assert plain.task.weight_mass(plain.physics) == pytest.approx(0.4)


# --- Ablations. ---


def test_observation_ablations_change_exactly_their_observables():
  full = _load(seed=1)
  full_step = observations.by_name(full.task, full.reset().observation)
  full_sizes = {k: int(np.prod(v.shape)) for k, v in observations.by_name(
      full.task, full.observation_spec()).items()}
  assert _obs_size(full) == FULL_OBSERVATION_SIZE
  expected_fewer = {('no_palm',): 103, ('no_joint_velocities',): 24,
                    ('nine_keypoints',): 192}
  for ablations, fewer in expected_fewer.items():
    env = _load(seed=1, observation_ablations=ablations)
    assert _obs_size(env) == FULL_OBSERVATION_SIZE - fewer, ablations
    step = env.reset()
    assert set(step.observation) == set(env.task.observation_names)
    for name, value in observations.by_name(env.task,
                                            step.observation).items():
      if ablations == ('nine_keypoints',) and name in (
          'dlo_keypoint_positions', 'dlo_to_palm_vectors',
          'dlo_to_palm_distances', 'dlo_to_fingertip_distances'):
        continue
      np.testing.assert_array_equal(value, full_step[name])
  nine = _load(seed=1, observation_ablations='nine_keypoints')
  step = observations.by_name(nine.task, nine.reset().observation)
  assert nine.task.observed_keypoints == (0, 3, 6, 9, 12, 15, 18, 21, 24)
  index = list(nine.task.observed_keypoints)
  np.testing.assert_array_equal(
      step['dlo_keypoint_positions'].reshape(-1, 3),
      full_step['dlo_keypoint_positions'].reshape(-1, 3)[index])
  np.testing.assert_array_equal(
      step['dlo_to_fingertip_distances'].reshape(9, 5),
      full_step['dlo_to_fingertip_distances'].reshape(25, 5)[
          index])
  np.testing.assert_array_equal(
      step['dlo_to_palm_distances'],
      full_step['dlo_to_palm_distances'][index])
  # The reward still uses every keypoint (X = P_2 is not observed).
  assert 2 not in index and len(nine.task.step_state.keypoints) == 25
  everything = _load(observation_ablations=observations.OBSERVATION_ABLATIONS)
  names = set(observations.by_name(everything.task,
                                   everything.observation_spec()))
  assert names == set(observations.OBSERVATION_NAMES) - {
      'palm_position', 'dlo_to_palm_vectors', 'dlo_to_palm_distances',
      'hand_joint_velocities'}
  assert _obs_size(everything) == (
      FULL_OBSERVATION_SIZE - 103 - 24 - 16 * (3 + 5)) == sum(
          full_sizes[n] for n in names) - 16 * (3 + 5)


@pytest.mark.parametrize('ablations, gated, disabled', [
    ((), True, True),
    (('no_controlled_gating',), False, True),
    (('no_disabled',), True, False),
    (('no_controlled_gating', 'no_disabled'), False, False),
])
def test_reward_ablations_on_a_constructed_state(ablations, gated, disabled):
  """The task's ablation settings reach `rewards.step_outcome`, which is
  run here on constructed states."""
  task = grab.Grab(grab.default_config(grab.RIGHT_KEYPOINT),
                   reward_ablations=ablations)
  assert task.reward_ablations == tuple(ablations)
  settings = dict(gated=gated, disabled_terms=disabled)

  def state(distance, controlled, is_disabled):
    # On the hand (5 cm from the palm), well above the floor.
    return types.SimpleNamespace(distance=distance, controlled=controlled,
                                 disabled=is_disabled, highest_keypoint=0.3,
                                 nearest_palm=0.05)

  start = rewards.EpisodeStatus()
  # X moves 0.1 m closer to G without being controlled, in the disabled
  # state.
  status = rewards.step_outcome(state(0.5, False, True),
                                state(0.4, False, True), start, task.config,
                                **settings)
  assert status.reward_terms['reach'] == pytest.approx(
      0.0 if gated else 10.0)
  assert status.reward_terms['disabled'] == (-1.0 if disabled else 0.0)
  # Moving away is always paid.
  status = rewards.step_outcome(state(0.4, False, True),
                                state(0.5, False, True), start, task.config,
                                **settings)
  assert status.reward_terms['reach'] == pytest.approx(-10.0)
  # Disabled for more than 50 steps fails only with r_disabled's condition.
  status = start
  for _ in range(51):
    assert not status.failure
    status = rewards.step_outcome(state(0.5, True, True),
                                  state(0.5, True, True), status,
                                  task.config, **settings)
  assert status.failure == disabled
  assert status.failure_reason == ('disabled_too_long' if disabled else None)


def test_unknown_ablation_names_raise():
  with pytest.raises(ValueError, match='no_controlled_gating'):
    _load(reward_ablations=('no_reach',))
  with pytest.raises(ValueError, match='nine_keypoints'):
    _load(observation_ablations=('no_palm', 'keypoints_3'))
  with pytest.raises(ValueError, match='randomization.Ranges'):
    _load(ranges={'radius': (0.02, 0.003)})


@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_every_task_takes_the_curriculum_and_ablation_kwargs(task):
  env = _load(task, initial_successes=60, reward_ablations=('no_disabled',),
              observation_ablations=('no_joint_velocities',))
  env.reset()
  assert env.task.successes == 60 and env.task.range_fraction == pytest.approx(
      50 / 90)
  assert env.task.reward_ablations == ('no_disabled',)
  assert _obs_size(env) == FULL_OBSERVATION_SIZE - 24
  assert env.step(np.zeros(20)).observation.keys() == set(
      env.task.observation_names)
