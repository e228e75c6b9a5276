"""The Gymnasium adapter: observation, frame stack, actions, episode ends,
seeding, registration and the Gymnasium / SB3 environment checkers."""

import dataclasses
import json
import types
import warnings

import gymnasium
from gymnasium.utils import env_checker
import numpy as np
import pytest
from stable_baselines3.common import env_checker as sb3_env_checker

from dexdlo_suite import gym_env
from dexdlo_suite import suite
from dexdlo_suite.tasks import observations


def _flat(task, observation):
  """`observation` flattened in the paper's table order, as float32."""
  return np.concatenate([np.asarray(value, np.float32).ravel() for value in
                         observations.by_name(task, observation).values()])


def _deterministic_actions(seed, count):
  return np.random.RandomState(seed).uniform(-1, 1, (count, 20))


@pytest.fixture(name='env')
def fixture_env():
  env = gym_env.make_env('grab_right')
  yield env
  env.close()


def test_observation_equals_flattened_composer_observation(env):
  """Same seed, same actions: the adapter's newest frame is the composer
  observation flattened in the paper's table order, as float32."""
  composer_env = suite.load('dexdlo', 'grab_right',
                            environment_kwargs={'random_state': 3})
  observation, _ = env.reset(seed=3)
  timestep = composer_env.reset()
  frame_size = sum(int(np.prod(s.shape))
                   for s in composer_env.observation_spec().values())
  assert env.frame_size == frame_size
  assert observation.shape == (gym_env.FRAME_STACK * frame_size,)
  assert observation.dtype == np.float32
  np.testing.assert_array_equal(observation[:frame_size],
                                _flat(composer_env.task, timestep.observation))
  for action in _deterministic_actions(0, 5):
    observation, *_ = env.step(action)
    timestep = composer_env.step(env.to_native_action(action))
    np.testing.assert_array_equal(observation[:frame_size],
                                  _flat(composer_env.task, timestep.observation))


def test_the_policy_sees_the_tasks_observations_in_the_papers_order():
  composer_env = suite.load('dexdlo', 'grab_right')
  task = composer_env.task
  assert gym_env.policy_observation_names(composer_env) == tuple(
      observations.observation_key(task, name)
      for name in observations.OBSERVATION_NAMES)
  assert gym_env.policy_observation_names(composer_env)[:3] == (
      'shadow_hand/joint_positions', 'shadow_hand/joint_velocities',
      'dlo/keypoint_positions')
  lacking = types.SimpleNamespace(
      task=types.SimpleNamespace(observation_names=('a', 'b')),
      observation_spec=lambda: {'a': None, 'extra': None})
  with pytest.raises(ValueError, match=r"lacks the policy observables \['b'\]"):
    gym_env.policy_observation_names(lacking)


def test_frame_stack_is_newest_first_and_starts_with_copies(env):
  size = env.frame_size
  observation, _ = env.reset(seed=0)
  frames = [observation[:size].copy()]
  for k in range(1, gym_env.FRAME_STACK):
    np.testing.assert_array_equal(observation[k * size:(k + 1) * size],
                                  frames[0])
  for action in _deterministic_actions(1, 6):
    observation, *_ = env.step(action)
    frames.insert(0, observation[:size].copy())
    for k in range(gym_env.FRAME_STACK):
      expected = frames[min(k, len(frames) - 1)]
      np.testing.assert_array_equal(observation[k * size:(k + 1) * size],
                                    expected)
  assert not np.array_equal(frames[0], frames[1])


def test_action_rescaling_round_trips_and_reaches_the_actuators(env):
  spec = env.dm_env.action_spec()
  low, high = spec.minimum, spec.maximum
  normalized = np.random.RandomState(0).uniform(-1, 1, (50, 20))
  native = gym_env.to_native_action(normalized, low, high)
  assert np.all(native >= low) and np.all(native <= high)
  np.testing.assert_allclose(gym_env.to_normalized_action(native, low, high),
                             normalized, atol=1e-12)
  np.testing.assert_allclose(gym_env.to_native_action(-np.ones(20), low,
                                                      high), low)
  np.testing.assert_allclose(gym_env.to_native_action(np.ones(20), low, high),
                             high)
  np.testing.assert_allclose(gym_env.to_native_action(5 * np.ones(20), low,
                                                      high), high)
  # A target within the 0.4 rad change limit of the initial (zero-clipped)
  # target arrives unchanged as the executed target.
  env.reset(seed=0)
  initial = np.clip(0.0, low, high)
  target = np.clip(initial + 0.1, low, high)
  observation, *_ = env.step(env.to_normalized_action(target))
  executed = env.dm_env._observation_updater.get_observation()  # pylint: disable=protected-access
  np.testing.assert_allclose(executed['previous_action'], target, atol=1e-9)
  names = env.observation_names
  offset = sum(int(np.prod(env.dm_env.observation_spec()[n].shape))
               for n in names[:names.index('previous_action')])
  np.testing.assert_allclose(observation[offset:offset + 20], target,
                             atol=1e-6)


def _episode_end(env, max_steps=100):
  env.reset(seed=0)
  zero = env.to_normalized_action(np.clip(0.0, *_ranges(env)))
  for step in range(1, max_steps + 1):
    _, _, terminated, truncated, info = env.step(zero)
    if terminated or truncated:
      return step, terminated, truncated, info
  raise AssertionError('the episode did not end')


def _ranges(env):
  spec = env.dm_env.action_spec()
  return spec.minimum, spec.maximum


def _set_config(env, **changes):
  task = env.task
  task._config = dataclasses.replace(task.config, **changes)  # pylint: disable=protected-access


def test_success_is_terminated(env):
  _set_config(env, success_distance=100.0)  # Every state is within d.
  step, terminated, truncated, info = _episode_end(env)
  assert (terminated, truncated) == (True, False)
  assert info['is_success'] and not info['is_failure']
  assert step == 6  # > 5 steps within d (paper "Success reward").
  assert info['reward_terms']['success'] == 100.0  # lambda_3


def test_failure_is_terminated(env):
  _set_config(env, floor_height=10.0)  # Every keypoint is "below" it.
  step, terminated, truncated, info = _episode_end(env)
  assert (terminated, truncated) == (True, False)
  assert info['is_failure'] and not info['is_success']
  assert step == 1
  assert info['reward_terms']['failure'] == -100.0  # lambda_4


def test_task_step_limit_is_truncated(env):
  _set_config(env, episode_steps=3)
  step, terminated, truncated, info = _episode_end(env)
  assert (step, terminated, truncated) == (3, False, True)
  assert not info['is_success'] and not info['is_failure']


def test_extra_episode_limit_is_truncated():
  env = gym_env.make_env('grab_left', max_episode_steps=2)
  step, terminated, truncated, _ = _episode_end(env)
  assert (step, terminated, truncated) == (2, False, True)
  env.close()
  with pytest.raises(ValueError, match='max_episode_steps'):
    gym_env.make_env('grab_left', max_episode_steps=0)


def test_reset_seed_reaches_the_composer_random_state(env):
  env.reset(seed=7)
  state_7 = env.dm_env.random_state.get_state()
  trajectory_7 = [env.step(a)[0] for a in _deterministic_actions(2, 5)]
  env.reset(seed=8)
  state_8 = env.dm_env.random_state.get_state()
  env.reset(seed=7)
  np.testing.assert_array_equal(env.dm_env.random_state.get_state()[1],
                                state_7[1])
  assert not np.array_equal(state_7[1], state_8[1])
  trajectory = [env.step(a)[0] for a in _deterministic_actions(2, 5)]
  for a, b in zip(trajectory_7, trajectory):
    np.testing.assert_array_equal(a, b)


def test_dm_env_policy_sees_what_the_gym_env_sees():
  """The video path (policy on dm_env TimeSteps) processes observations
  exactly as the adapter does."""
  weights = np.random.RandomState(0).normal(size=(20, 1572)) * 1e-2
  seen = []

  def predict(observation):
    seen.append(observation.copy())
    return np.tanh(weights @ observation)

  composer_env = suite.load('dexdlo', 'grab_right',
                            environment_kwargs={'random_state': 5})
  policy = gym_env.DmEnvPolicy(composer_env, predict)
  timestep = composer_env.reset()
  for _ in range(4):
    timestep = composer_env.step(policy(timestep))
  env = gym_env.make_env('grab_right')
  observation, _ = env.reset(seed=5)
  for index in range(4):
    np.testing.assert_array_equal(observation, seen[index])
    observation, *_ = env.step(np.tanh(weights @ observation))
  env.close()


# The one warning the checkers give: Gymnasium's on the observation Box's
# bounds, which are -inf and inf (positions and velocities are unbounded).
_UNBOUNDED_BOX = r'.*A Box observation space (minimum|maximum) value is -?infinity'
# Each registered id builds its task: the class and X = P_i (paper Sec.
# "Goal-conditioned DLO Manipulation").
_TASKS = {'grab_right': ('Grab', 2), 'grab_left': ('Grab', 22),
          'pull': ('Pull', 4), 'end_tip_control': ('EndTipControl', 0),
          'bend': ('Bend', 11)}


@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_registered_ids_pass_the_env_checkers(task):
  env = gymnasium.make(gym_env.gym_id(task))
  assert isinstance(env.unwrapped, gym_env.DexDLOEnv)
  built = env.unwrapped.task
  assert (type(built).__name__, built.config.controlled_keypoint) == (
      _TASKS[task])
  with warnings.catch_warnings():
    # Any other warning (an observation outside the space, a wrong dtype,
    # a non-deterministic reset, ...) fails the test.
    warnings.simplefilter('error')
    warnings.filterwarnings('ignore', message=_UNBOUNDED_BOX,
                            category=UserWarning)
    env_checker.check_env(env.unwrapped)
    sb3_env_checker.check_env(env.unwrapped)
  env.close()


def test_make_passes_task_kwargs_through():
  env = gymnasium.make('dexdlo_suite/GrabRight-v0',
                       task_kwargs={'reward_ablations': ['no_disabled']})
  assert env.unwrapped.task.reward_ablations == ('no_disabled',)
  env.close()
  with pytest.raises(TypeError, match='bogus'):
    gymnasium.make('dexdlo_suite/Pull-v0', task_kwargs={'bogus': 1})
  with pytest.raises(ValueError, match='valid tasks'):
    gym_env.gym_id('nope')


def test_curriculum_state_reaches_info_and_round_trips(env):
  """The task's success count reaches `info`, and its curriculum state is
  read and restored as a JSON-safe dict (what checkpoints store)."""
  _, info = env.reset(seed=0)
  assert info['curriculum_successes'] == 0
  state = env.get_curriculum_state()
  assert state == {'successes': 0}
  assert json.loads(json.dumps(state)) == state
  assert env.set_curriculum_state({'successes': 40}) is True
  assert env.get_curriculum_success_count() == 40
  _, info = env.reset(seed=0)
  assert info['curriculum_successes'] == 40
  _, _, _, _, info = env.step(np.zeros(20))
  assert info['curriculum_successes'] == 40
