"""The benchmark binary's measurements run and are consistent (short runs)."""

import numpy as np
import pytest

from agents import benchmarks
from dexdlo_suite import suite


def test_physics_replay_reproduces_the_environment_states():
  # The ceiling is only meaningful if the replay steps the same states: one
  # replayed control step from a snapshot lands where the env landed.
  env = suite.load('dexdlo', 'grab_right', environment_kwargs={'random_state': 0})
  env.reset()
  data = env.physics.data.ptr
  actions = benchmarks.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 5)
  for action in actions:
    state = benchmarks._snapshot(data)  # pylint: disable=protected-access
    env.step(action)
  import mujoco  # pylint: disable=g-import-not-at-top
  replay = mujoco.MjData(env.physics.model.ptr)
  model = env.physics.model.ptr
  seconds = benchmarks._replay([(model, state, data.ctrl.copy())])  # pylint: disable=protected-access
  assert seconds > 0
  # _replay steps its own MjData; redo it here to compare the landing state.
  qpos, qvel, act, warmstart = state
  replay.qpos[:], replay.qvel[:], replay.act[:] = qpos, qvel, act
  replay.qacc_warmstart[:], replay.ctrl[:] = warmstart, data.ctrl
  mujoco.mj_step(model, replay, benchmarks.PHYSICS_SUBSTEPS)
  np.testing.assert_allclose(replay.qpos, data.qpos, atol=1e-9)


def test_measure_steps_reports_positive_rates():
  env = suite.load('dexdlo', 'end_tip_control',
                   environment_kwargs={'random_state': 0})
  actions = benchmarks.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 20)
  result = benchmarks.measure_steps(env, actions, block=10)
  assert result['steps'] == 20
  assert result['env_steps_per_s'] > 0 and result['physics_steps_per_s'] > 0
  assert np.isfinite(result['overhead'])
  table = benchmarks.format_table([dict(
      result, task='end_tip_control', vec_steps_per_s={})])
  assert 'end_tip_control' in table


def test_median_interval_is_the_order_statistics_interval():
  # The 95 % distribution-free interval of a median is (x_(k), x_(n+1-k))
  # with, from the binomial tables: n=6: k=1, n=10: k=2, n=20: k=6,
  # n=40: k=14; below n=6 no interval reaches 95 %.
  for n, k in ((6, 1), (10, 2), (20, 6), (40, 14)):
    values = np.random.RandomState(n).permutation(np.arange(1.0, n + 1))
    assert benchmarks.median_interval(values) == (k, n + 1 - k), n
  assert benchmarks.median_interval([3.0, 1.0, 2.0, 5.0, 4.0]) is None
  # Beyond 1023 rounds 2.0 ** n overflows a float; the normal approximation
  # puts k at n/2 - 1.96 sqrt(n)/2 = 956.2 for n = 2000.
  low, high = benchmarks.median_interval(np.arange(1.0, 2001))
  assert 954 <= low <= 958 and high == 2001 - low
  # Its coverage, over 2000 samples of 20 from a skewed distribution, is at
  # least the stated level (exactly 95.9 % for n=20; sd 0.45 % here).
  rng = np.random.RandomState(0)
  hits = 0
  for _ in range(2000):
    low, high = benchmarks.median_interval(rng.exponential(size=20))
    hits += low <= np.log(2.0) <= high
  assert hits / 2000 > 0.94


def test_measure_vec_reports_throughput_and_scaling():
  result = benchmarks.measure_vec('bend', 0, [1, 2], steps=20, rounds=2)
  assert set(result['vec_steps_per_s']) == {1, 2}
  assert all(v > 0 for v in result['vec_steps_per_s'].values())
  samples = result['vec_samples']
  assert len(samples[1]) == len(samples[2]) == 2
  assert result['vec_steps_per_s'][2] == pytest.approx(np.median(samples[2]))
  # The scaling pairs the sizes within each round.
  assert result['vec_scaling'] == pytest.approx(
      np.median(np.array(samples[2]) / np.array(samples[1])))
  assert result['vec_scaling_interval'] is None  # 2 rounds: too few
