r"""Measures task readings before training (agents/probes.py).

  python -m agents.probe --task=grab_left --output=probe.csv

For every reading (`--readings`: the task's defaults 'paper', each of
agents/experiments.py's TASK_READINGS alone, and all of them 'readings';
or any of TASK_READINGS and ACTION_CHANGES joined with '+')
and every action source (`--sources`: random, mid, gait, initial_policy,
and initial_policy+<setting> for the settings that change its noise),
runs `--episodes` episodes of at most `--steps` control steps, and prints
and writes one row each: the shares of steps in the controlled and disabled
states, the share of episodes that reach the controlled state and the
median step they first do, X's mean move toward G and the failures. With
--slide_force_output, also the force it takes to pull the DLO through the
gait's held grasp, per reading. With --closed_loop_output, only whether
a policy (--policy: the shipped policy of --task, a checkpoint or a
training log directory) reads the DLO at all.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import common
from . import probes

_TASK = binaries.define_train_flags(names=('task',))['task']
_READINGS = flags.DEFINE_list(
    'readings', list(probes.reading_names()),
    'Readings to compare: paper, readings (all of TASK_READINGS), or names '
    'of agents/experiments.py TASK_READINGS and ACTION_CHANGES joined with '
    '+, e.g. vertical+joint_limit+change.')
_SOURCES = flags.DEFINE_list(
    'sources', list(probes.SOURCES),
    f'Action sources: any of {", ".join(probes.SOURCES)}, or '
    f'{probes.INITIAL_POLICY}+ one of {", ".join(probes.NOISE_SETTINGS)} '
    '(the initial policy with that setting\'s noise).')
_EPISODES = binaries.define_episodes(6, 'per reading and source')
_STEPS = flags.DEFINE_integer('steps', 300, 'Control steps per episode at '
                              'most.', lower_bound=1)
_SEED = binaries.define_seed('the episodes and actions')
_OUTPUT = binaries.define_output(None, 'CSV file to write.')
_CLOSED_LOOP_OUTPUT = flags.DEFINE_string(
    'closed_loop_output', None, 'Instead of the readings: run --policy '
    '--episodes episodes at full randomization as it is and with its '
    'DLO-derived observations frozen at their first values (agents/probes.py '
    '`closed_loop`), and write both success rates to this CSV.')
_POLICY = flags.DEFINE_string(
    'policy', None, 'With --closed_loop_output: pretrained:<task>, a '
    'checkpoint zip or a training log directory (its newest checkpoint). '
    'Default: pretrained:<--task>.')
_SLIDE_FORCE_OUTPUT = flags.DEFINE_string(
    'slide_force_output', None, 'With a grab task: also measure each '
    'reading\'s slide force (agents/probes.py `slide_force`) and write it '
    'to this CSV.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  if _POLICY.value and not _CLOSED_LOOP_OUTPUT.value:
    raise common.UsageError('--policy is the policy that '
                            '--closed_loop_output checks; give both.')
  if _CLOSED_LOOP_OUTPUT.value:
    probes.run_closed_loop(_POLICY.value or f'pretrained:{_TASK.value}',
                           _EPISODES.value, _SEED.value,
                           _CLOSED_LOOP_OUTPUT.value)
    return
  probes.run(_TASK.value, _READINGS.value, _SOURCES.value, _EPISODES.value,
             _STEPS.value, _SEED.value, _OUTPUT.value,
             _SLIDE_FORCE_OUTPUT.value)


def run():
  """`python -m agents.probe`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
