r"""Search for an open-loop periodic hand gait that solves a task.

  python -m agents.gait_search --task=grab_right --output=gaits.json

A gait (`agents.gaits`) drives every actuator with a sinusoid of one shared
frequency. The cross-entropy method
searches the 61 numbers (20 means, amplitudes and phases, and f in 1-5 Hz)
for the highest return under the task's own reward, on the task without
randomization; the best gait is then played on `--evaluate_episodes`
episodes at full randomization (1000 initial successes).

No learning and no feedback: what a gait achieves is a reference point for
what a policy must at least do, and proof that the hand alone -- without
external forces -- can solve the task. `assets/gaits.json` holds the grab
gaits this search found with its defaults, and the pull gait that
`make pull-gait` finds weight by weight (`--task_kwargs`, `--start`).
"""

import json
import os

from absl import app
from absl import flags
import numpy as np

from dexdlo_suite import suite

from . import common
from . import gaits

_TASK = flags.DEFINE_enum('task', None, suite.TASK_NAMES,
                          'Task to search a gait for.')
_ITERATIONS = flags.DEFINE_integer('iterations', 15, 'Cross-entropy '
                                   'iterations.', lower_bound=1)
_POPULATION = flags.DEFINE_integer('population', 24, 'Gaits tried per '
                                   'iteration.', lower_bound=2)
_ELITE = flags.DEFINE_integer('elite', 5, 'Best gaits of an iteration that '
                              'the next one is drawn around.', lower_bound=1)
_EPISODE_STEPS = flags.DEFINE_integer(
    'episode_steps', 500, 'Control steps each gait is played for during '
    'the search (the episode may end sooner).', lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the search.')
_EVALUATE_EPISODES = flags.DEFINE_integer(
    'evaluate_episodes', 10, 'Full-length episodes at full randomization '
    'that the best gait is played on.', lower_bound=0)
_TASK_KWARGS = flags.DEFINE_string(
    'task_kwargs', '{}', 'Task keyword arguments as a JSON object, used for '
    'the search and the evaluation alike, e.g. \'{"weight_mass": 0.15}\' '
    '(pull).')
_START = flags.DEFINE_string(
    'start', None, 'Start the search around this task\'s gait in '
    '--start_gaits, e.g. grab_right, instead of at N(0, 1).')
_START_GAITS = flags.DEFINE_string(
    'start_gaits', None, 'Gaits JSON file that --start is read from '
    '(default: the shipped assets/gaits.json).')
_START_STD = flags.DEFINE_float(
    'start_std', 0.3, 'With --start: the search distribution\'s first '
    'std, in the search\'s parameters.', lower_bound=0.0)
_OUTPUT = flags.DEFINE_string('output', None, 'JSON file to write the best '
                              'gait to, under the task\'s name (merged into '
                              'the file if it exists).')

def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  if _ELITE.value > _POPULATION.value:
    raise app.UsageError(f'--elite ({_ELITE.value}) must be at most '
                         f'--population ({_POPULATION.value}).')
  task_kwargs = common.parse_task_kwargs(_TASK_KWARGS.value)
  for key in ('randomize', 'initial_successes'):
    if key in task_kwargs:
      raise common.UsageError(
          f'--task_kwargs may not set {key!r}: the search runs without '
          'randomization and the evaluation at 1000 initial successes.')
  common.check_task(_TASK.value, task_kwargs)
  env = suite.load('dexdlo', _TASK.value,
                   task_kwargs=dict(task_kwargs, randomize=False),
                   environment_kwargs={'random_state': _SEED.value})
  start = None
  if _START.value:
    try:
      start = gaits.check_gait(_START.value, _START_GAITS.value)
    except ValueError as error:
      raise common.UsageError(f'--start: {error}') from None
  gait, result = gaits.search(env, np.random.default_rng(_SEED.value),
                              _ITERATIONS.value, _POPULATION.value,
                              _ELITE.value, _EPISODE_STEPS.value,
                              start=start, start_std=_START_STD.value)
  print(f'best gait, {_EPISODE_STEPS.value} steps without randomization: '
        f'{result}')
  print(f'full episode: {gaits.play(env, gait)}')
  if _EVALUATE_EPISODES.value:
    randomized = suite.load(
        'dexdlo', _TASK.value,
        task_kwargs=dict(task_kwargs, initial_successes=1000),
        environment_kwargs={'random_state': _SEED.value})
    results = [gaits.play(randomized, gait)
               for _ in range(_EVALUATE_EPISODES.value)]
    successes = sum(r['success'] for r in results)
    print(f'full randomization: {successes} of {len(results)} episodes '
          f'succeed; {results}')
  if _OUTPUT.value:
    found = gaits.load(_OUTPUT.value) if os.path.exists(_OUTPUT.value) else {}
    found[_TASK.value] = gait
    with open(_OUTPUT.value, 'w') as f:
      json.dump(found, f, indent=1)
    print(f'Wrote {_OUTPUT.value}')


def run():
  """`python -m agents.gait_search`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('task')
  run_main(main)


if __name__ == '__main__':
  run()
