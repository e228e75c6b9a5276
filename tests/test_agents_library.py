"""In-process tests of the library the binaries call: `agents.common` (task
kwargs, output directories, assets) and `agents.gaits` (what a gait is, how
it is played, and the cross-entropy search of `agents.gait_search`).

The binaries' own modules define absl flags and are run as subprocesses
(test_cli_errors.py, test_console_scripts.py, test_training.py, ...): two of
them imported into one process would define a flag twice."""

import os
import types

import numpy as np
import pytest

from agents import common
from agents import gaits
from dexdlo_suite.hands import shadow_hand_constants as hand_consts

NAMES = hand_consts.ACTUATOR_NAMES


# --- agents.common ---


def test_task_kwargs_are_a_json_object():
  assert common.parse_task_kwargs('') == {}
  assert common.parse_task_kwargs('{"weight_mass": 0.2}') == {
      'weight_mass': 0.2}
  with pytest.raises(common.UsageError, match='could not parse'):
    common.parse_task_kwargs('{weight_mass: 0.2}')
  with pytest.raises(common.UsageError, match='must be a JSON object'):
    common.parse_task_kwargs('[0.2]')


def test_check_task_names_what_is_wrong():
  common.check_task('pull', {'weight_mass': 0.2})
  with pytest.raises(common.UsageError, match="'pull' does not accept"):
    common.check_task('pull', {'bogus': 1})
  with pytest.raises(common.UsageError, match='Invalid task kwargs'):
    common.check_task('pull', {'weight_mass': 0.5})


def test_output_directories_are_made_or_refused_with_the_reason(tmp_path):
  nested = tmp_path / 'a' / 'b'
  common.make_output_dir(str(nested), '--logdir')
  assert nested.is_dir()
  common.make_output_dir(str(nested), '--logdir')  # Already there: fine.
  blocker = tmp_path / 'file'
  blocker.write_text('')
  with pytest.raises(common.UsageError,
                     match='--output: .* a file of that name exists'):
    common.make_output_dir(str(blocker), '--output')
  with pytest.raises(common.UsageError, match='is a file, not a directory'):
    common.make_output_dir(str(blocker / 'below'), '--output')


def test_the_shipped_assets_are_found():
  assert os.path.isfile(common.asset_path(gaits.SHIPPED_GAITS))


# --- agents.gaits ---


def _gait(mean=0.0, amplitude=0.0, phase=0.0, frequency=2.0):
  return {'mean': dict.fromkeys(NAMES, mean),
          'amplitude': dict.fromkeys(NAMES, amplitude),
          'phase_rad': dict.fromkeys(NAMES, phase),
          'frequency_hz': frequency}


def test_a_gait_is_mean_plus_amplitude_times_a_sinusoid_clipped():
  gait = _gait(mean=0.5, amplitude=0.25, phase=np.pi / 2, frequency=2.0)
  # t = 0: sin(pi / 2) = 1; t = 0.25 s: sin(2 pi 2 0.25 + pi / 2) = -1.
  np.testing.assert_allclose(gaits.normalized_gait_action(gait, 0, 0.01),
                             np.full(20, 0.75))
  np.testing.assert_allclose(gaits.normalized_gait_action(gait, 25, 0.01),
                             np.full(20, 0.25))
  high = _gait(mean=0.9, amplitude=0.5, phase=np.pi / 2)
  np.testing.assert_array_equal(gaits.normalized_gait_action(high, 0, 0.01),
                                np.ones(20))


def test_the_gait_action_spans_the_actuator_ranges():
  spec = types.SimpleNamespace(minimum=np.full(20, -0.5),
                               maximum=np.linspace(0.5, 2.0, 20))
  for unit, expected in ((1.0, spec.maximum), (-1.0, spec.minimum),
                         (0.0, (spec.minimum + spec.maximum) / 2)):
    gait = _gait(mean=unit)
    np.testing.assert_allclose(gaits.gait_action(spec, gait, 3, 0.01),
                               expected)


def test_the_search_parameters_map_to_a_gait_and_back():
  theta = np.random.RandomState(0).normal(scale=0.8, size=61)
  gait = gaits.gait_from_parameters(theta)
  assert sorted(gait['mean']) == sorted(NAMES)
  assert all(-1 <= v <= 1 for v in gait['mean'].values())
  assert all(0 <= v <= 1 for v in gait['amplitude'].values())
  np.testing.assert_allclose(gaits.parameters_from_gait(gait)[:40],
                             np.r_[theta[:20], np.abs(theta[20:40])],
                             atol=1e-9)
  np.testing.assert_allclose(gaits.parameters_from_gait(gait)[40:], theta[40:],
                             atol=1e-9)
  # The frequency: 1 to 5 Hz, 3 Hz in the middle.
  assert gaits.gait_from_parameters(np.zeros(61))['frequency_hz'] == 3.0
  assert gaits.gait_from_parameters(np.r_[np.zeros(60), -50.0])[
      'frequency_hz'] == pytest.approx(1.0)
  assert gaits.gait_from_parameters(np.r_[np.zeros(60), 50.0])[
      'frequency_hz'] == pytest.approx(5.0)


class _Reach:
  """A stand-in environment that pays, each step, minus the distance of the
  first actuator's target from 0.6 (in its normalized range [-1, 1]), and
  ends after 4 steps."""

  def __init__(self):
    self.task = types.SimpleNamespace(
        success=False, failure_reason=None,
        config=types.SimpleNamespace(action='target'))
    self._spec = types.SimpleNamespace(minimum=-np.ones(20),
                                       maximum=np.ones(20), shape=(20,))
    self.actions = []

  def action_spec(self):
    return self._spec

  def control_timestep(self):
    return 0.01

  def reset(self):
    self.actions = []
    return types.SimpleNamespace(last=lambda: False, reward=None)

  def step(self, action):
    self.actions.append(np.array(action))
    done = len(self.actions) == 4
    return types.SimpleNamespace(last=lambda: done,
                                 reward=-abs(action[0] - 0.6))


def test_a_gait_is_played_for_an_episode_or_max_steps():
  env = _Reach()
  gait = _gait(mean=0.6)
  assert gaits.play(env, gait) == dict(episode_return=0.0, steps=4,
                                       success=False, failure=None)
  result = gaits.play(env, _gait(mean=0.1), max_steps=2)
  assert result['steps'] == 2 and result['episode_return'] == pytest.approx(
      -1.0)


def test_a_gait_refuses_a_task_whose_action_is_a_target_change():
  env = _Reach()
  env.task.config.action = 'target_change'
  with pytest.raises(ValueError, match="this task's action is "
                     "'target_change'.*whose action is 'target'"):
    gaits.play(env, _gait(mean=0.6))
  assert env.actions == []


def test_the_search_finds_a_better_gait_and_reports_its_result():
  env = _Reach()
  logged = []
  gait, result = gaits.search(env, np.random.default_rng(0), iterations=6,
                              population=16, elite=4, episode_steps=4,
                              log=logged.append)
  assert len(logged) == 6
  assert result == gaits.play(env, gait, 4)
  # From N(0, 1): the first actuator's mean ends near 0.6 (a return of 0 is
  # the best; a gait at rest, mean 0, returns -2.4).
  assert result['episode_return'] > -0.4
  start = _gait(mean=0.6)
  _, near = gaits.search(env, np.random.default_rng(1), iterations=1,
                         population=4, elite=1, episode_steps=4,
                         log=logged.append, start=start, start_std=1e-6)
  assert near['episode_return'] == pytest.approx(0.0, abs=1e-4)


def test_a_missing_gait_names_those_the_file_has(tmp_path):
  with pytest.raises(ValueError, match='has no gait for .end_tip_control.; '
                     'it has: grab_left, grab_right, pull'):
    gaits.check_gait('end_tip_control', None)
  empty = tmp_path / 'gaits.json'
  empty.write_text('{}')
  with pytest.raises(ValueError, match='it has: none'):
    gaits.check_gait('pull', str(empty))
