"""`tasks.divergence`: when a step's physics cannot be trusted, on
constructed states (the rules MuJoCo's own checks would otherwise reach
first) and on a real MjData's arrays."""

import logging
import types

import mujoco
import numpy as np
import pytest

from dexdlo_suite import suite
from dexdlo_suite.tasks import divergence
from dexdlo_suite.tasks import measurement


def _views(qpos=None, qvel=None, warnings=None):
  """Stand-ins for `measurement.DataViews`: what `cause` reads."""
  return types.SimpleNamespace(
      qpos=np.zeros(30) if qpos is None else np.asarray(qpos, float),
      qvel=np.zeros(29) if qvel is None else np.asarray(qvel, float),
      warnings=(np.zeros(int(mujoco.mjtWarning.mjNWARNING), np.int32)
                if warnings is None else warnings))


def _cause(**state):
  views = _views()
  snapshot = divergence.warning_snapshot(views)
  for name, value in state.items():
    getattr(views, name)[:] = value
  return divergence.cause(views, snapshot)


def test_a_healthy_state_has_no_cause():
  assert _cause() is None
  assert _cause(qvel=np.linspace(-999.0, 999.0, 29),
                qpos=np.linspace(-50.0, 50.0, 30)) is None


@pytest.mark.parametrize('speed', [1000.001, -1000.001, 2e3, 1e9])
def test_a_joint_speed_above_1e3_is_a_divergence(speed):
  qvel = np.zeros(29)
  qvel[7] = speed
  assert _cause(qvel=qvel) == 'speed above 1000'


@pytest.mark.parametrize('speed', [999.0, 1000.0, -1000.0])
def test_a_speed_up_to_1e3_is_not(speed):
  qvel = np.zeros(29)
  qvel[7] = speed
  assert _cause(qvel=qvel) is None


def test_many_fast_joints_below_the_limit_are_not():
  # Their sum of squares passes the fast path's bound: the full test
  # decides, on each speed.
  assert _cause(qvel=np.full(29, 990.0)) is None
  qvel = np.full(29, 990.0)
  qvel[-1] = 1001.0
  assert _cause(qvel=qvel) == 'speed above 1000'


@pytest.mark.parametrize('field, value', [
    ('qpos', np.nan), ('qpos', np.inf), ('qpos', -np.inf), ('qvel', np.nan),
    ('qvel', np.inf)])
def test_a_non_finite_state_is_a_divergence(field, value):
  array = np.zeros(30 if field == 'qpos' else 29)
  array[3] = value
  assert _cause(**{field: array}) == 'non-finite state'


def test_new_mujoco_warnings_are_named_and_come_first():
  views = _views()
  snapshot = divergence.warning_snapshot(views)
  assert isinstance(snapshot, bytes)
  views.warnings[int(mujoco.mjtWarning.mjWARN_BADQACC)] += 1
  assert divergence.cause(views, snapshot) == (
      'MuJoCo warning mjWARN_BADQACC')
  views.warnings[int(mujoco.mjtWarning.mjWARN_CONTACTFULL)] += 2
  views.qpos[0] = np.nan
  assert divergence.cause(views, snapshot) == (
      'MuJoCo warning mjWARN_BADQACC, mjWARN_CONTACTFULL')
  # Warnings counted before the step are not new.
  assert divergence.cause(views, divergence.warning_snapshot(views)) == (
      'non-finite state')


def test_other_mujoco_warnings_are_not_a_divergence():
  views = _views()
  snapshot = divergence.warning_snapshot(views)
  views.warnings[int(mujoco.mjtWarning.mjWARN_INERTIA)] += 1
  assert divergence.cause(views, snapshot) is None


def test_the_rules_read_a_real_mjdatas_arrays():
  env = suite.load('dexdlo', 'grab_right')
  env.reset()
  views = measurement.data_views(env.physics)
  snapshot = divergence.warning_snapshot(views)
  assert divergence.cause(views, snapshot) is None
  env.physics.data.qvel[-1] = 1500.0  # Written, not stepped: no warning.
  assert divergence.cause(views, snapshot) == 'speed above 1000'
  env.physics.data.qpos[0] = np.nan
  assert divergence.cause(views, snapshot) == 'non-finite state'


def test_the_divergence_is_logged_once(monkeypatch, caplog):
  monkeypatch.setattr(divergence, '_LOGGED', False)
  with caplog.at_level(logging.WARNING):
    divergence.log_once('non-finite state')
    divergence.log_once('speed above 1000')
  messages = [r.getMessage() for r in caplog.records]
  assert len(messages) == 1
  assert 'Physics diverged (non-finite state)' in messages[0]
  assert "'physics_divergence'" in messages[0]
