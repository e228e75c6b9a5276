"""What the binaries of agents/ share: the flags of the training settings,
the way they start and the way they end on a user's mistake. Only the
binaries import this module, and each imports it before anything else.

Start. MuJoCo reads MUJOCO_GL (and PyOpenGL PYOPENGL_PLATFORM) once, at its
first import, which the library modules a binary imports next make, and
raises there when they are unusable. So importing this module first:

1. replaces a MUJOCO_GL the user did not set (unset, or `import
   dexdlo_suite`'s first guess) by the first offscreen backend that makes
   an OpenGL context (`rendering.select_backend`; `offscreen_backend` says
   which, or why none);
2. ends the program with one line, `Error: <message>`, and exit status 1
   when MUJOCO_GL or PYOPENGL_PLATFORM are values MuJoCo would refuse
   (`--debug_traceback`: the traceback instead).

End. Every binary runs through `run_main`: a user's mistake (`_USER_ERRORS`)
ends it with one line, `Error: <message>`, and exit status 1.
"""

import json
import os
import sys
import typing

from absl import app
from absl import flags

import dexdlo_suite
from dexdlo_suite import rendering

from . import common
from . import configs

DEBUG_FLAG = 'debug_traceback'

# The errors a binary reports as one line, `Error: <message>`, exit status 1:
# (module, class) pairs, looked up only in modules already imported (an
# error of a module never imported cannot have been raised). Any other
# exception is a bug and keeps its traceback.
_USER_ERRORS = (
    ('absl.app', 'UsageError'),  # A bad flag the binary found itself.
    (f'{__package__}.common', 'UsageError'),  # Flags, paths, checkpoints.
    (f'{__package__}.policies', 'UnknownPolicyError'),
    ('dexdlo_suite.hands.shadow_hand', 'HandModelNotFoundError'),
    ('dexdlo_suite.rendering', 'RenderBackendError'),
    ('builtins', 'OSError'),  # A path that cannot be read or written.
)


def error_message(error):
  """The one-line `Error: ...` a binary prints for a user-facing error."""
  if isinstance(error, OSError) and error.filename is not None:
    paths = ' -> '.join(repr(path) for path in (error.filename,
                                                  error.filename2)
                        if path is not None)
    return f'Error: {error.strerror or error}: {paths}.'
  return f'Error: {error}'


# --- The OpenGL backend, chosen before MuJoCo's first import. ---


def _debugging():
  """Whether the command line asks for --debug_traceback (read before
  absl parses the binary's flags)."""
  values = flags.FlagValues()
  flags.DEFINE_boolean(DEBUG_FLAG, False, '', flag_values=values)
  values(sys.argv, known_only=True)
  return values[DEBUG_FLAG].value


def _choose_gl_backend():
  """(backend, None), or (None, why no backend works); None when the user
  set MUJOCO_GL (`offscreen_backend` checks that one when it is needed)."""
  if os.environ.get('MUJOCO_GL') not in (
      None, dexdlo_suite.AUTO_GL_BACKEND):
    return None
  try:
    return rendering.select_backend(), None
  except rendering.RenderBackendError as error:
    return None, error


def _exit_on_an_unusable_environment():
  try:
    rendering.check_environment()
  except rendering.RenderBackendError as error:
    if _debugging():
      raise
    sys.exit(error_message(error))


_GL_BACKEND = _choose_gl_backend()
_exit_on_an_unusable_environment()


def offscreen_backend(needed_by=None):
  """The MUJOCO_GL backend a binary renders with; a RenderBackendError,
  naming the packages to install (and `needed_by`, what needs it), when no
  backend makes an OpenGL context."""
  try:
    if _GL_BACKEND is None:
      backend = rendering.select_backend()  # The user's MUJOCO_GL.
    else:
      backend, error = _GL_BACKEND
      if error is not None:
        raise error
    rendering.check_environment()  # PYOPENGL_PLATFORM must agree with it.
  except rendering.RenderBackendError as error:
    if needed_by is None:
      raise
    raise rendering.RenderBackendError(
        f'{needed_by} needs offscreen rendering: {error}') from error
  return backend


# --- The flags binaries share. ---
#
# A flag defined here is a flag of the binary that asks for it (the only
# one in its process): `run_main` lists it in that binary's --help.


class _JsonObjectParser(flags.ArgumentParser):
  """A flag whose value is a JSON object (`--task_kwargs`)."""

  syntactic_help = 'a JSON object'

  def parse(self, argument):
    if isinstance(argument, dict):
      return argument
    try:
      return common.parse_task_kwargs(argument)
    except common.UsageError as error:
      raise ValueError(str(error)) from None

  def flag_type(self):
    return 'JSON object'


class _JsonSerializer(flags.ArgumentSerializer):

  def serialize(self, value):
    return json.dumps(value)


def define_train_flags(names=None, flag_values=flags.FLAGS):
  """Defines a flag for each field of `configs.TrainConfig` in `names`
  (default: every field): the field's name, type, default and `doc`, so
  that a field is a flag of every binary that trains. Returns field ->
  FlagHolder."""
  hints = typing.get_type_hints(configs.TrainConfig)
  defaults = configs.defaults()
  return {field.name: _define(field, hints[field.name], defaults,
                              flag_values)
          for field in configs.fields()
          if names is None or field.name in names}


def _define(field, kind, defaults, flag_values):
  """The flag of one TrainConfig field (an Optional is its type's flag);
  a field without a default is a required flag."""
  if typing.get_origin(kind) is typing.Union:
    (kind,) = [k for k in typing.get_args(kind) if k is not type(None)]
  name, metadata = field.name, field.metadata
  default = defaults.get(name)
  options = dict(flag_values=flag_values, required=name not in defaults)
  if metadata['choices']:
    return flags.DEFINE_enum(name, default, metadata['choices'],
                             metadata['doc'], **options)
  if kind is bool:
    return flags.DEFINE_bool(name, default, metadata['doc'], **options)
  if kind is int:
    return flags.DEFINE_integer(name, default, metadata['doc'],
                                lower_bound=metadata['lower_bound'],
                                upper_bound=metadata['upper_bound'],
                                **options)
  if kind is float:
    return flags.DEFINE_float(name, default, metadata['doc'],
                              lower_bound=metadata['lower_bound'],
                              upper_bound=metadata['upper_bound'], **options)
  if kind is str:
    return flags.DEFINE_string(name, default, metadata['doc'], **options)
  return flags.DEFINE(_JsonObjectParser(), name, default, metadata['doc'],
                      serializer=_JsonSerializer(), **options)


def values(holders):
  """field -> the value of its flag, for `define_train_flags`'s holders."""
  return {name: holder.value for name, holder in holders.items()}


def define_seed(of):
  """--seed, the seed `of` what (e.g. 'the first reset')."""
  return flags.DEFINE_integer('seed', 0, f'Seed of {of}.')


def define_episodes(default, each):
  """--episodes, how many `each` (e.g. 'per checkpoint') runs."""
  return flags.DEFINE_integer('episodes', default, f'Episodes {each}.',
                              lower_bound=1)


def define_output(default, what):
  """--output, the file a binary writes: `what` it is."""
  return flags.DEFINE_string('output', default, what)


def define_initial_successes(otherwise):
  """--initial_successes, the curriculum level the episodes start at;
  `otherwise`: the level without it."""
  return flags.DEFINE_integer(
      'initial_successes', None, 'The curriculum success count the '
      'episodes start at (the task\'s initial_successes; 1000: full '
      f'randomization), where the task has one. Default: {otherwise}.',
      lower_bound=0)


def define_progress_bar(counts):
  """--progress_bar, a bar of `counts` (e.g. 'the episodes')."""
  return flags.DEFINE_bool(
      'progress_bar', True, f'Show a progress bar of {counts} (rich, as '
      'training\'s); never drawn unless stdout and stderr are terminals.')


# --- The end. ---


def use_module_help(module_name):
  """Makes absl's --help describe the binary `module_name`: its docstring,
  its flags and those this module defined for it.

  absl's --help prints the docstring of the __main__ module and the flags
  it keys to sys.argv[0]. Under `python -m agents.train` those are the
  module's own; under a console script __main__ is setuptools' wrapper,
  which has neither.
  """
  modules = [__name__]
  main = sys.modules['__main__']
  if module_name != '__main__' and main is not sys.modules[module_name]:
    main.__doc__ = sys.modules[module_name].__doc__
    modules.append(module_name)
  for module in modules:
    for flag in flags.FLAGS.get_flags_for_module(module):
      flags.FLAGS.register_key_flag_for_module(sys.argv[0], flag)


def _user_error_types():
  return tuple(getattr(sys.modules[module], name)
               for module, name in _USER_ERRORS if module in sys.modules)


def run_main(main):
  """`absl.app.run(main)` for a binary of this package: its `run()` (the
  console script) and its `__main__` block both call this.

  Arguments that are not flags are refused. The user's mistakes
  (`_USER_ERRORS`: a bad flag, an unknown task, a missing hand model, a
  missing or corrupt checkpoint, an unwritable path, no working GL backend)
  end the program with one line on stderr, `Error: <message>`, and exit
  status 1, not a traceback; `--debug_traceback` shows the traceback
  instead. Flag parsing errors are absl's own one-line messages.
  """
  module_name = main.__module__
  use_module_help(module_name)
  if DEBUG_FLAG not in flags.FLAGS:
    # Keyed to sys.argv[0], the module --help describes (use_module_help).
    flags.DEFINE_boolean(
        DEBUG_FLAG, False, 'On an error (a bad flag, an unknown task, a '
        'missing hand model or checkpoint, an unwritable path, no GL '
        'backend), show the Python traceback instead of the one-line '
        '"Error: ..." message.', module_name=sys.argv[0])

  def reporting_main(argv):
    try:
      if len(argv) > 1:
        raise app.UsageError(f'Unexpected arguments {argv[1:]}; every '
                             'option is a --flag (see --help).')
      return main(argv)
    except _user_error_types() as error:
      if flags.FLAGS[DEBUG_FLAG].value:
        raise
      sys.exit(error_message(error))

  app.run(reporting_main)
