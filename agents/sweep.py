r"""Runs an experiment of the paper's Sec. IV: every trial, on Ray Tune.

  python -m agents.sweep --experiment=main --logdir=runs/sweeps/main

Experiments (agents/experiments.py, each with the paper's figure):
  main                  Fig. 5 and 6: the five tasks.
  reward_ablation       Fig. 8 (a, b): grab right with the full reward,
                        without the controlled-state gating, without
                        R_disabled, and without both.
  observation_ablation  Fig. 8 (c, d): grab right with all observations,
                        without ① (palm, DLO-palm vectors), ② (joint
                        velocities), ③ (16 of the 25 keypoints), ①② and
                        ①②③.
  from_scratch          Fig. 5's grabs and pull from scratch: the paper's
                        setting, VecNormalize, and each reading of what the
                        paper leaves open (agents/experiments.py
                        TASK_READINGS) alone and together.
Each runs --seeds seeds (0, 1, ...) of every task and condition;
--tasks and --conditions narrow it.

A trial is one agents.train run (agents.training, in a Ray worker
process) with the flags below, in `<logdir>/<task>/<condition>/seed_<seed>`: the
same files and metrics as `python -m agents.train` with those flags, whose
command line the folder's trial.json holds. Beside the trial folders:
`summary.csv` (a row per trial: status, steps, final and best evaluation
success, mean rewards, time to success, wall time, error) and
`<experiment>.png` (the paper's layout: success rate and mean reward
against steps, mean +- std over the seeds, the conditions overlaid).

Training settings: every flag of agents.train that is not a trial's own
(its task, seed, task kwargs, folder and --resume) or how it executes (on
the CPU, without a bar, with --cpus_per_trial threads) is a flag here too,
for every trial. A condition of the experiment may set any of them for its
trials, and how they execute too (agents/experiments.py).

Resume: run the same command again. Finished trials are skipped; the
interrupted and the failed ones continue from the newest checkpoint in
their folders (every --checkpoint_every steps), so a kill (SIGKILL
included) loses at most the steps since then. A different grid or
setting on the same --logdir is refused; --max_concurrent and --address
may change.

Progress: a line per trial event (started or resumed, evaluated, finished,
failed with its error) on stdout, and a bar of all trials' steps when
stdout and stderr are terminals. A failed trial leaves its traceback in its
folder's error.txt and its error in summary.csv; the others go on, and the
command ends with exit status 1.

Resources: each trial gets --cpus_per_trial CPUs of Ray (and as many torch
threads). Without --address, a local Ray is started on this machine's
cores and shut down at the end. On a cluster: `ray start --head` on one
machine, `ray start --address=<head>:6379` on the others, each with this
checkout (or installation) at the same path and --logdir on a folder all
of them mount; then run this command on the head with
--address=<head>:6379.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

import os
import sys

from absl import flags

from . import common
from . import experiments
from . import metrics

_EXPERIMENT = flags.DEFINE_string(
    'experiment', None, 'The experiment: main (Fig. 5 and 6), '
    'reward_ablation (Fig. 8 a, b), observation_ablation (Fig. 8 c, d) or '
    'from_scratch (what lets Fig. 5 be learned from scratch).',
    required=True)
_TASKS = flags.DEFINE_list(
    'tasks', None, 'Only these of the experiment\'s tasks (comma-separated; '
    'default: all of them).')
_CONDITIONS = flags.DEFINE_list(
    'conditions', None, 'Only these of the experiment\'s conditions '
    '(comma-separated; default: all). main: full; reward_ablation: full, '
    'no_controlled_gating, no_disabled, no_controlled_gating+no_disabled; '
    'observation_ablation: full, no_palm, no_joint_velocities, '
    'nine_keypoints, no_palm+no_joint_velocities, '
    'no_palm+no_joint_velocities+nine_keypoints.')
_SEEDS = flags.DEFINE_integer('seeds', 3, 'Seeds per task and condition: 0, '
                              '1, ..., seeds-1 (the paper: 3).', lower_bound=1)
_LOGDIR = flags.DEFINE_string('logdir', None, 'The sweep\'s folder (on a '
                              'cluster, one every machine mounts); default '
                              'runs/sweeps/<experiment>.')
_MAX_CONCURRENT = flags.DEFINE_integer(
    'max_concurrent', None, 'Run at most this many trials at a time '
    '(default: as many as Ray\'s CPUs allow, --cpus_per_trial each).',
    lower_bound=1)
_ADDRESS = flags.DEFINE_string(
    'address', None, 'The Ray cluster to run on, as `ray start --head` '
    'prints it (<head>:6379), or auto for the cluster running on this '
    'machine; default: start a local Ray and shut it down at the end.')
_CPUS_PER_TRIAL = flags.DEFINE_integer(
    'cpus_per_trial', 1, 'Ray CPUs per trial, and its torch threads '
    '(agents.train --torch_threads and --update_threads); the trials '
    'train with one environment, as the paper.', lower_bound=1)
_PROGRESS_BAR = binaries.define_progress_bar('all trials\' steps')
_SETTINGS = binaries.define_train_flags(names=experiments.SWEEP_SETTINGS)


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  experiment = experiments.get(_EXPERIMENT.value)
  tasks, conditions = experiments.narrow(experiment, _TASKS.value,
                                         _CONDITIONS.value)
  try:
    # Ray Tune is optional (the `sweep` extra), so it is imported here.
    from . import ray_sweep  # pylint: disable=g-import-not-at-top
  except ImportError as error:
    if not (error.name or '').startswith('ray'):
      raise
    raise common.UsageError(
        f'agents.sweep runs on Ray Tune, which is not installed ({error}); '
        'install it with: pip install -e \'.[sweep]\'') from None
  rows = ray_sweep.sweep(
      experiment, tasks, conditions, _SEEDS.value,
      experiments.Settings(train=binaries.values(_SETTINGS),
                           cpus_per_trial=_CPUS_PER_TRIAL.value),
      os.path.abspath(_LOGDIR.value or os.path.join(
          'runs', 'sweeps', experiment.name)),
      metrics.command_line(), max_concurrent=_MAX_CONCURRENT.value,
      address=_ADDRESS.value, progress_bar=_PROGRESS_BAR.value)
  message = experiments.incomplete_message(rows)
  if message:
    sys.exit(message)


def run():
  """The `dexdlo-sweep` console script (setup.py) and `python -m
  agents.sweep`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
