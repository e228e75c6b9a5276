"""dexdlo_suite: the DexDLO tasks as a dm_control composer suite.

Importing the package does two things, in this order:

1. Headless by default. MuJoCo and dm_control read `MUJOCO_GL` once, when
   they are first imported; unset, they try GLFW, which needs a display and
   otherwise prints GLFW and DISPLAY warnings. So when `MUJOCO_GL` is unset
   and there is no display, the package sets it to the first offscreen
   backend whose library loads (EGL, then OSMesa) before anything imports
   MuJoCo. A value the user set is never changed. `rendering.select_backend`
   checks the choice more thoroughly (a real GL context) and may still fall
   back to OSMesa, because the package, not the user, chose it.
2. Gymnasium ids. `dexdlo_suite/GrabRight-v0` and the others are registered
   with string entry points, so `gymnasium.make` works after
   `import dexdlo_suite` and nothing heavy (MuJoCo, Shimmy, torch) is
   imported until an environment is made. Without Gymnasium installed,
   nothing is registered.
"""

# Part 1 runs before any other import of this package: a submodule may
# import MuJoCo.
import ctypes
import os

# Offscreen backends, in the order they are tried (MUJOCO_GL values).
GL_BACKENDS = ('egl', 'osmesa')
# The shared libraries whose loading stands for a backend being installed;
# any one of a backend's names is enough.
GL_LIBRARIES = {
    'egl': ('libEGL.so.1',),
    'osmesa': ('libOSMesa.so', 'libOSMesa.so.8'),
}
_DISPLAY_VARIABLES = ('DISPLAY', 'WAYLAND_DISPLAY')


def gl_library_error(backend):
  """'' when a library of `backend` loads in this process, else why not.

  A cheap check (microseconds, no GL context): a library that loads can
  still fail to make a context, e.g. EGL without a Mesa driver.
  """
  errors = []
  for library in GL_LIBRARIES[backend]:
    try:
      ctypes.CDLL(library)
    except OSError as error:
      errors.append(str(error))
    else:
      return ''
  return '; '.join(errors)


def _gl_library_loads(backend):
  return not gl_library_error(backend)


def _choose_gl_backend(environ, probe=_gl_library_loads):
  """The MUJOCO_GL value to set, or None to leave the environment as it is.

  Args:
    environ: the environment variables (a mapping; not changed).
    probe: `probe(backend)` is true when `backend`'s libraries are there.

  None when the user set MUJOCO_GL (even to ''), when there is a display
  (GLFW works there, and is MuJoCo's own default), or when no offscreen
  backend is installed (rendering then fails with the packages to install).
  A PYOPENGL_PLATFORM of egl or osmesa is the user's choice of GL platform:
  MUJOCO_GL follows it, because MuJoCo refuses to run with the two unlike.
  """
  if 'MUJOCO_GL' in environ:
    return None
  platform = environ.get('PYOPENGL_PLATFORM')
  if platform:
    return platform if platform in GL_BACKENDS else None
  if any(environ.get(name) for name in _DISPLAY_VARIABLES):
    return None
  for backend in GL_BACKENDS:
    if probe(backend):
      return backend
  return None


# The backend this package put in MUJOCO_GL, or None if it set nothing.
AUTO_GL_BACKEND = _choose_gl_backend(os.environ)
if AUTO_GL_BACKEND:
  os.environ['MUJOCO_GL'] = AUTO_GL_BACKEND

__version__ = '0.1.0'

GYM_NAMESPACE = 'dexdlo_suite'
# `gymnasium.make` imports this module and calls `make_env(task=..., **kwargs)`.
GYM_ENTRY_POINT = 'dexdlo_suite.gym_env:make_env'
GYM_VERSION = 0


def gym_id(task_name):
  """The Gymnasium id of a suite task name: grab_right ->
  'dexdlo_suite/GrabRight-v0'. The only place ids are made."""
  env_name = ''.join(word.capitalize() for word in task_name.split('_'))
  return f'{GYM_NAMESPACE}/{env_name}-v{GYM_VERSION}'


def _register_gym_envs():
  """Registers every suite task under `gym_id(name)` (once per process)."""
  try:
    import gymnasium  # pylint: disable=g-import-not-at-top
  except ImportError:
    return
  # The suite imports its tasks (and so MuJoCo) only when one is loaded.
  from dexdlo_suite import suite  # pylint: disable=g-import-not-at-top
  for task_name in suite.TASK_NAMES:
    env_id = gym_id(task_name)
    if env_id not in gymnasium.registry:  # Re-registering warns.
      gymnasium.register(id=env_id, entry_point=GYM_ENTRY_POINT,
                         kwargs={'task': task_name})


_register_gym_envs()
