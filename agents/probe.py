r"""Measures task readings before training (agents/probes.py).

  python -m agents.probe --task=grab_left --output=probe.csv

For every reading (`--readings`: the task's defaults 'paper', each of
agents/experiments.py's TASK_READINGS alone, and all of them 'readings')
and every action source (`--sources`: random, mid, gait, initial_policy),
runs `--episodes` episodes of at most `--steps` control steps, and prints
and writes one row each: the shares of steps in the controlled and disabled
states, the share of episodes that reach the controlled state and the
median step they first do, X's mean move toward G and the failures. With
--slide_force_output, also the force it takes to pull the DLO through the
gait's held grasp, per reading. With --closed_loop_output, only whether
the shipped policy of --task reads the DLO at all.
"""

import dataclasses
import json

from absl import app
from absl import flags

from dexdlo_suite import suite

from . import metrics
from . import probes

_TASK = flags.DEFINE_enum('task', None, suite.TASK_NAMES, 'Task to probe '
                          '(with --closed_loop_output: the policy\'s task).')
_READINGS = flags.DEFINE_list(
    'readings', list(probes.reading_names()),
    f'Readings to compare: any of {", ".join(probes.reading_names())}.')
_SOURCES = flags.DEFINE_list(
    'sources', list(probes.SOURCES),
    f'Action sources: any of {", ".join(probes.SOURCES)}.')
_EPISODES = flags.DEFINE_integer('episodes', 6, 'Episodes per reading and '
                                 'source.', lower_bound=1)
_STEPS = flags.DEFINE_integer('steps', 300, 'Control steps per episode at '
                              'most.', lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the episodes and actions.')
_OUTPUT = flags.DEFINE_string('output', None, 'CSV file to write.')
_CLOSED_LOOP_OUTPUT = flags.DEFINE_string(
    'closed_loop_output', None, 'Instead of the readings: run the shipped '
    'policy pretrained:<task> --episodes episodes at full randomization as '
    'it is and with its DLO-derived observations frozen at their first '
    'values (agents/probes.py `closed_loop`), and write both success rates '
    'to this CSV.')
_SLIDE_FORCE_OUTPUT = flags.DEFINE_string(
    'slide_force_output', None, 'With a grab task: also measure each '
    'reading\'s slide force (agents/probes.py `slide_force`) and write it '
    'to this CSV.')

COLUMNS = tuple(field.name for field in dataclasses.fields(probes.ProbeResult))


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  if _CLOSED_LOOP_OUTPUT.value:
    as_is, frozen = probes.closed_loop(f'pretrained:{_TASK.value}',
                                       _EPISODES.value, seed=_SEED.value)
    print(f'pretrained:{_TASK.value}: success {as_is:.2f} as it is, '
          f'{frozen:.2f} with the DLO observations frozen', flush=True)
    metrics.write_csv(_CLOSED_LOOP_OUTPUT.value,
                      ('policy', 'episodes', 'success_rate',
                       'frozen_dlo_success_rate'),
                      [dict(policy=f'pretrained:{_TASK.value}',
                            episodes=_EPISODES.value, success_rate=as_is,
                            frozen_dlo_success_rate=frozen)])
    return
  if _SLIDE_FORCE_OUTPUT.value and not _TASK.value.startswith('grab'):
    raise app.UsageError('--slide_force_output needs a grab task, got '
                         f'--task={_TASK.value}.')
  for flag, names, valid in (('readings', _READINGS.value,
                              probes.reading_names()),
                             ('sources', _SOURCES.value, probes.SOURCES)):
    unknown = [name for name in names if name not in valid]
    if unknown:
      raise app.UsageError(f'--{flag}: unknown {unknown}; valid: '
                           f'{", ".join(valid)}.')
  rows = []
  for reading in _READINGS.value:
    for source in _SOURCES.value:
      result = dataclasses.asdict(probes.probe(
          _TASK.value, reading, source, _EPISODES.value, _STEPS.value,
          _SEED.value))
      result['failures'] = json.dumps(result['failures'])
      rows.append(result)
      print(', '.join(f'{key}={value:.3g}' if isinstance(value, float)
                      else f'{key}={value}' for key, value in result.items()),
            flush=True)
      if _OUTPUT.value:
        metrics.write_csv(_OUTPUT.value, COLUMNS, rows)
  if _SLIDE_FORCE_OUTPUT.value:
    forces = []
    for reading in _READINGS.value:
      force = probes.slide_force(_TASK.value, reading, seed=_SEED.value)
      print(f'reading={reading}, slide_force_n={force:.3g}', flush=True)
      forces.append(dict(reading=reading, slide_force_n=force))
    metrics.write_csv(_SLIDE_FORCE_OUTPUT.value, ('reading', 'slide_force_n'),
                      forces)


def run():
  """`python -m agents.probe`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('task')
  run_main(main)


if __name__ == '__main__':
  run()
