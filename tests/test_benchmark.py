"""The benchmark binary's measurements run and are consistent (short runs)."""

import os

import numpy as np
import pytest

from agents import benchmark
from dexdlo_suite import suite


def test_physics_replay_reproduces_the_environment_states():
  # The ceiling is only meaningful if the replay steps the same states: one
  # replayed control step from a snapshot lands where the env landed.
  env = suite.load('dexdlo', 'grab_right', environment_kwargs={'random_state': 0})
  env.reset()
  data = env.physics.data.ptr
  actions = benchmark.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 5)
  for action in actions:
    state = benchmark._snapshot(data)  # pylint: disable=protected-access
    env.step(action)
  import mujoco  # pylint: disable=g-import-not-at-top
  replay = mujoco.MjData(env.physics.model.ptr)
  model = env.physics.model.ptr
  seconds = benchmark._replay([(model, state, data.ctrl.copy())])  # pylint: disable=protected-access
  assert seconds > 0
  # _replay steps its own MjData; redo it here to compare the landing state.
  qpos, qvel, act, warmstart = state
  replay.qpos[:], replay.qvel[:], replay.act[:] = qpos, qvel, act
  replay.qacc_warmstart[:], replay.ctrl[:] = warmstart, data.ctrl
  mujoco.mj_step(model, replay, benchmark.PHYSICS_SUBSTEPS)
  np.testing.assert_allclose(replay.qpos, data.qpos, atol=1e-9)


def test_measure_steps_and_split_report_positive_rates():
  env = suite.load('dexdlo', 'end_tip_control',
                   environment_kwargs={'random_state': 0})
  actions = benchmark.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 20)
  result = benchmark.measure_steps(env, actions, block=10)
  assert result['steps'] == 20
  assert result['env_steps_per_s'] > 0 and result['physics_steps_per_s'] > 0
  assert np.isfinite(result['overhead'])
  split = benchmark.measure_split(env, actions)
  assert set(split['share']) >= {'physics', 'observables', 'measure',
                                 'reward_and_termination', 'action'}
  assert split['share']['physics'] > 0.3  # physics is most of a step
  table = benchmark.format_table([dict(
      result, task='end_tip_control', split=split, vec_steps_per_s={})])
  assert 'end_tip_control' in table


def test_median_interval_is_the_order_statistics_interval():
  # The 95 % distribution-free interval of a median is (x_(k), x_(n+1-k))
  # with, from the binomial tables: n=6: k=1, n=10: k=2, n=20: k=6,
  # n=40: k=14; below n=6 no interval reaches 95 %.
  for n, k in ((6, 1), (10, 2), (20, 6), (40, 14)):
    values = np.random.RandomState(n).permutation(np.arange(1.0, n + 1))
    assert benchmark.median_interval(values) == (k, n + 1 - k), n
  assert benchmark.median_interval([3.0, 1.0, 2.0, 5.0, 4.0]) is None
  # Beyond 1023 rounds 2.0 ** n overflows a float; the normal approximation
  # puts k at n/2 - 1.96 sqrt(n)/2 = 956.2 for n = 2000.
  low, high = benchmark.median_interval(np.arange(1.0, 2001))
  assert 954 <= low <= 958 and high == 2001 - low
  # Its coverage, over 2000 samples of 20 from a skewed distribution, is at
  # least the stated level (exactly 95.9 % for n=20; sd 0.45 % here).
  rng = np.random.RandomState(0)
  hits = 0
  for _ in range(2000):
    low, high = benchmark.median_interval(rng.exponential(size=20))
    hits += low <= np.log(2.0) <= high
  assert hits / 2000 > 0.94


def test_the_constant_work_env_repeats_one_step():
  env = benchmark.ConstantWorkEnv('grab_right', seed=0, settle_steps=5)
  observation, _ = env.reset()
  data = env._data  # pylint: disable=protected-access
  landings = []
  actions = np.random.RandomState(0).uniform(
      -1, 1, (3,) + env.action_space.shape)
  for action in actions:
    step_observation, reward, terminated, truncated, _ = env.step(
        action.astype(np.float32))
    landings.append(data.qpos.copy())
    np.testing.assert_array_equal(step_observation, observation)
    assert (reward, terminated, truncated) == (0.0, False, False)
  # Whatever the action, every step starts from the same state: same work.
  np.testing.assert_array_equal(landings[0], landings[1])
  np.testing.assert_array_equal(landings[0], landings[2])
  env.close()
  # Sized to a grab_right step (physics 5 substeps of a varying state plus
  # the Python around them): a few substeps of the fixed state, not 1 or 50.
  assert 3 <= benchmark.constant_work_substeps('grab_right', 0, blocks=2) <= 15


def test_measure_vec_reports_both_environments():
  result = benchmark.measure_vec('bend', 0, [1, 2], steps=20, rounds=2,
                                 reference=True)
  for kind in ('vec', 'vec_reference'):
    assert set(result[f'{kind}_steps_per_s']) == {1, 2}
    assert all(v > 0 for v in result[f'{kind}_steps_per_s'].values())
    assert len(result[f'{kind}_samples'][2]) == 2
    assert result[f'{kind}_scaling'] > 0
    assert result[f'{kind}_scaling_interval'] is None  # 2 rounds: too few
  assert result['vec_reference_substeps'] >= 1


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2,
                    reason='needs 2 cores to compare 2 processes with 1')
def test_measure_machine_reports_the_machine_probe():
  result = benchmark.measure_machine('bend', 0, seconds=0.5, rounds=1,
                                     repeats=100)
  # What the figures are depends on how busy the machine is, not on this
  # code: only what each is (a time, a spread, a correlation, a ratio of
  # two processes' throughput to one's) is checked.
  assert result['repeat_step_us'] > 0
  assert 0 <= result['repeat_step_cv'] < float('inf')
  assert -1 <= result['repeat_step_lag1'] <= 1
  (scaling,) = result['parallel_compute_scaling']
  assert 0 < scaling < 2.5
