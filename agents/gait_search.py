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

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import gaits

# The task and its kwargs, as agents.train's: the search and the evaluation
# run with them alike, e.g. --task_kwargs='{"weight_mass": 0.15}' (pull).
_TASK = binaries.define_train_flags(names=('task', 'task_kwargs'))
_ITERATIONS = flags.DEFINE_integer('iterations', 15, 'Cross-entropy '
                                   'iterations.', lower_bound=1)
_POPULATION = flags.DEFINE_integer('population', 24, 'Gaits tried per '
                                   'iteration.', lower_bound=2)
_ELITE = flags.DEFINE_integer('elite', 5, 'Best gaits of an iteration that '
                              'the next one is drawn around.', lower_bound=1)
_EPISODE_STEPS = flags.DEFINE_integer(
    'episode_steps', 500, 'Control steps each gait is played for during '
    'the search (the episode may end sooner).', lower_bound=1)
_SEED = binaries.define_seed('the search')
_EVALUATE_EPISODES = flags.DEFINE_integer(
    'evaluate_episodes', 10, 'Full-length episodes at full randomization '
    'that the best gait is played on.', lower_bound=0)
_START = flags.DEFINE_string('start', None, 'Start the search around this '
                             'task\'s gait in --start_gaits, e.g. grab_right, '
                             'instead of at N(0, 1).')
_START_GAITS = flags.DEFINE_string('start_gaits', None, 'Gaits JSON file '
                                   'that --start is read from (default: the '
                                   'shipped assets/gaits.json).')
_START_STD = flags.DEFINE_float(
    'start_std', 0.3, 'With --start: the search distribution\'s first '
    'std, in the search\'s parameters.', lower_bound=0.0)
_OUTPUT = binaries.define_output(
    None, 'JSON file to write the best gait to, under the task\'s name '
    '(merged into the file if it exists).')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  gaits.find(
      _TASK['task'].value, _TASK['task_kwargs'].value, _SEED.value,
      _ITERATIONS.value, _POPULATION.value, _ELITE.value,
      _EPISODE_STEPS.value, _EVALUATE_EPISODES.value, start=_START.value,
      start_gaits=_START_GAITS.value, start_std=_START_STD.value,
      output=_OUTPUT.value)


def run():
  """`python -m agents.gait_search`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
