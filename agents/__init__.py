"""Binaries (absl flags): train, evaluate, plot, render and benchmark.

In a checkout this folder is the package `agents` (`python -m agents.train`).
Installed, it is `dexdlo_suite_agents` (setup.py's package_dir), a name no
other project's `agents` can take, and its binaries are the console scripts
dexdlo-train, dexdlo-evaluate, dexdlo-render, dexdlo-plot and
dexdlo-benchmark (each module's `run`). The modules import one another
relatively (`from . import common`), which works under both names.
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
