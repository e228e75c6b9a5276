"""The fast control step (`environment.Environment`, `fast_step=True`) is
composer's step, bit for bit.

Each test runs the same seeded episodes twice -- through the fast path and
through composer's own loop (`fast_step=False`) -- and compares every
observation, reward, discount, step type, the task's status and the physics
state, with randomization and noise off and on (a curriculum at 1000
successes redraws the DLO, so its resets change the model), through MuJoCo
warnings raised at each of the five substeps, and with a substep hook (the
fast path must then step as composer does).
"""

import functools

import mujoco
import numpy as np
import pytest

from dm_control.rl import control
from dexdlo_suite import suite

TASKS = suite.TASK_NAMES
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _load(task, fast, task_kwargs=None, **environment_kwargs):
  return suite.load('dexdlo', task, task_kwargs=task_kwargs,
                    environment_kwargs=dict(random_state=5, fast_step=fast,
                                            **environment_kwargs))


def _record(env, timestep):
  physics = env.physics
  return (int(timestep.step_type), timestep.reward, timestep.discount,
          {name: value.copy() for name, value in timestep.observation.items()},
          env.task.failure_reason, env.task.success, env.task.step_count,
          physics.data.qpos.tobytes(), physics.data.qvel.tobytes(),
          physics.data.ctrl.tobytes(), float(physics.data.time),
          env.random_state.get_state()[1].tobytes(),
          env.random_state.get_state()[2])


def _assert_same(fast, slow):
  assert len(fast) == len(slow)
  for step, (a, b) in enumerate(zip(fast, slow)):
    assert a[:3] == b[:3], step
    assert a[3].keys() == b[3].keys(), step
    for name in a[3]:
      assert a[3][name].dtype == b[3][name].dtype, (step, name)
      assert np.array_equal(a[3][name], b[3][name]), (step, name)
      assert a[3][name].tobytes() == b[3][name].tobytes(), (step, name)
    assert a[4:] == b[4:], step


def _run(env, steps, reset_every=None, poke=None):
  """Random actions for `steps` steps (resetting after a last step, and
  every `reset_every` steps); `poke(env, i)` may change the physics first."""
  spec = env.action_spec()
  rng = np.random.RandomState(11)
  records = [_record(env, env.reset())]
  for i in range(steps):
    action = rng.uniform(spec.minimum, spec.maximum)
    if poke is not None:
      poke(env, i)
    if reset_every and i % reset_every == reset_every - 1:
      timestep = env.reset()
    else:
      timestep = env.step(action)
    records.append(_record(env, timestep))
  return records


def _blow_up(env, i):
  if i == 25:
    env.physics.bind(env.task.dlo.joints[5]).qvel = 1e9
  if i == 90:
    env.physics.bind(env.task.dlo.joints[3]).qpos = np.nan


@pytest.mark.parametrize('task', TASKS)
@pytest.mark.parametrize('task_kwargs', [None, {'initial_successes': 1000}],
                         ids=['plain', 'randomized'])
def test_fast_step_is_composers_step_bit_for_bit(task, task_kwargs):
  fast = _load(task, True, task_kwargs)
  slow = _load(task, False, task_kwargs)
  fast.reset()
  slow.reset()
  assert fast._can_step_fast()  # pylint: disable=protected-access
  assert not slow._can_step_fast()  # pylint: disable=protected-access
  poke = _blow_up if task_kwargs is None else None
  _assert_same(_run(fast, 160, reset_every=70, poke=poke),
               _run(slow, 160, reset_every=70, poke=poke))


def test_an_unverified_dm_control_runs_composers_own_paths(monkeypatch):
  """Under a dm_control release the fast step was not verified on, the
  environment is composer.Environment: the same episodes, through
  composer's own step and observation updater."""
  from dexdlo_suite import environment  # pylint: disable=g-import-not-at-top
  assert environment.internals_verified()
  assert not environment.internals_verified('99.0.0')
  kwargs = {'initial_successes': 1000}
  verified = _load('bend', True, kwargs)
  monkeypatch.setattr(environment, 'VERIFIED_DM_CONTROL', ())
  plain = _load('bend', True, kwargs)
  assert not plain.fast_step
  assert (type(plain._observation_updater)  # pylint: disable=protected-access
          is not environment._Updater)  # pylint: disable=protected-access
  _assert_same(_run(plain, 120, reset_every=40),
               _run(verified, 120, reset_every=40))


def test_recompiling_every_episode_and_ablations_too():
  kwargs = {'initial_successes': 40,
            'observation_ablations': ('nine_keypoints',)}
  fast = _load('grab_left', True, kwargs, recompile_mjcf_every_episode=True)
  slow = _load('grab_left', False, kwargs, recompile_mjcf_every_episode=True)
  _assert_same(_run(fast, 120, reset_every=40), _run(slow, 120, reset_every=40))


class _WarningAtSubstep:
  """Wraps mujoco.mj_step1 (which both paths call once per substep) to
  raise a MuJoCo warning counter at the given substep of one control step."""

  def __init__(self, monkeypatch):
    self._step1 = mujoco.mj_step1
    self.countdown = None
    monkeypatch.setattr(mujoco, 'mj_step1', self)

  def __call__(self, model, data):
    self._step1(model, data)
    if self.countdown is not None:
      self.countdown -= 1
      if self.countdown < 0:
        data.warning[_BADQACC].number += 1
        self.countdown = None


@pytest.mark.parametrize('substep', range(5))
def test_a_warning_at_any_substep_ends_the_step_as_composer_does(
    monkeypatch, substep):
  warning = _WarningAtSubstep(monkeypatch)

  def poke(env, i):
    if i in (20, 45):
      warning.countdown = substep

  runs = []
  for fast in (True, False):
    env = _load('pull', fast, {'initial_successes': 1000})
    runs.append(_run(env, 70, poke=poke))
    updater = env._observation_updater  # pylint: disable=protected-access
    runs[-1].append(updater._step_counter)  # pylint: disable=protected-access
  fast_run, slow_run = runs
  assert fast_run.pop() == slow_run.pop()
  _assert_same(fast_run, slow_run)
  assert [r[4] for r in fast_run].count('physics_divergence') == 2


def test_a_warning_raises_like_composer_when_asked_to():
  for fast in (True, False):
    env = _load('bend', fast, raise_exception_on_physics_error=True)
    env.reset()
    env.step(np.zeros(20))
    env.physics.bind(env.task.dlo.joints[5]).qvel = 1e9
    with pytest.raises(control.PhysicsError, match='BADQACC'):
      env.step(np.zeros(20))


def test_a_substep_hook_takes_composers_loop():
  calls = []
  envs = []
  for fast in (True, False):
    env = _load('end_tip_control', fast, {'initial_successes': 1000})
    env.add_extra_hook('after_substep',
                       lambda physics, random_state: calls.append(1))
    envs.append(env)
  assert not envs[0]._can_step_fast()  # pylint: disable=protected-access
  _assert_same(_run(envs[0], 30), _run(envs[1], 30))
  assert len(calls) == 2 * 30 * 5


def test_a_time_limit_ends_episodes_as_in_composer():
  fast = _load('grab_right', True, time_limit=0.25)
  slow = _load('grab_right', False, time_limit=0.25)
  fast_run, slow_run = _run(fast, 60), _run(slow, 60)
  _assert_same(fast_run, slow_run)
  assert [r[0] for r in fast_run].count(2) >= 2  # LAST steps.


@pytest.mark.parametrize('task, ablations', [
    ('grab_left', ()), ('end_tip_control', ()), ('pull', ('nine_keypoints',))])
def test_the_compiled_contact_test_gives_the_definitions_episodes(
    task, ablations, monkeypatch):
  """`_contact.c` against the definition, which runs where it is not
  built."""
  from dexdlo_suite import geometry  # pylint: disable=g-import-not-at-top
  if geometry._contact is None:  # pylint: disable=protected-access
    pytest.skip('dexdlo_suite._contact is not built (no C compiler when the '
                'package was installed).')
  kwargs = {'initial_successes': 1000, 'observation_ablations': ablations}
  compiled = _load(task, True, kwargs)
  monkeypatch.setattr(geometry, 'COMPILED', False)
  definition = _load(task, True, kwargs)
  assert isinstance(compiled.task._measurement.contact_states,  # pylint: disable=protected-access
                    functools.partial)
  assert not isinstance(definition.task._measurement.contact_states,  # pylint: disable=protected-access
                        functools.partial)
  _assert_same(_run(compiled, 150, reset_every=50),
               _run(definition, 150, reset_every=50))
