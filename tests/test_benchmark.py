"""The benchmark binary's measurements run and are consistent (short runs)."""

import numpy as np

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
