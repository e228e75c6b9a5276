"""What the libraries in agents/ share beyond checkpoints, metrics, episodes
and environments (agents.checkpoints, agents.metrics, agents.episodes,
agents.vec_envs): the error a binary reports as one line, a progress line
printed at once, task keyword arguments parsed from JSON and checked
against the task, the output directories the binaries write to, and where
the shipped assets are.
"""

import json
import os

import dexdlo_suite
from dexdlo_suite import suite


class UsageError(Exception):
  """A bad flag value, path or checkpoint; the binaries print it as one line
  and exit non-zero (`binaries.run_main`)."""


def print_line(line):
  """Prints `line` at once (a binary's progress, also when piped)."""
  print(line, flush=True)


# --- Task keyword arguments. ---


def parse_task_kwargs(text):
  """Parses `--task_kwargs`, a JSON object."""
  try:
    value = json.loads(text) if text else {}
  except json.JSONDecodeError as error:
    raise UsageError(
        f'--task_kwargs must be a JSON object such as '
        f'\'{{"initial_successes": 0}}\'; could not parse {text!r}: '
        f'{error}.') from None
  if not isinstance(value, dict):
    raise UsageError(f'--task_kwargs must be a JSON object, got {text!r}.')
  return value


def check_task(task, task_kwargs):
  """Builds the task once so that bad kwargs fail here, clearly."""
  try:
    suite.load('dexdlo', task, task_kwargs=task_kwargs).close()
  except TypeError as error:
    raise UsageError(
        f'Task {task!r} does not accept the task kwargs {task_kwargs}: '
        f'{error}.') from None
  except ValueError as error:
    raise UsageError(f'Invalid task kwargs {task_kwargs} for task '
                     f'{task!r}: {error}') from None


# --- Output directories. ---


def make_output_dir(path, flag):
  """Creates the directory `path` (and its parents), where `flag` writes,
  or raises a UsageError saying why it cannot."""
  try:
    os.makedirs(path, exist_ok=True)
  except OSError as error:
    blocker = next((p for p in _ancestors(path)
                    if os.path.exists(p) and not os.path.isdir(p)), None)
    if blocker == os.path.abspath(path):
      why = 'a file of that name exists'
    elif blocker:
      why = f'{blocker!r} is a file, not a directory'
    else:
      why = error.strerror or str(error)
    raise UsageError(f'{flag}: cannot create the directory {path!r}: '
                     f'{why}.') from error
  if not os.access(path, os.W_OK):
    raise UsageError(f'{flag}: the directory {path!r} is not writable.')


def _ancestors(path):
  """`path` and the folders above it, nearest first."""
  path = os.path.abspath(path)
  while True:
    yield path
    parent = os.path.dirname(path)
    if parent == path:
      return
    path = parent


# --- Shipped assets. ---


def asset_path(name):
  """`name` in the installed package's copy of `assets/` (setup.py's
  package_data), else in a checkout's. The installed copy is looked for
  first: installed, this module's parent folder is site-packages, whose
  `assets/` would be another project's."""
  installed = os.path.join(os.path.dirname(dexdlo_suite.__file__), 'assets')
  if os.path.isdir(installed):
    return os.path.join(installed, name)
  here = os.path.dirname(os.path.abspath(__file__))
  return os.path.join(os.path.dirname(here), 'assets', name)
