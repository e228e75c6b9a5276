"""The benchmark binary's measurements run and are consistent (short runs)."""

import types

import mujoco
import numpy as np
import pytest

from agents import benchmarks
from dexdlo_suite import suite


def _recording_mjdata(monkeypatch):
  """Makes `mujoco.MjData` record the MjData it makes (`_replay`'s)."""
  made = []
  real = mujoco.MjData

  def make(model):
    made.append(real(model))
    return made[-1]

  monkeypatch.setattr(mujoco, 'MjData', make)
  return made


def test_the_replay_lands_on_the_environments_own_states(monkeypatch):
  # The ceiling is only meaningful if the replay steps the same states: each
  # control step replayed from the snapshot before it lands where the
  # environment landed, in its qpos, qvel and act.
  env = suite.load('dexdlo', 'grab_right', environment_kwargs={'random_state': 0})
  env.reset()
  data, model = env.physics.data.ptr, env.physics.model.ptr
  made = _recording_mjdata(monkeypatch)
  actions = benchmarks.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 5)
  for action in actions:
    state = benchmarks._snapshot(data)  # pylint: disable=protected-access
    env.step(action)
    seconds = benchmarks._replay([(model, state, data.ctrl.copy())])  # pylint: disable=protected-access
    assert np.isfinite(seconds) and seconds > 0
    replayed = made[-1]
    for field in ('qpos', 'qvel', 'act'):
      np.testing.assert_allclose(getattr(replayed, field), getattr(data, field),
                                 rtol=0, atol=1e-12, err_msg=field)
  assert len(made) == len(actions)


class _Clock:
  """A perf_counter for `agents.benchmarks` that a test drives: each
  environment step takes ENV_STEP s and each `mujoco.mj_step` outside it
  MJ_STEP s."""
  ENV_STEP = 0.010
  MJ_STEP = 0.001

  def __init__(self, monkeypatch, env):
    self.now = 0.0
    self._in_env = False
    monkeypatch.setattr(benchmarks, 'time',
                        types.SimpleNamespace(perf_counter=lambda: self.now))
    env_step, mj_step = env.step, mujoco.mj_step

    def step(action):
      self._in_env = True
      try:
        return env_step(action)
      finally:
        self._in_env = False
        self.now += self.ENV_STEP

    def physics_step(model, data, nstep=1):
      mj_step(model, data, nstep)
      if not self._in_env:
        self.now += self.MJ_STEP * nstep

    monkeypatch.setattr(env, 'step', step)
    monkeypatch.setattr(mujoco, 'mj_step', physics_step)


def test_measure_steps_reports_the_rates_of_the_time_spent(monkeypatch):
  env = suite.load('dexdlo', 'end_tip_control',
                   environment_kwargs={'random_state': 0})
  _Clock(monkeypatch, env)
  actions = benchmarks.random_actions(env.action_spec(),
                                     np.random.RandomState(0), 20)
  result = benchmarks.measure_steps(env, actions, block=10)
  # 10 ms an environment step, 5 substeps of 1 ms a replayed one.
  assert (result['steps'], result['episodes_ended']) == (20, 0)
  assert result['env_steps_per_s'] == pytest.approx(100.0)
  assert result['physics_steps_per_s'] == pytest.approx(200.0)
  assert result['overhead'] == pytest.approx(1.0)
  assert result['overhead_median_block'] == pytest.approx(1.0)
  assert result['env_steps_per_s_best_block'] == pytest.approx(100.0)
  assert result['physics_steps_per_s_best_block'] == pytest.approx(200.0)
  assert result['reset_ms_in_run'] is None
  table = benchmarks.format_table([dict(
      result, task='end_tip_control', vec_steps_per_s={})])
  row = table.splitlines()[2]
  assert row.startswith('| end_tip_control ') and '| 100 ' in row, table
  assert '| 200 ' in row and '| 100% ' in row, table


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


def test_measure_vec_reports_throughput_and_scaling(monkeypatch):
  # Each perf_counter reading 1 s after the last: every block of
  # 20 // 2 = 10 vector steps takes 1 s, so n environments make 10 n steps/s.
  clock = iter(range(10**6))
  monkeypatch.setattr(benchmarks, 'time', types.SimpleNamespace(
      perf_counter=lambda: float(next(clock))))
  result = benchmarks.measure_vec('bend', 0, [1, 2], steps=20, rounds=2)
  assert result['vec_steps_per_s'] == {1: 10.0, 2: 20.0}
  assert result['vec_samples'] == {1: [10.0, 10.0], 2: [20.0, 20.0]}
  assert result['vec_scaling'] == 2.0
  assert result['vec_scaling_interval'] is None  # 2 rounds: too few
