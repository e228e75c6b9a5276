"""Binaries (absl flags): train, evaluate, plot, render, benchmark, sweep
and tsne.

In a checkout this folder is the package `agents` (`python -m agents.train`).
Installed, it is `dexdlo_suite_agents` (setup.py's package_dir), a name no
other project's `agents` can take, and its binaries are the console scripts
dexdlo-train, dexdlo-evaluate, dexdlo-render, dexdlo-plot, dexdlo-benchmark,
dexdlo-sweep and dexdlo-tsne (each module's `run`). The modules import one
another relatively (`from . import common`), which works under both names.

Every binary runs through `run_main`: a user's mistake ends it with one line,
`Error: <message>`, and exit status 1; `--debug_traceback` shows the
traceback instead.
"""

import sys as _sys


def use_module_help(module_name):
  """Makes absl's --help describe `module_name` in a console script.

  absl's --help prints the docstring of the __main__ module and the flags
  it keys to sys.argv[0]. Under `python -m agents.train` those are the
  module's own; under a console script __main__ is setuptools' wrapper,
  which has neither, so --help would list no flags.
  """
  from absl import flags  # pylint: disable=g-import-not-at-top
  main = _sys.modules['__main__']
  if module_name == '__main__' or main is _sys.modules[module_name]:
    return
  main.__doc__ = _sys.modules[module_name].__doc__
  for flag in flags.FLAGS.get_flags_for_module(module_name):
    flags.FLAGS.register_key_flag_for_module(_sys.argv[0], flag)


DEBUG_FLAG = 'debug_traceback'

# The errors a binary reports as one line, `Error: <message>`, exit status 1:
# (module, class) pairs, looked up only in modules already imported (an
# error of a module never imported cannot have been raised), so that this
# package imports nothing heavy. Any other exception is a bug and keeps its
# traceback.
_USER_ERRORS = (
    ('absl.app', 'UsageError'),  # A bad flag the binary found itself.
    (f'{__name__}.common', 'UsageError'),  # Flags, paths, checkpoints.
    (f'{__name__}.pretrained', 'UnknownPolicyError'),
    ('dexdlo_suite.hands.shadow_hand', 'HandModelNotFoundError'),
    ('dexdlo_suite.rendering', 'RenderBackendError'),
    ('builtins', 'OSError'),  # A path that cannot be read or written.
)


def _user_error_types():
  return tuple(getattr(_sys.modules[module], name)
               for module, name in _USER_ERRORS if module in _sys.modules)


def error_message(error):
  """The one-line `Error: ...` a binary prints for a user-facing error."""
  if isinstance(error, OSError) and error.filename is not None:
    paths = ' -> '.join(repr(path) for path in (error.filename,
                                                  error.filename2)
                        if path is not None)
    return f'Error: {error.strerror or error}: {paths}.'
  return f'Error: {error}'


def run_main(main):
  """`absl.app.run(main)` for a binary of this package: its `run()` (the
  console script) and its `__main__` block both call this.

  The user's mistakes (`_USER_ERRORS`: a bad flag, an unknown task, a
  missing hand model, a missing or corrupt checkpoint, an unwritable path,
  no working GL backend) end the program with one line on stderr,
  `Error: <message>`, and exit status 1, not a traceback;
  `--debug_traceback` shows the traceback instead. Flag parsing errors are
  absl's own one-line messages. Before `main`, a MUJOCO_GL or
  PYOPENGL_PLATFORM that MuJoCo or dm_control would refuse at their first
  import is reported the same way (`rendering.check_environment`).
  """
  from absl import app  # pylint: disable=g-import-not-at-top
  from absl import flags  # pylint: disable=g-import-not-at-top
  module_name = main.__module__
  use_module_help(module_name)
  if DEBUG_FLAG not in flags.FLAGS:
    # Keyed to sys.argv[0], the module --help describes (use_module_help).
    flags.DEFINE_boolean(
        DEBUG_FLAG, False, 'On an error (a bad flag, an unknown task, a '
        'missing hand model or checkpoint, an unwritable path, no GL '
        'backend), show the Python traceback instead of the one-line '
        '"Error: ..." message.', module_name=_sys.argv[0])

  def reporting_main(argv):
    try:
      from dexdlo_suite import rendering  # pylint: disable=g-import-not-at-top
      rendering.check_environment()
      return main(argv)
    except _user_error_types() as error:
      if flags.FLAGS[DEBUG_FLAG].value:
        raise
      _sys.exit(error_message(error))

  app.run(reporting_main)
