"""Physics blow-ups, fuzzed inputs and long stepping (the `long` ones run
with `make test-long`)."""

import json
import resource
import subprocess
import sys

from dm_control import mjcf
import numpy as np
import pytest

from dexdlo_suite import suite
from dexdlo_suite.tasks import actions
from dexdlo_suite.tasks import observations

TASKS = suite.TASK_NAMES


def _load(task, seed=0, **task_kwargs):
  return suite.load('dexdlo', task, task_kwargs=task_kwargs,
                    environment_kwargs={'random_state': seed})


def _all_finite(step):
  return (all(np.all(np.isfinite(v)) for v in step.observation.values())
          and (step.reward is None or np.isfinite(step.reward)))


class TestPhysicsDivergence:

  @pytest.mark.parametrize('corrupt', ['nan_position', 'huge_velocity'])
  def test_blow_up_ends_the_episode_cleanly_and_reset_heals(self, corrupt):
    env = _load('grab_right')
    env.reset()
    for _ in range(3):
      env.step(np.zeros(20))
    joint = env.task.dlo.joints[5]
    if corrupt == 'nan_position':
      env.physics.bind(joint).qpos = np.nan
    else:
      env.physics.bind(joint).qvel = 1e9
    step = env.step(np.zeros(20))
    assert step.last() and step.discount == 0.0
    assert step.reward == 0.0
    assert _all_finite(step)
    assert env.task.failure and env.task.failure_reason == 'physics_divergence'
    # MuJoCo's own check catches both first: the NaN position as it starts
    # the step, the huge velocity by the acceleration it causes.
    assert env.task.divergence_cause == {
        'nan_position': 'MuJoCo warning mjWARN_BADQPOS',
        'huge_velocity': 'MuJoCo warning mjWARN_BADQACC'}[corrupt]
    first = env.reset()
    assert _all_finite(first) and env.task.failure_reason is None
    for _ in range(20):
      step = env.step(np.zeros(20))
      assert _all_finite(step) and not step.last()

  @pytest.mark.parametrize('speed, diverged', [(2e3, True), (900.0, False)])
  def test_a_speed_above_1e3_ends_the_episode(self, speed, diverged):
    # The DLO thrown straight up: nothing in its way, gravity alone acting,
    # so MuJoCo sees nothing wrong; the divergence rule does at 2 km/s.
    env = _load('grab_right')
    env.reset()
    root = env.physics.bind(mjcf.get_frame_freejoint(env.task.dlo.mjcf_model))
    root.qvel = [0.0, 0.0, speed, 0.0, 0.0, 0.0]
    step = env.step(np.zeros(20))
    assert not env.physics.data.warning.number.any()
    assert step.last() == diverged
    if diverged:
      assert env.task.failure_reason == 'physics_divergence'
      assert env.task.divergence_cause == 'speed above 1000'
      assert step.reward == 0.0 and _all_finite(step)
    assert _all_finite(env.reset())

  def test_a_non_finite_state_mujoco_let_through_ends_the_episode(self):
    # A NaN written after the step's last substep, where no MuJoCo check
    # runs before the task's.
    env = _load('grab_right')
    env.reset()
    substeps = env.task.physics_steps_per_control_step
    joint = env.task.dlo.joints[5]
    calls = []

    def after_substep(physics, random_state):
      del random_state
      calls.append(None)
      if len(calls) == substeps:
        physics.bind(joint).qvel = np.nan

    env.task.after_substep = after_substep
    step = env.step(np.zeros(20))
    del env.task.after_substep
    assert len(calls) == substeps
    assert not env.physics.data.warning.number.any()
    assert step.last() and step.reward == 0.0
    assert env.task.failure_reason == 'physics_divergence'
    assert env.task.divergence_cause == 'non-finite state'
    first = env.reset()
    assert _all_finite(first) and env.task.failure_reason is None
    assert not env.step(np.zeros(20)).last()

  def test_other_failures_say_why(self):
    env = _load('grab_right')
    env.reset()
    joint = mjcf.get_frame_freejoint(env.task.dlo.mjcf_model)
    qpos = env.physics.bind(joint).qpos.copy()
    qpos[0] = 0.1  # Across the forearm: disabled.
    for _ in range(60):
      env.physics.bind(joint).qpos = qpos
      env.physics.bind(joint).qvel = 0
      if env.step(np.zeros(20)).last():
        break
    assert env.task.failure_reason == 'disabled_too_long'


class TestFuzz:

  BAD_ACTIONS = [
      np.full(20, np.nan), np.full(20, np.inf), np.full(20, -np.inf),
      np.zeros(21), np.zeros(0), np.zeros((20, 1)), 'twenty', None,
      [object()] * 20,
  ]

  @pytest.mark.parametrize('index', range(len(BAD_ACTIONS)))
  def test_bad_action_is_refused_and_the_env_stays_usable(self, index):
    env = _load('pull')
    env.reset()
    with pytest.raises(actions.InvalidActionError, match='action'):
      env.step(self.BAD_ACTIONS[index])
    for _ in range(3):
      assert _all_finite(env.step(np.zeros(20)))

  @pytest.mark.parametrize('action', [np.full(20, 1e30), np.full(20, -1e30),
                                      np.zeros(20, np.float32),
                                      np.zeros(20, np.int64),
                                      [0.0] * 20])
  def test_huge_or_other_dtype_actions_are_clipped_not_refused(self, action):
    env = _load('grab_left')
    env.reset()
    spec = env.action_spec()
    step = env.step(action)
    ctrl = env.physics.bind(env.task.hand.actuators).ctrl
    assert np.all(ctrl >= spec.minimum) and np.all(ctrl <= spec.maximum)
    assert _all_finite(step)

  @pytest.mark.parametrize('kwargs, message', [
      ({'initial_successes': -1}, 'initial_successes'),
      ({'initial_successes': 'many'}, 'initial_successes'),
      ({'reward_ablations': ('no_reward',)}, 'no_controlled_gating'),
      ({'observation_ablations': ('no_eyes',)}, 'nine_keypoints'),
      ({'weight_mass': -0.1}, 'weight'),
      ({'weight_mass': 1.0}, '0.4'),
  ])
  def test_bad_task_kwargs_raise_clear_errors(self, kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
      _load('pull', **kwargs)

  def test_unknown_task_kwarg_names_it(self):
    with pytest.raises(TypeError, match='gravity'):
      _load('bend', gravity=3)

  def test_unknown_names_list_the_valid_ones(self):
    with pytest.raises(ValueError, match='end_tip_control'):
      suite.load('dexdlo', 'end_tip')


def _soak(task, episodes, max_steps):
  """Steps `episodes` episodes with random, extreme (bounds, flipping every
  step) and zero actions; returns (how each episode ended: 'cut' after
  `max_steps`, else 'success' or its failure reason; max RSS in KiB after
  each)."""
  env = suite.load('dexdlo', task, task_kwargs={'initial_successes': 100},
                   environment_kwargs={'random_state': 0})
  spec = env.action_spec()
  rng = np.random.default_rng(0)
  policies = {
      'random': lambda t: rng.uniform(spec.minimum, spec.maximum),
      'extreme': lambda t: spec.maximum if t % 2 else spec.minimum,
      'zero': lambda t: np.zeros(20),
  }
  ends, rss = [], []
  for episode in range(episodes):
    policy = list(policies.values())[episode % 3]
    step = env.reset()
    assert _all_finite(step)
    for t in range(max_steps):
      step = env.step(policy(t))
      assert _all_finite(step), (task, episode, t)
      if step.last():
        break
    if not step.last():
      ends.append('cut')
    else:
      ends.append('success' if env.task.success else env.task.failure_reason)
    rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
  return ends, rss


@pytest.mark.parametrize('task', TASKS)
def test_short_soak(task):
  # Every observation and reward stays finite (`_soak`), and no episode ends
  # in a blow-up: MuJoCo resets a diverged state, so finite observations
  # alone would not show one.
  ends, _ = _soak(task, episodes=3, max_steps=150)
  assert 'physics_divergence' not in ends, ends


@pytest.mark.long
@pytest.mark.parametrize('task', TASKS)
def test_long_soak_every_episode_ends_and_memory_is_flat(task):
  ends, rss = _soak(task, episodes=30, max_steps=100000)
  assert 'cut' not in ends and 'physics_divergence' not in ends, ends
  # Every episode changes the model (initial_successes=100 randomizes the
  # DLO; it is updated in place):
  # memory after the first 10 episodes must not keep growing.
  assert rss[-1] - rss[9] < 50 * 1024, rss  # KiB


_FRESH_PROCESS = r'''
import json, sys
import numpy as np
from dexdlo_suite import suite
from dexdlo_suite.tasks import observations
env = suite.load('dexdlo', sys.argv[1], task_kwargs={'initial_successes': 50},
                 environment_kwargs={'random_state': 11})
key = observations.observation_key(env.task, 'dlo_keypoint_positions')
rng = np.random.default_rng(2)
spec = env.action_spec()
obs = [env.reset().observation[key].tolist()]
for _ in range(30):
  obs.append(env.step(rng.uniform(spec.minimum, spec.maximum))
             .observation[key].tolist())
print(json.dumps(obs))
'''


@pytest.mark.parametrize('task', ['grab_right', 'bend'])
def test_same_seed_same_episode_in_a_fresh_process(task):
  runs = [json.loads(subprocess.run(
      [sys.executable, '-c', _FRESH_PROCESS, task], capture_output=True,
      text=True, check=True, timeout=300).stdout) for _ in range(2)]
  assert runs[0] == runs[1]
  env = suite.load('dexdlo', task, task_kwargs={'initial_successes': 50},
                   environment_kwargs={'random_state': 11})
  key = observations.observation_key(env.task, 'dlo_keypoint_positions')
  assert np.array_equal(env.reset().observation[key], np.array(runs[0][0]))


def test_same_seed_same_episode_in_a_subprocvecenv_worker():
  from dexdlo_suite import gym_env  # pylint: disable=g-import-not-at-top
  from stable_baselines3.common import vec_env  # pylint: disable=g-import-not-at-top

  def make():
    return gym_env.make_env('grab_right',
                            task_kwargs={'initial_successes': 50})

  rng = np.random.default_rng(4)
  actions = rng.uniform(-1, 1, size=(20, 20)).astype(np.float32)
  local = make()
  expected = [local.reset(seed=5)[0]]
  for action in actions:
    expected.append(local.step(action)[0])
  local.close()
  workers = vec_env.SubprocVecEnv([make])
  try:
    workers.seed(5)
    observed = [workers.reset()[0]]
    for action in actions:
      observed.append(workers.step(action[None])[0][0])
  finally:
    workers.close()
  np.testing.assert_array_equal(np.array(observed), np.array(expected))


def test_divergence_reaches_gymnasium_as_a_terminated_failure_with_reason():
  from dexdlo_suite import gym_env  # pylint: disable=g-import-not-at-top
  env = gym_env.make_env('grab_left')
  env.reset(seed=0)
  physics = env.unwrapped.dm_env.physics
  physics.bind(env.unwrapped.task.dlo.joints[3]).qvel = 1e9
  observation, reward, terminated, truncated, info = env.step(np.zeros(20))
  assert terminated and not truncated
  assert info['is_failure'] and info['failure_reason'] == 'physics_divergence'
  assert reward == 0.0 and np.all(np.isfinite(observation))
  env.close()
