"""Every task can be solved, and none is solved by doing nothing.

Solvable: a scripted oracle -- the hand holds one fixed pose while an
external force drags X's capsule toward G -- brings X within d of G for the
success dwell; pull does so with the paper's heaviest weight, 0.4 kg, lifted
off its start. Not trivial: neither the zero action nor a uniform random
policy succeeds in more than 1 episode of 10, at 0 and at 1000 initial
successes (the long test; the zero action at 0 successes, deterministic, is
in the default suite). Where the tasks start is derived from the distances
the paper reports (see the task modules).
"""

from agents import gaits
import numpy as np
import poses
import pytest

from dexdlo_suite import rewards
from dexdlo_suite import suite
from dexdlo_suite.hands import shadow_hand_constants as hand_consts
from dexdlo_suite.tasks import grab
from dexdlo_suite.tasks import pull

# The oracle's hand poses (`poses`). For bend: the hook with the thumb and
# index finger closed into a ring that the sliding DLO threads (the
# controlled state), found by a search over random thumb and index poses.
HOOK = poses.HOOK
RING = dict(HOOK, rh_A_THJ5=0.09, rh_A_THJ4=1.14, rh_A_THJ3=0.13,
            rh_A_THJ2=-0.69, rh_A_THJ1=1.31, rh_A_FFJ4=-0.33,
            rh_A_FFJ3=1.08, rh_A_FFJ0=0.55)

# (pose, force on X's capsule in N, task kwargs).
ORACLES = {
    'grab_right': (HOOK, 3.0, {}),
    'grab_left': (HOOK, 3.0, {}),
    'pull': (HOOK, 8.0, {'weight_mass': 0.4}),
    'end_tip_control': ({}, 3.0, {}),
    'bend': (RING, 1.0, {}),
}
# Paper Sec. "Experiment Results": the distances X is moved, m.
PAPER_DISTANCES = {'grab_right': 0.6, 'grab_left': 0.35, 'pull': 0.3}


def _oracle_episode(task_name):
  joint_targets, force, kwargs = ORACLES[task_name]
  env = suite.load('dexdlo', task_name,
                   task_kwargs=dict(randomize=False, **kwargs),
                   environment_kwargs={'random_state': 0})
  task, action = env.task, poses.target(env, joint_targets)
  timestep = env.reset()
  physics = env.physics
  capsule = task.dlo.capsules[task.config.controlled_keypoint]
  body = physics.model.geom_bodyid[physics.bind(capsule).element_id]
  start = {'distance': task.step_state.distance}
  if task_name == 'pull':
    start['weight'] = float(physics.bind(task.weight.body).xpos[2])
  while not timestep.last():
    x = task.step_state.keypoints[task.config.controlled_keypoint]
    toward = task.goal - x
    if task_name == 'bend':  # Only the height counts.
      toward = np.array([0.0, 0.0, toward[2]])
    physics.data.xfrc_applied[:] = 0.0
    physics.data.xfrc_applied[body, :3] = (
        force * toward / max(np.linalg.norm(toward), 0.02))
    timestep = env.step(action)
  return env, start


@pytest.mark.parametrize('task_name', suite.TASK_NAMES)
def test_an_oracle_solves_the_task(task_name):
  env, start = _oracle_episode(task_name)
  task = env.task
  assert task.success, (task.failure_reason, task.step_count)
  assert task.step_state.distance < task.config.success_distance
  assert start['distance'] > 2 * task.config.success_distance
  if task_name == 'pull':
    physics = env.physics
    assert task.weight_mass(physics) == pytest.approx(0.4)
    lift = float(physics.bind(task.weight.body).xpos[2]) - start['weight']
    assert lift > 0.25  # The paper's "pull 0.3 m with 0.4 kg".
    # Hanging free: below the pulley, above the floor.
    weight = task.weight
    hook = physics.bind(weight.hook_site).xpos[2]
    assert hook < physics.bind(task.pulley.string_site).xpos[2] - 0.05
    assert (physics.bind(weight.body).xpos[2] - 0.03
            > task.config.floor_height + 0.05)


def _pull_held_in_the_hook(weight_mass, steps):
  """How much nearer G than at its start X comes at its closest, and the
  weight's rise, m, with the hand held in the hook and no external force."""
  env = suite.load('dexdlo', 'pull',
                   task_kwargs={'randomize': False, 'weight_mass': weight_mass},
                   environment_kwargs={'random_state': 0})
  task, action = env.task, poses.target(env, HOOK)
  timestep = env.reset()
  physics = env.physics
  start = float(physics.bind(task.weight.body).xpos[2])
  start_distance = closest = task.step_state.distance
  for _ in range(steps):
    if timestep.last():
      break
    timestep = env.step(action)
    closest = min(closest, task.step_state.distance)
  return (start_distance - closest,
          float(physics.bind(task.weight.body).xpos[2]) - start)


def test_the_dlos_own_weight_pulls_against_a_light_weight_only():
  """At the curriculum's first weight (0.01 kg) the DLO (0.25 kg) drapes
  over the hand, both its parts hanging: the one on the pulley's side lifts
  the weight to the pulley and swings X more than 0.1 m closer to G with no
  pull. At the paper's heaviest (0.4 kg) the weight drags X away instead.
  The two balance near 0.1 kg (BUILD_NOTES, "Pull: the DLO's own weight")."""
  approach, lift = _pull_held_in_the_hook(0.01, 150)
  assert approach > 0.1
  assert lift > 0.3
  approach, lift = _pull_held_in_the_hook(0.4, 150)
  assert approach == pytest.approx(0.0, abs=0.005)
  assert lift < -0.05


@pytest.mark.parametrize('task_name', sorted(PAPER_DISTANCES))
def test_x_starts_the_papers_distance_plus_d_from_g(task_name):
  env = suite.load('dexdlo', task_name, task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': 0})
  env.reset()
  task = env.task
  expected = PAPER_DISTANCES[task_name] + task.config.success_distance
  # grab right and left cannot both fit: P_2 and P_22 are 20 segments
  # apart, 0.1 m more than the paper's distances allow.
  assert task.step_state.distance == pytest.approx(expected, rel=0.15)


def test_the_placements_are_the_best_fit_to_the_papers_distances():
  """Of the keypoints that could lie over the upper palm, the shipped ones
  fit the paper's distances best (grab: both tasks together)."""
  def start_distances(task_name, placement):
    env = suite.load('dexdlo', task_name, task_kwargs={'randomize': False},
                     environment_kwargs={'random_state': 0})
    task = env.task
    env.reset()
    shift = (placement - task.config.placement_keypoint) * (
        task.dlo.segment_length)
    x = task.step_state.keypoints[task.config.controlled_keypoint].copy()
    x[1] -= shift
    return np.linalg.norm(x - task.goal)

  def error(task_names, placement):
    return sum((start_distances(name, placement) - PAPER_DISTANCES[name]
                - grab.SUCCESS_DISTANCE)**2 for name in task_names)

  grabs = ('grab_right', 'grab_left')
  for task_names, shipped in ((grabs, grab.PLACEMENT_KEYPOINT),
                              (('pull',), pull.PLACEMENT_KEYPOINT)):
    errors = {k: error(task_names, k) for k in range(6, 19)}
    assert min(errors, key=errors.get) == shipped


def test_thumb_and_index_poses_reach_the_controlled_state():
  """With the DLO resting on the hand after its fall, most random thumb and
  index poses, held, put it between the thumb and the index finger."""
  env = suite.load('dexdlo', 'grab_right', task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': 0})
  task = env.task
  spec = env.action_spec()
  low, high = spec.minimum, spec.maximum
  names = hand_consts.ACTUATOR_NAMES
  joints = [i for i, name in enumerate(names) if 'TH' in name or 'FF' in name]
  rest = poses.target(env, {})
  rng = np.random.default_rng(0)
  reached = 0
  for _ in range(6):
    env.reset()
    for _ in range(30):
      env.step(rest)
    pose = rest.copy()
    pose[joints] = rng.uniform(low[joints], high[joints])
    for _ in range(60):
      timestep = env.step(pose)
      if task.step_state.controlled:
        reached += 1
        break
      if timestep.last():
        break
  assert reached >= 4


def test_the_zero_action_does_not_solve_any_task():
  # At 0 successes nothing is randomized: one episode is all ten.
  for task_name in suite.TASK_NAMES:
    env = suite.load('dexdlo', task_name,
                     environment_kwargs={'random_state': 0})
    timestep = env.reset()
    action = poses.target(env, {})
    while not timestep.last():
      timestep = env.step(action)
    assert not env.task.success, task_name


def test_bend_counts_only_steps_in_the_controlled_state():
  assert rewards.counts_toward_success(0.01, 0.05, controlled=True,
                                       needs_control=True)
  assert not rewards.counts_toward_success(0.01, 0.05, controlled=False,
                                           needs_control=True)
  assert rewards.counts_toward_success(0.01, 0.05, controlled=False,
                                       needs_control=False)
  assert not rewards.counts_toward_success(0.05, 0.05, controlled=True,
                                           needs_control=False)
  assert suite.load('dexdlo', 'bend').task.config.success_needs_control
  for task_name in ('grab_right', 'grab_left', 'pull', 'end_tip_control'):
    assert not suite.load('dexdlo', task_name).task.config.success_needs_control


@pytest.mark.long
@pytest.mark.parametrize('initial_successes', [0, 1000])
@pytest.mark.parametrize('policy', ['zero', 'uniform'])
@pytest.mark.parametrize('task_name', suite.TASK_NAMES)
def test_zero_and_random_policies_rarely_succeed(task_name, policy,
                                                 initial_successes):
  env = suite.load('dexdlo', task_name,
                   task_kwargs={'initial_successes': initial_successes},
                   environment_kwargs={'random_state': 0})
  spec = env.action_spec()
  rng = np.random.default_rng(0)
  successes = 0
  for _ in range(10):
    timestep = env.reset()
    while not timestep.last():
      action = (poses.target(env, {}) if policy == 'zero'
                else rng.uniform(spec.minimum, spec.maximum))
      timestep = env.step(action)
    successes += env.task.success
  assert successes <= 1


@pytest.mark.parametrize('task_name', ['grab_right', 'grab_left', 'pull'])
def test_the_hand_alone_solves_the_task_and_the_papers_reward_pays_it(
    task_name):
  """No external force: an open-loop periodic gait of the hand (a stored
  search result, `poses.load_gaits`) slides X into the palm -- in pull
  against the paper's heaviest weight, 0.4 kg, lifting it -- keeps the DLO
  between thumb and index finger while doing so, and earns a positive
  return under the paper's reward. A policy can learn these tasks."""
  gait = poses.load_gaits()[task_name]
  env = suite.load('dexdlo', task_name, task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': 0})
  task = env.task
  timestep = env.reset()
  start = task.step_state.distance
  if task_name == 'pull':
    weight = env.physics.bind(task.weight.body)
    assert task.weight_mass(env.physics) == pytest.approx(0.4)
    weight_start = float(weight.xpos[2])
  episode_return, controlled, step = 0.0, 0, 0
  while not timestep.last():
    timestep = env.step(gaits.gait_action(
        env.action_spec(), gait, step, env.control_timestep()))
    step += 1
    episode_return += timestep.reward
    controlled += task.step_state.controlled
  assert task.success, (task.failure_reason, task.step_state.distance)
  assert start - task.step_state.distance > PAPER_DISTANCES[task_name]
  assert controlled > 0.9 * task.step_count
  # The success bonus (100) is not what makes it positive: the reach terms
  # alone pay more than they cost.
  assert episode_return - task.config.reward_weights.success > 0
  if task_name == 'pull':
    assert float(weight.xpos[2]) - weight_start > 0.25


def test_the_gait_search_is_seeded_and_keeps_its_best():
  env = suite.load('dexdlo', 'grab_left', task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': 0})
  found = [gaits.search(env, np.random.default_rng(3), iterations=2,
                              population=3, elite=1, episode_steps=15,
                              log=lambda line: None) for _ in range(2)]
  assert found[0] == found[1]
  gait, result = found[0]
  assert gaits.play(env, gait, 15) == result
  assert set(gait['mean']) == set(hand_consts.ACTUATOR_NAMES)
  assert (gaits.MIN_FREQUENCY_HZ <= gait['frequency_hz']
          <= gaits.MAX_FREQUENCY_HZ)



def test_a_search_started_at_a_gait_begins_from_that_gait():
  """`--start`: the search's first distribution is centred on the given
  gait; with no spread its every sample is that gait (up to the clipping
  of means and amplitudes at +-0.995)."""
  start = poses.load_gaits()['grab_right']
  env = suite.load('dexdlo', 'pull', task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': 0})
  gait, result = gaits.search(env, np.random.default_rng(0), iterations=1,
                              population=2, elite=1, episode_steps=10,
                              log=lambda line: None, start=start,
                              start_std=0.0)
  for key in ('mean', 'amplitude', 'phase_rad'):
    for name, value in start[key].items():
      assert gait[key][name] == pytest.approx(value, abs=5e-3), (key, name)
  assert gait['frequency_hz'] == pytest.approx(start['frequency_hz'])
  played = gaits.play(env, start, 10)
  assert result['steps'] == played['steps'] == 10
  assert result['episode_return'] == pytest.approx(played['episode_return'],
                                                   abs=1e-3)
