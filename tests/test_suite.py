"""Every registered task: build, spaces, determinism, initial geometry,
episode ends and clear errors (imitates dm_control's suite_test)."""

import os
import subprocess
import sys

from dm_control import composer
from dm_control import mjcf
from dm_env import specs
import numpy as np
import poses
import pytest

from dexdlo_suite import geometry
from dexdlo_suite import suite
from dexdlo_suite.hands import base as hands_base
from dexdlo_suite.hands import shadow_hand
from dexdlo_suite.hands import shadow_hand_constants as hand_consts
from dexdlo_suite.tasks import actions
from dexdlo_suite.tasks import bend
from dexdlo_suite.tasks import config as config_module
from dexdlo_suite.tasks import grab
from dexdlo_suite.tasks import observations

TASKS = suite.TASK_NAMES
PAPER_SIZES = {
    'hand_joint_positions': 24, 'hand_joint_velocities': 24,
    'dlo_keypoint_positions': 75, 'fingertip_positions': 15,
    'palm_position': 3, 'goal_position': 3, 'dlo_to_palm_vectors': 75,
    'dlo_to_palm_distances': 25, 'dlo_to_fingertip_distances': 125,
    'keypoint_to_goal_distance': 1, 'keypoint_to_goal_vector': 3,
    'previous_action': 20,
}


def _load(task, seed=0, **task_kwargs):
  return suite.load('dexdlo', task, task_kwargs=task_kwargs,
                    environment_kwargs={'random_state': seed})


def _random_actions(env, n, seed=0):
  spec = env.action_spec()
  rng = np.random.default_rng(seed)
  return [rng.uniform(spec.minimum, spec.maximum) for _ in range(n)]


def _run(env, actions):
  steps = [env.reset()]
  for action in actions:
    steps.append(env.step(action))
    if steps[-1].last():
      break
  return steps


def test_all_tasks_are_registered():
  assert set(TASKS) == {'grab_right', 'grab_left', 'pull', 'end_tip_control',
                        'bend'}
  assert suite.ALL_TASKS == tuple(('dexdlo', t) for t in TASKS)


@pytest.fixture(scope='module', params=TASKS)
def env(request):
  environment = _load(request.param)
  yield environment
  environment.close()


class TestEveryTask:

  def test_observation_spec_is_the_papers_table(self, env):
    spec = env.observation_spec()
    assert set(spec) == set(env.task.observation_names)
    named = observations.by_name(env.task, spec)
    assert tuple(named) == observations.OBSERVATION_NAMES
    assert {k: int(np.prod(v.shape)) for k, v in named.items()} == PAPER_SIZES
    assert sum(int(np.prod(v.shape)) for v in spec.values()) == 393

  def test_observations_match_spec_and_do_not_share_memory(self, env):
    steps = _run(env, _random_actions(env, 3))
    for step in steps:
      for name, value in step.observation.items():
        env.observation_spec()[name].validate(value)
    first, second = steps[1].observation, steps[2].observation
    for name in first:
      assert not np.shares_memory(first[name], second[name]), name

  def test_action_spec_is_the_actuator_ranges(self, env):
    spec = env.action_spec()
    assert isinstance(spec, specs.BoundedArray)
    assert spec.shape == (hand_consts.NUM_ACTUATORS,)
    physics = env.physics
    ids = [physics.model.name2id(f'shadow_hand/{n}', 'actuator')
           for n in hand_consts.ACTUATOR_NAMES]
    np.testing.assert_array_equal(spec.minimum,
                                  physics.model.actuator_ctrlrange[ids, 0])
    np.testing.assert_array_equal(spec.maximum,
                                  physics.model.actuator_ctrlrange[ids, 1])

  def test_random_steps_give_finite_rewards_and_observations(self, env):
    for step in _run(env, _random_actions(env, 50, seed=3))[1:]:
      assert np.isfinite(step.reward)
      assert step.discount in (0.0, 1.0)
      for value in step.observation.values():
        assert np.all(np.isfinite(value))

  def test_observations_describe_the_state(self, env):
    env.reset()
    step = env.step(_random_actions(env, 1)[0])
    task = env.task
    obs = observations.by_name(task, step.observation)
    keypoints = obs['dlo_keypoint_positions'].reshape(25, 3)
    np.testing.assert_array_equal(
        keypoints, env.physics.bind(task.dlo.keypoint_sites).xpos)
    palm = obs['palm_position']
    np.testing.assert_allclose(obs['dlo_to_palm_vectors'].reshape(25, 3),
                               palm - keypoints)
    np.testing.assert_allclose(obs['dlo_to_palm_distances'],
                               np.linalg.norm(palm - keypoints, axis=1))
    tips = obs['fingertip_positions'].reshape(5, 3)
    np.testing.assert_allclose(
        obs['dlo_to_fingertip_distances'].reshape(25, 5),
        np.linalg.norm(keypoints[:, None] - tips[None], axis=-1))
    x = keypoints[task.config.controlled_keypoint]
    np.testing.assert_allclose(obs['keypoint_to_goal_vector'],
                               obs['goal_position'] - x)
    assert obs['keypoint_to_goal_distance'][0] == pytest.approx(
        task.goal_distance(x, obs['goal_position']))
    np.testing.assert_array_equal(obs['goal_position'], task.goal)
    np.testing.assert_array_equal(
        obs['previous_action'],
        env.physics.bind(task.hand.actuators).ctrl)


@pytest.mark.parametrize('task', TASKS)
def test_same_seed_same_episode_bit_for_bit(task):
  runs = []
  for _ in range(2):
    env = _load(task, seed=7)
    steps = _run(env, _random_actions(env, 100, seed=1))
    runs.append(steps)
    env.close()
  assert len(runs[0]) == len(runs[1])
  for a, b in zip(*runs):
    for name in a.observation:
      np.testing.assert_array_equal(a.observation[name], b.observation[name])
    assert a.reward == b.reward


@pytest.mark.parametrize('task', ['end_tip_control', 'bend'])
def test_different_seeds_draw_different_goals(task):
  # Below 10 successes nothing else is randomized (paper "Experiment Setup"),
  # so the goal is what a seed changes in these tasks.
  goals = []
  for seed in (1, 2):
    env = _load(task, seed=seed)
    goals.append(env.reset().observation['goal_position'])
  assert not np.allclose(goals[0], goals[1])


@pytest.mark.parametrize('task', TASKS)
def test_different_seeds_differ_once_the_curriculum_randomizes(task):
  initial = []
  for seed in (1, 2):
    env = _load(task, seed=seed, initial_successes=100)
    initial.append(observations.by_name(env.task, env.reset().observation))
  assert not np.allclose(initial[0]['dlo_keypoint_positions'],
                         initial[1]['dlo_keypoint_positions'])


def test_same_environment_draws_a_new_goal_each_episode():
  env = _load('end_tip_control', seed=1)
  first = env.reset().observation['goal_position']
  second = env.reset().observation['goal_position']
  assert not np.allclose(first, second)


class TestInitialGeometry:

  @pytest.mark.parametrize('task', TASKS)
  def test_dlo_starts_straight_across_the_hand(self, task):
    env = _load(task)
    env.reset()
    state = env.task.step_state
    keypoints = state.keypoints
    # Straight along +y: P_0 on the hand's right-hand (-y) side.
    steps = np.diff(keypoints, axis=0)
    np.testing.assert_allclose(
        steps / np.linalg.norm(steps, axis=1, keepdims=True),
        np.tile(-shadow_hand.RIGHT_SIDE_DIRECTION, (24, 1)), atol=1e-9)
    assert keypoints[0, 1] < state.palm[1] < keypoints[24, 1]
    placed = keypoints[env.task.config.placement_keypoint]
    np.testing.assert_allclose(
        placed, env.task.upper_palm_position() + [0, 0, 0.10], atol=1e-9)

  def test_the_upper_palm_is_one_radius_beyond_the_knuckles(self):
    env = _load('grab_right')
    env.reset()
    task, physics = env.task, env.physics
    knuckle = physics.bind(task.hand.surface_site('ff_proximal')).xpos
    upper = task.upper_palm_position()
    along = shadow_hand.FINGER_DIRECTION
    assert (upper - knuckle).dot(along) == pytest.approx(task.dlo.radius)
    # On the palm's centre line, at the palm's height, beyond the palm site.
    np.testing.assert_allclose((upper - task.step_state.palm)[1:], 0,
                               atol=1e-12)
    assert (upper - task.step_state.palm).dot(along) > 0.05

  @pytest.mark.parametrize('task, keypoint', [('end_tip_control', 7),
                                              ('bend', 20)])
  def test_hand_is_10cm_beneath_the_named_keypoint(self, task, keypoint):
    env = _load(task)
    env.reset()
    state = env.task.step_state
    np.testing.assert_allclose(
        state.keypoints[keypoint] - env.task.upper_palm_position(),
        [0, 0, 0.10], atol=1e-9)

  @pytest.mark.parametrize('task, tip', [('end_tip_control', 'last'),
                                         ('bend', 'first')])
  def test_fixed_end_stays_fixed(self, task, tip):
    env = _load(task)
    env.reset()
    site = getattr(env.task.dlo, f'{tip}_tip_site')
    start = env.physics.bind(site).xpos.copy()
    for action in _random_actions(env, 150, seed=5):
      if env.step(action).last():
        break
    np.testing.assert_allclose(env.physics.bind(site).xpos, start, atol=1e-6)

  def test_free_dlo_falls(self):
    env = _load('grab_right')
    env.reset()
    z0 = env.task.step_state.keypoints[:, 2].max()
    for _ in range(10):
      env.step(np.zeros(20))
    assert env.task.step_state.keypoints[:, 2].max() < z0 - 0.004

  def test_weight_hangs_beneath_the_pulley_on_a_taut_string(self):
    env = _load('pull')
    env.reset()
    physics, task = env.physics, env.task
    pulley = physics.bind(task.pulley.string_site).xpos.copy()
    hook = physics.bind(task.weight.hook_site).xpos.copy()
    np.testing.assert_allclose(hook[:2], pulley[:2], atol=1e-9)
    assert pulley[2] - hook[2] == pytest.approx(0.50)  # ours, pull.HANG_DEPTH
    tip = physics.bind(task.dlo.first_tip_site).xpos
    assert np.dot(pulley - tip, shadow_hand.RIGHT_SIDE_DIRECTION) > 0
    assert hook[2] > task.config.floor_height
    string = physics.bind(task.string)
    assert string.length == pytest.approx(string.range[1])
    # The weight hangs on the string: it stays taut (never longer than its
    # limit by more than 1 mm) and the weight stays beneath the pulley.
    for _ in range(20):
      env.step(np.zeros(20))
      assert string.length == pytest.approx(string.range[1], abs=1e-3)
    np.testing.assert_allclose(physics.bind(task.weight.hook_site).xpos[:2],
                               pulley[:2], atol=1e-9)

  def test_pull_weight_mass_is_settable(self):
    env = _load('pull', weight_mass=0.25)
    env.reset()
    assert env.task.weight_mass(env.physics) == pytest.approx(0.25)
    with pytest.raises(ValueError, match='0.4'):
      _load('pull', weight_mass=0.5)


class TestEpisodeEnds:

  def test_success_after_the_dwell_ends_with_discount_zero(self):
    """X starts at G: it stays within d for the 6 steps the dwell needs."""

    class XStartsAtGoal(grab.Grab):

      def _sample_goal(self, physics, random_state):
        return self.step_keypoints(physics)[self.config.controlled_keypoint]

    env = composer.Environment(
        XStartsAtGoal(grab.default_config(grab.RIGHT_KEYPOINT)),
        strip_singleton_obs_buffer_dim=True)
    env.reset()
    steps = [env.step(np.zeros(20)) for _ in range(6)]
    assert [s.last() for s in steps] == [False] * 5 + [True]
    assert env.task.success and not env.task.failure
    assert steps[-1].discount == 0.0
    terms = env.task.reward_terms
    assert terms['success'] == 100.0 and terms['failure'] == 0.0
    assert steps[-1].reward == pytest.approx(sum(terms.values()))
    assert all(s.discount == 1.0 for s in steps[:-1])

  def test_dlo_that_misses_the_hand_fails_on_the_floor(self):

    class HandAway(grab.Grab):

      def _hand_base_offset(self, random_state):
        return np.array([0.0, 0.0, -1.0])  # Below the floor: DLO misses it.

    env = composer.Environment(
        HandAway(grab.default_config(grab.RIGHT_KEYPOINT)),
        strip_singleton_obs_buffer_dim=True)
    env.reset()
    for _ in range(200):
      step = env.step(np.zeros(20))
      if step.last():
        break
    assert step.last() and env.task.failure and not env.task.success
    assert step.discount == 0.0
    assert env.task.reward_terms['failure'] == -100.0
    assert (env.task.step_state.keypoints[:, 2].max()
            < grab.FLOOR_HEIGHT + 0.05)

  def test_dlo_lifted_away_from_the_hand_is_a_drop(self):
    env = _load('grab_right')
    env.reset()
    for _ in range(40):  # Falls onto the hand: the palm rule arms.
      assert not env.step(np.zeros(20)).last()
    frame = env.task.dlo
    position = env.physics.bind(
        mjcf.get_frame_freejoint(frame.mjcf_model)).qpos
    position[2] += 0.5
    step = env.step(np.zeros(20))
    assert step.last() and env.task.failure and step.discount == 0.0

  def test_disabled_for_more_than_50_steps_fails(self):
    env = _load('grab_right')
    env.reset()
    joint = mjcf.get_frame_freejoint(env.task.dlo.mjcf_model)
    # Hold the DLO straight across the forearm, 12 cm up: it crosses the
    # disabled curtain every step.
    across_forearm = env.physics.bind(joint).qpos.copy()
    across_forearm[0] = 0.1
    rewards_seen = []
    for _ in range(51):
      env.physics.bind(joint).qpos = across_forearm
      env.physics.bind(joint).qvel = 0
      step = env.step(np.zeros(20))
      rewards_seen.append(env.task.reward_terms['disabled'])
      if step.last():
        break
    assert env.task.step_state.disabled
    assert rewards_seen == [-1.0] * 51
    assert step.last() and env.task.failure and step.discount == 0.0

  def test_time_limit_ends_with_discount_one(self):
    config = grab.default_config(grab.LEFT_KEYPOINT)
    short = config_module.TaskConfig(**{**config.__dict__, 'episode_steps': 8})
    env = composer.Environment(grab.Grab(short),
                                     strip_singleton_obs_buffer_dim=True)
    env.reset()
    steps = [env.step(np.zeros(20)) for _ in range(8)]
    assert [s.last() for s in steps] == [False] * 7 + [True]
    assert steps[-1].discount == 1.0
    assert not env.task.success and not env.task.failure

  # Paper "Experiment Setup": 1500 steps, 3000 for pulling.
  @pytest.mark.parametrize('name, steps', [
      ('grab_right', 1500), ('grab_left', 1500), ('pull', 3000),
      ('end_tip_control', 1500), ('bend', 1500)])
  def test_episode_limits_are_the_papers(self, name, steps):
    assert _load(name).task.config.episode_steps == steps


class TestTaskDefinitions:

  @pytest.mark.parametrize('name, keypoint, distance, floor, stiffness', [
      ('grab_right', 2, 0.08, -0.12, 'medium'),
      ('grab_left', 22, 0.08, -0.12, 'medium'),
      ('pull', 4, 0.08, -0.6, 'soft'),
      ('end_tip_control', 0, 0.05, -0.12, 'stiff'),
      ('bend', 11, 0.05, -0.6, 'medium'),
  ])
  def test_paper_parameters(self, name, keypoint, distance, floor, stiffness):
    config = _load(name).task.config
    assert (config.controlled_keypoint, config.success_distance,
            config.floor_height, config.stiffness_type) == (
                keypoint, distance, floor, stiffness)

  def test_grab_goal_is_the_palm(self):
    env = _load('grab_right')
    obs = observations.by_name(env.task, env.reset().observation)
    np.testing.assert_array_equal(obs['goal_position'], obs['palm_position'])

  def test_end_tip_goals_lie_in_the_ball(self):
    env = _load('end_tip_control', seed=3)
    for _ in range(20):
      env.reset()
      state = env.task.step_state
      centre = 0.5 * (state.keypoints[0] + state.palm)
      assert np.linalg.norm(env.task.goal - centre) <= 0.1
    # Paper "DLO End-tip position control": G is sampled in a ball of radius
    # 0.1 m: 4000 goals fill it to its surface, uniformly (half of them
    # within 0.1 / 2 ** (1/3) m; standard error 0.8 %).
    distances = np.linalg.norm([
        env.task._sample_goal(env.physics, np.random.RandomState(i))  # pylint: disable=protected-access
        for i in range(4000)] - centre, axis=1)
    assert 0.099 < distances.max() <= 0.1
    assert np.mean(distances < 0.1 / 2 ** (1 / 3)) == pytest.approx(0.5,
                                                                    abs=0.032)

  def test_bend_goal_is_beneath_x_and_only_height_counts(self):
    env = _load('bend', seed=4)
    for _ in range(20):
      env.reset()
      x0 = env.task.step_state.keypoints[bend.CONTROLLED_KEYPOINT]
      goal = env.task.goal
      np.testing.assert_allclose(goal[:2], x0[:2])
      assert 0.1 <= x0[2] - goal[2] <= 0.4
    # Paper "DLO Bending": G is 0.1 m to 0.4 m beneath X; 2000 goals reach
    # both ends.
    depths = np.array([x0[2] - env.task._sample_goal(  # pylint: disable=protected-access
        env.physics, np.random.RandomState(i))[2] for i in range(2000)])
    assert 0.1 <= depths.min() < 0.101 and 0.399 < depths.max() <= 0.4
    task = env.task
    assert task.goal_distance(np.array([5.0, 5.0, 1.0]),
                              np.array([0.0, 0.0, 0.98])) == pytest.approx(0.02)


class TestActions:

  def test_target_change_is_limited_to_04_rad_per_step(self):
    env = _load('grab_right')
    env.reset()
    spec = env.action_spec()
    ctrl = lambda: env.physics.bind(env.task.hand.actuators).ctrl.copy()
    before = ctrl()
    env.step(spec.maximum)
    after = ctrl()
    # Paper "Action Space": 0.4 rad per timestep.
    expected = np.minimum(spec.maximum, before + 0.4)
    np.testing.assert_allclose(after, expected)
    assert np.max(np.abs(after - before)) <= 0.4 + 1e-12

  def test_the_joint_angle_limit_is_04_rad_from_the_angle_now(self):
    # Paper "Action Space": "a joint angle change limit of 0.4 rad per
    # timestep for each joint", measured here from the actuated angle (the
    # actuator's length) at the step, not from the previous target.
    env = _load('grab_right',
                config_overrides=dict(target_limit='joint_angle'))
    env.reset()
    spec = env.action_spec()
    actuators = env.physics.bind(env.task.hand.actuators)
    for target in (spec.maximum, spec.minimum):
      angle = actuators.length.copy()
      env.step(target)
      np.testing.assert_allclose(
          actuators.ctrl, np.clip(target, angle - 0.4, angle + 0.4))
      # The joints lag their targets: the two limits now differ.
      assert np.max(np.abs(actuators.ctrl - angle)) > 0.39

  def test_a_target_change_action_moves_each_target_from_the_previous(self):
    env = _load('grab_right', config_overrides=dict(action='target_change'))
    env.reset()
    spec = env.action_spec()
    np.testing.assert_allclose(spec.maximum, 0.4)
    np.testing.assert_allclose(spec.minimum, -0.4)
    actuators = env.physics.bind(env.task.hand.actuators)
    ctrl_range = env.physics.model.actuator_ctrlrange[
        np.array(actuators.element_id)]
    change = np.linspace(-0.4, 0.4, spec.shape[0])
    targets = [actuators.ctrl.copy()]
    for action in (change, change, np.zeros(spec.shape)):
      env.step(action)
      targets.append(actuators.ctrl.copy())
    for before, after, action in zip(targets, targets[1:],
                                     (change, change, 0 * change)):
      np.testing.assert_allclose(
          after, np.clip(before + action, ctrl_range[:, 0], ctrl_range[:, 1]))
    # Zero holds the targets; two steps of a change add up.
    np.testing.assert_allclose(targets[3], targets[2])
    assert np.max(np.abs(targets[2] - targets[0])) > 0.5

  def test_an_unknown_reading_is_refused_with_the_valid_ones(self):
    with pytest.raises(ValueError, match=r"target_limit='angle' is not one "
                       r"of \['previous_target', 'joint_angle'\]"):
      _load('grab_right', config_overrides=dict(target_limit='angle'))

  def test_out_of_range_targets_are_clipped_to_the_ranges(self):
    env = _load('grab_right')
    env.reset()
    spec = env.action_spec()
    # 8 steps of at most 0.4 rad reach every upper limit (the widest range
    # is pi); the DLO, flung off by the closing hand, drops after 11.
    for _ in range(8):
      assert not env.step(spec.maximum + 10.0).last()
    np.testing.assert_allclose(
        env.physics.bind(env.task.hand.actuators).ctrl, spec.maximum)

  @pytest.mark.parametrize('action, message', [
      (np.full(20, np.nan), 'finite'),
      (np.r_[np.zeros(19), np.inf], 'finite'),
      (np.zeros(19), 'shape'),
      (np.zeros((2, 20)), 'shape'),
      (['a'] * 20, 'numeric'),
  ])
  def test_bad_actions_raise_clear_errors(self, action, message):
    env = _load('grab_right')
    env.reset()
    before = env.physics.data.ctrl.copy()
    with pytest.raises(actions.InvalidActionError, match=message):
      env.step(action)
    np.testing.assert_array_equal(env.physics.data.ctrl, before)


class TestErrors:

  def test_unknown_task_lists_valid_names(self):
    with pytest.raises(ValueError, match='grab_right.*bend'):
      suite.load('dexdlo', 'grab_middle')

  def test_unknown_domain_names_the_domain(self):
    with pytest.raises(ValueError, match="'dexdlo'"):
      suite.load('cartpole', 'grab_right')

  def test_missing_hand_model_names_menagerie_root(self, tmp_path):
    code = ('from dexdlo_suite import suite\n'
            'suite.load("dexdlo", "grab_right")\n')
    env = dict(os.environ, MENAGERIE_ROOT=str(tmp_path))
    result = subprocess.run([sys.executable, '-c', code], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert 'HandModelNotFoundError' in result.stderr
    assert 'MENAGERIE_ROOT' in result.stderr.splitlines()[-1]


class TestContactStatesOnTheHand:

  def _hand_points(self, env):
    env.reset()
    task, physics = env.task, env.physics
    xpos = lambda name: physics.bind(task.hand.surface_site(name)).xpos.copy()
    thumb = np.array([xpos(n) for n in hand_consts.THUMB_CHAIN])
    index = np.array([xpos(n) for n in hand_consts.INDEX_CHAIN])
    return thumb, index, xpos('thtip'), xpos('wrist'), xpos('base')

  def test_strand_through_the_thumb_index_web_is_controlled(self):
    env = _load('grab_right')
    thumb, index, *_ = self._hand_points(env)
    centre = (thumb[1] + index[1] + thumb[2] + index[2]) / 4
    strand = np.linspace(centre - [0, 0, 0.1], centre + [0, 0, 0.1], 25)
    assert geometry.is_controlled(strand, thumb, index)
    assert not geometry.is_controlled(strand + [0, 0, 0.2], thumb, index)

  def test_dlo_at_rest_in_the_hooked_fingers_is_neither_state(self):
    env = _load('grab_right')
    env.reset()
    hook = poses.target(env, poses.HOOK)
    for _ in range(100):
      assert not env.step(hook).last()
    state = env.task.step_state
    assert not state.disabled and not state.controlled
    # ... and it rests on the hand: within the palm drop distance.
    assert np.min(np.linalg.norm(state.keypoints - state.palm, axis=1)) < 0.05


def test_a_reweighting_is_a_config_override():
  """The reward weights live in the task's config: overriding one changes
  the reward terms it scales, and nothing else."""
  plain = _load('grab_right')
  reweighted = suite.load(
      'dexdlo', 'grab_right',
      task_kwargs={'config_overrides': {'reward_weights': {'failure': -7.0}}},
      environment_kwargs={'random_state': 0})
  assert reweighted.task.config.reward_weights.failure == -7.0
  assert reweighted.task.config.reward_weights.reach == (
      plain.task.config.reward_weights.reach)
  for env in (plain, reweighted):
    env.reset()
    while not env.step(np.zeros(20)).last():  # The open hand drops it.
      pass
  assert plain.task.failure and reweighted.task.failure
  assert plain.task.reward_terms['failure'] == -100.0
  assert reweighted.task.reward_terms['failure'] == -7.0
  assert (plain.task.reward_terms['reach']
          == reweighted.task.reward_terms['reach'])
  with pytest.raises(ValueError, match='success_distance'):
    suite.load('dexdlo', 'grab_right',
               task_kwargs={'config_overrides': {'success_radius': 0.1}})
  with pytest.raises(ValueError, match='reach'):
    suite.load('dexdlo', 'grab_right', task_kwargs={
        'config_overrides': {'reward_weights': {'lambda_1': 1.0}}})


def test_the_task_reads_the_hand_through_its_interface():
  """A hand is given to the task (`task_kwargs={'hand': ...}`), and the task
  uses what the `hands.base.Hand` interface says: a hand whose palm site is
  its index fingertip puts grab's G there."""

  class PalmAtIndexTip(shadow_hand.ShadowHand):

    @property
    def palm_site(self):
      return self.fingertip_sites[1]

  env = _load('grab_right', hand=PalmAtIndexTip())
  env.reset()
  tip = env.physics.bind(env.task.hand.fingertip_sites[1]).xpos
  np.testing.assert_allclose(env.task.goal, tip)
  assert isinstance(env.task.hand, hands_base.Hand)
  with pytest.raises(TypeError, match='abstract'):
    hands_base.Hand()
