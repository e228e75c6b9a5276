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

A trial is one agents.train run (its Trainer, in a Ray worker process)
with the flags below, in `<logdir>/<task>/<condition>/seed_<seed>`: the
same files and metrics as `python -m agents.train` with those flags, whose
command line the folder's trial.json holds. Beside the trial folders:
`summary.csv` (a row per trial: status, steps, final and best evaluation
success, mean rewards, time to success, wall time, error) and
`<experiment>.png` (the paper's layout: success rate and mean reward
against steps, mean +- std over the seeds, the conditions overlaid).

Resume: run the same command again. Finished trials are skipped; the
interrupted and the failed ones continue from the newest checkpoint in
their folders (every --checkpoint_every steps), so a kill (SIGKILL
included) loses at most the steps since then. A different grid or
setting on the same --logdir is refused; --max_concurrent and --address
may change, but Ray Tune resumes with the --max_concurrent the sweep
started with.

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

import os
import sys

from absl import app
from absl import flags

from . import defaults

_EXPERIMENT = flags.DEFINE_string(
    'experiment', None, 'The experiment: main (Fig. 5 and 6), '
    'reward_ablation (Fig. 8 a, b), observation_ablation (Fig. 8 c, d) or '
    'from_scratch (what lets Fig. 5 be learned from scratch).')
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
_SEEDS = flags.DEFINE_integer(
    'seeds', 3, 'Seeds per task and condition: 0, 1, ..., seeds-1 (the '
    'paper: 3).', lower_bound=1)
_TOTAL_STEPS = flags.DEFINE_integer(
    'total_steps', defaults.TOTAL_STEPS,
    'Environment steps of each trial (the paper: '
    '1e6); agents.train --total_steps.', lower_bound=1)
_EVAL_EVERY = flags.DEFINE_integer(
    'eval_every', defaults.EVAL_EVERY,
    'Evaluate each trial every this many steps (the '
    'paper: 1e4); agents.train --eval_every.', lower_bound=1)
_EVAL_EPISODES = flags.DEFINE_integer(
    'eval_episodes', defaults.EVAL_EPISODES,
    'Deterministic episodes per evaluation; '
    'agents.train --eval_episodes.', lower_bound=0)
_CHECKPOINT_EVERY = flags.DEFINE_integer(
    'checkpoint_every', defaults.CHECKPOINT_EVERY,
    'Checkpoint each trial every this many steps '
    '(and at its end): what a kill can lose; agents.train '
    '--checkpoint_every.', lower_bound=1)
_LOGDIR = flags.DEFINE_string(
    'logdir', None, 'The sweep\'s folder (on a cluster, one every machine '
    'mounts); default runs/sweeps/<experiment>.')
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
_MAX_EPISODE_STEPS = flags.DEFINE_integer(
    'max_episode_steps', None, 'Deviation, for small budgets: agents.train '
    '--max_episode_steps.', lower_bound=1)
_PPO_N_STEPS = flags.DEFINE_integer(
    'ppo_n_steps', None, 'Deviation: agents.train --ppo_n_steps (SB3: 2048).',
    lower_bound=2)
_PPO_BATCH_SIZE = flags.DEFINE_integer(
    'ppo_batch_size', None, 'Deviation: agents.train --ppo_batch_size (SB3: '
    '64).', lower_bound=2)
_PPO_N_EPOCHS = flags.DEFINE_integer(
    'ppo_n_epochs', None, 'Deviation: agents.train --ppo_n_epochs (SB3: 10).',
    lower_bound=1)
_PROGRESS_BAR = flags.DEFINE_bool(
    'progress_bar', True, 'Show a bar of all trials\' steps (only when stdout '
    'and stderr are terminals).')


def _settings():
  # pylint: disable=g-import-not-at-top
  from . import common
  from . import experiments
  # pylint: enable=g-import-not-at-top
  ppo_kwargs = {key: flag.value for key, flag in (
      ('n_steps', _PPO_N_STEPS), ('batch_size', _PPO_BATCH_SIZE),
      ('n_epochs', _PPO_N_EPOCHS)) if flag.value is not None}
  if ppo_kwargs.get('batch_size', 64) > ppo_kwargs.get('n_steps', 2048):
    raise common.UsageError(
        '--ppo_batch_size must be at most --ppo_n_steps.')
  return experiments.Settings(
      total_steps=_TOTAL_STEPS.value, eval_every=_EVAL_EVERY.value,
      eval_episodes=_EVAL_EPISODES.value,
      checkpoint_every=_CHECKPOINT_EVERY.value,
      max_episode_steps=_MAX_EPISODE_STEPS.value,
      ppo_kwargs=ppo_kwargs, cpus_per_trial=_CPUS_PER_TRIAL.value)


def _import_ray_sweep():
  from . import common  # pylint: disable=g-import-not-at-top
  try:
    from . import ray_sweep  # pylint: disable=g-import-not-at-top
  except ImportError as error:
    if not (error.name or '').startswith('ray'):
      raise
    raise common.UsageError(
        f'agents.sweep runs on Ray Tune, which is not installed ({error}); '
        'install it with: pip install -e \'.[sweep]\'') from None
  return ray_sweep


def _table(rows):
  header = ('trial', 'status', 'steps', 'final success', 'best success',
            'wall time')
  lines = [header]
  for row in rows:
    number = lambda v: 'n/a' if v != v else f'{v:.2f}'
    lines.append((f'{row["task"]}/{row["condition"]}/seed_{row["seed"]}',
                  row['status'], str(row['steps']),
                  number(row['final_eval_success_rate']),
                  number(row['best_eval_success_rate']),
                  f'{row["wall_seconds"] / 60:.1f} min'))
  widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
  text = ['  '.join(c.ljust(w) for c, w in zip(line, widths))
          for line in lines]
  text.insert(1, '  '.join('-' * w for w in widths))
  return '\n'.join(text)


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}; every option is '
                         'a --flag (see --help).')
  # pylint: disable=g-import-not-at-top
  from . import common
  from . import experiments
  from . import metrics
  # pylint: enable=g-import-not-at-top
  experiment = experiments.get(_EXPERIMENT.value)
  tasks, conditions = experiments.narrow(experiment, _TASKS.value,
                                         _CONDITIONS.value)
  settings = _settings()
  address = _ADDRESS.value
  if address and address.startswith('ray://'):
    raise common.UsageError(
        f'--address={address!r}: give the cluster\'s own address '
        '(<head>:6379, as `ray start --head` prints it) and run the sweep on '
        'a machine of the cluster; it reads its trials\' folders, which a '
        'Ray Client (ray://) connection from outside cannot.')
  root = os.path.abspath(_LOGDIR.value or os.path.join(
      'runs', 'sweeps', experiment.name))
  common.make_output_dir(root, '--logdir')
  ray_sweep = _import_ray_sweep()
  experiments.check_same_sweep(root, experiments.sweep_record(
      experiment, tasks, conditions, _SEEDS.value, settings))
  trials = experiments.grid(tasks, conditions, _SEEDS.value)
  print(f'{experiment.name} ({experiment.paper}): {len(trials)} '
        f'trial{"s" if len(trials) > 1 else ""} in {root}', flush=True)
  errors = ray_sweep.run(
      experiment, trials, settings, root, metrics.command_line(),
      max_concurrent=_MAX_CONCURRENT.value, address=address,
      progress_bar=_PROGRESS_BAR.value)
  summary, rows = experiments.write_summary(trials, root,
                                            settings.total_steps, errors)
  figure = experiments.plot_experiment(
      experiment, trials, root, os.path.join(root, f'{experiment.name}.png'))
  print(_table(rows))
  print(f'Summary: {summary}\nFigure: {figure}', flush=True)
  failed = [r for r in rows if r['status'] == 'failed']
  unfinished = [r for r in rows if r['status'] == 'unfinished']
  if failed:
    sys.exit(f'Error: {len(failed)} of {len(rows)} trials failed (their '
             'errors are in summary.csv, their tracebacks in their folders\' '
             f'{experiments.ERROR_TXT}); run the same command again to retry '
             'them.')
  if unfinished:
    sys.exit(f'{len(unfinished)} of {len(rows)} trials are unfinished; run '
             'the same command again to resume them.')


def run():
  """The `dexdlo-sweep` console script (setup.py) and `python -m
  agents.sweep`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('experiment')
  run_main(main)


if __name__ == '__main__':
  run()
