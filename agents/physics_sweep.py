r"""Physics-settings sweep: speed (interleaved A/B) and fidelity of each.

Each setting is applied to the scene's MJCF before it compiles (the arena's
`<option>`, or the hand's contact bits), so that a setting that changes
allocations (cone, jacobian) is compiled properly rather than poked into a
running model. All environments are built first; their timed blocks then
alternate (each round in a new random order) so that every setting sees
the same machine load, and each setting is reported by its median and best block.
With `--fidelity` each setting also runs the measurements of
`tests/test_fidelity.py` and passes only if all are inside the thresholds.

  MENAGERIE_ROOT=/work/shared/menagerie MUJOCO_GL=egl PYTHONPATH=. \
    python -m agents.physics_sweep --task=grab_right --steps=150 \
    --repeats=8 --fidelity --output=/tmp/sweep.json
"""

import contextlib
import importlib.util
import json
import os
import time

from absl import app
from absl import flags
import mujoco
import numpy as np

from dexdlo_suite import arena as arena_module
from dexdlo_suite import suite
from dexdlo_suite.hands import shadow_hand

# name -> changes to <option> (and its <flag>); keys starting with '_' are
# handled by `_apply_hand`.
SETTINGS = {
    'shipped': {},  # assets/arena.xml as it is
    # The settings before the speed issue: line search 10, islands on.
    'before_speed_issue': {'ls_iterations': 10, 'flag': {'island': 'enable'}},
    'noisland': {'flag': {'island': 'disable'}},
    'tol1e-6': {'tolerance': 1e-6},
    'it20_ls5': {'iterations': 20, 'ls_iterations': 5},
    'ls3': {'ls_iterations': 3},
    'sparse': {'jacobian': 'sparse'},
    'dense': {'jacobian': 'dense'},
    'euler': {'integrator': 'Euler'},
    'impratio10': {'impratio': 10},
    'elliptic': {'cone': 'elliptic'},
    'elliptic_impratio10': {'cone': 'elliptic', 'impratio': 10},
    'CG': {'solver': 'CG'},
    'PGS': {'solver': 'PGS'},
    'noslip3': {'noslip_iterations': 3},
    'nowarmstart': {'flag': {'warmstart': 'disable'}},
    'nonativeccd': {'flag': {'nativeccd': 'disable'}},
    'hand_no_self_collision': {'_hand_self_collision': False},
    'noisland_ls5': {'flag': {'island': 'disable'}, 'ls_iterations': 5},
    'noisland_it20_ls5': {'flag': {'island': 'disable'}, 'iterations': 20,
                          'ls_iterations': 5},
}

_SETTINGS = flags.DEFINE_list('settings', list(SETTINGS),
                              'Settings to compare; the first is the '
                              'reference.')
_TASK = flags.DEFINE_enum('task', 'grab_right', suite.TASK_NAMES,
                         'Task to time.')
_STEPS = flags.DEFINE_integer('steps', 150, 'Control steps per block.')
_REPEATS = flags.DEFINE_integer('repeats', 6, 'Blocks per setting.')
_FIDELITY = flags.DEFINE_boolean('fidelity', False,
                                 'Also run the fidelity measurements.')
_OUTPUT = flags.DEFINE_string('output', None, 'Where to write the JSON.')

_ACTIVE = {}
_ARENA_BUILD = arena_module.DLOArena._build  # pylint: disable=protected-access
_HAND_BUILD = shadow_hand.ShadowHand._build  # pylint: disable=protected-access


def _arena_build(self, *args, **kwargs):
  _ARENA_BUILD(self, *args, **kwargs)
  option = self.mjcf_model.option
  for key, value in _ACTIVE.items():
    if key == 'flag':
      for flag, state in value.items():
        setattr(option.flag, flag, state)
    elif not key.startswith('_'):
      setattr(option, key, value)


def _hand_build(self, *args, **kwargs):
  _HAND_BUILD(self, *args, **kwargs)
  if _ACTIVE.get('_hand_self_collision', True):
    return
  # Hand collision geoms keep contype 1 (they touch the DLO, contype 2 /
  # conaffinity 1, and the floor) but accept no hand partner.
  for geom in self.mjcf_model.find_all('geom'):
    if geom.contype != 0 and geom.conaffinity != 0:
      geom.conaffinity = 0


@contextlib.contextmanager
def applied(setting):
  """Scenes built inside use `SETTINGS[setting]`."""
  arena_module.DLOArena._build = _arena_build  # pylint: disable=protected-access
  shadow_hand.ShadowHand._build = _hand_build  # pylint: disable=protected-access
  _ACTIVE.clear()
  _ACTIVE.update(SETTINGS[setting])
  try:
    yield
  finally:
    _ACTIVE.clear()
    arena_module.DLOArena._build = _ARENA_BUILD  # pylint: disable=protected-access
    shadow_hand.ShadowHand._build = _HAND_BUILD  # pylint: disable=protected-access


def _fidelity_module():
  path = os.path.join(os.path.dirname(os.path.dirname(__file__)), 'tests',
                      'test_fidelity.py')
  spec = importlib.util.spec_from_file_location('test_fidelity', path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


def fidelity(fid):
  """The fidelity measurements (mm, %, mm/s) and whether all pass."""
  gap_random = fid.measure_gaps_random()
  gap_fall, depth, speed = fid.measure_fall_onto_hand()
  stretch, loaded = fid.measure_hanging_stretch()
  slip, reach = fid.measure_hold()
  passed = (gap_random < fid.MAX_GAP and gap_fall < fid.MAX_GAP
            and depth < fid.MAX_PENETRATION and speed < fid.MAX_REST_SPEED
            and loaded and stretch < fid.MAX_STRETCH
            and slip < fid.MAX_SLIP and reach < fid.HOLD_REACH)
  return passed, {
      'gap_random_mm': gap_random * 1e3, 'gap_fall_mm': gap_fall * 1e3,
      'rest_depth_mm': depth * 1e3, 'rest_speed_mm_s': speed * 1e3,
      'stretch_pct': stretch * 100, 'hold_slip_mm': slip * 1e3,
      'hold_reach_mm': reach * 1e3}


def _block(env, actions):
  """(env steps/s, physics steps/s, unstable) of one block."""
  env.reset()
  model, data = env.physics.model.ptr, env.physics.data.ptr
  snapshots, elapsed, unstable = [], 0.0, False
  for action in actions:
    state = (data.qpos.copy(), data.qvel.copy(), data.act.copy(),
             data.qacc_warmstart.copy())
    start = time.perf_counter()
    try:
      timestep = env.step(action)
    except Exception:  # pylint: disable=broad-except
      timestep, unstable = None, True  # dm_control's PhysicsError
    elapsed += time.perf_counter() - start
    if timestep is None or timestep.last():
      env.reset()
      data = env.physics.data.ptr
      continue
    snapshots.append((state, data.ctrl.copy()))
  replay = mujoco.MjData(model)
  start = time.perf_counter()
  for (qpos, qvel, act, warmstart), ctrl in snapshots:
    replay.qpos[:], replay.qvel[:], replay.act[:] = qpos, qvel, act
    replay.qacc_warmstart[:], replay.ctrl[:] = warmstart, ctrl
    for _ in range(5):
      mujoco.mj_step(model, replay)
  physics = len(snapshots) / max(time.perf_counter() - start, 1e-9)
  return len(actions) / elapsed, physics, unstable


def main(argv):
  del argv
  unknown = [s for s in _SETTINGS.value if s not in SETTINGS]
  if unknown:
    raise app.UsageError(f'Unknown settings {unknown}; known: '
                         f'{", ".join(SETTINGS)}.')
  names = _SETTINGS.value
  envs = {}
  for name in names:
    with applied(name):
      envs[name] = suite.load('dexdlo', _TASK.value,
                              environment_kwargs={'random_state': 0})
  spec = envs[names[0]].action_spec()
  actions = np.random.RandomState(0).uniform(
      spec.minimum, spec.maximum, size=(_STEPS.value,) + spec.shape)
  runs = {name: [] for name in names}
  order = np.random.RandomState(1)
  for _ in range(_REPEATS.value):
    # A fresh order each round: no setting always follows the same one.
    for i in order.permutation(len(names)):
      runs[names[i]].append(_block(envs[names[i]], actions))
  results = {}
  reference = np.median([r[0] for r in runs[names[0]]])
  reference_best = max(r[0] for r in runs[names[0]])
  fid = _fidelity_module() if _FIDELITY.value else None
  for name in names:
    env_rates = [r[0] for r in runs[name]]
    result = {
        'env_steps_per_s': float(np.median(env_rates)),
        'physics_steps_per_s': float(np.median([r[1] for r in runs[name]])),
        'env_best': float(max(env_rates)),
        'relative_median': float(np.median(env_rates) / reference),
        'relative_best': float(max(env_rates) / reference_best),
        'unstable': any(r[2] for r in runs[name]),
    }
    if fid is not None:
      with applied(name):
        try:
          passed, figures = fidelity(fid)
        except Exception as error:  # pylint: disable=broad-except
          passed, figures = False, {'error': str(error)[:120]}
      result['fidelity_pass'] = bool(passed and not result['unstable'])
      result.update(figures)
    results[name] = result
    line = (f'{name:24s} env {result["env_steps_per_s"]:5.0f}/s (x'
            f'{result["relative_median"]:.2f}; best x'
            f'{result["relative_best"]:.2f})  physics '
            f'{result["physics_steps_per_s"]:5.0f}/s'
            f'{"  UNSTABLE" if result["unstable"] else ""}')
    if fid is not None:
      line += '  fidelity ' + ('pass' if result['fidelity_pass'] else 'FAIL')
      line += ' ' + ', '.join(f'{k} {v:.3g}' if not isinstance(v, str)
                              else f'{k} {v}' for k, v in figures.items())
    print(line, flush=True)
  if _OUTPUT.value:
    with open(_OUTPUT.value, 'w') as file:
      json.dump({'task': _TASK.value, 'load_average': os.getloadavg(),
                 'settings': results}, file, indent=1)


if __name__ == '__main__':
  from . import run_main  # pylint: disable=g-import-not-at-top
  run_main(main)
