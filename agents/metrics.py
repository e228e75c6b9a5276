"""The files of a training run's log directory besides its checkpoints: the
metrics CSV and its columns, the configuration, the curves and the record of
the commands that made the run.
"""

import csv
import json
import math
import os
import subprocess
import sys
import time

METRICS_CSV = 'metrics.csv'
CONFIG_JSON = 'config.json'
CURVES_PNG = 'curves.png'
INVOCATIONS_JSONL = 'invocations.jsonl'

# One row per evaluation; NaN where a value is not available (no training
# episode ended since the last row, evaluation off, no success, no
# curriculum).
METRICS_COLUMNS = (
    'step',  # environment steps so far (all envs).
    'train_episodes',  # training episodes ended since the previous row.
    'train_mean_reward',  # their mean return.
    'train_success_rate',
    'train_mean_length',  # control steps.
    # What explains a training outcome, over the training steps since the
    # previous row: the shares of steps in the controlled and disabled
    # states, and X's mean move toward G per ended episode (m, from its
    # first step's distance to its last's).
    'train_controlled_share',
    'train_disabled_share',
    'train_mean_distance_moved_m',
    # The PPO updates since the previous row, per update: SB3's approximate
    # KL between the policy before and after (of its last epoch), its clip
    # fraction, and its epochs (SB3: n_epochs, unless target_kl stopped it).
    'ppo_approx_kl',
    'ppo_clip_fraction',
    'ppo_epochs',
    'eval_episodes',
    'eval_success_rate',
    'eval_mean_reward',
    'eval_mean_length',
    'eval_mean_time_to_success_s',
    'curriculum_successes',  # mean over the training envs.
    'steps_per_second',  # training steps / (rollout + update) seconds.
    'rollout_seconds',  # since the previous row.
    'update_seconds',
    'eval_seconds',
    'wall_seconds',  # rollout + update seconds so far, across resumes.
)


def source_commit():
  """(commit, dirty) of the checkout this code runs from, or (None, None)
  outside a git checkout."""
  here = os.path.dirname(os.path.abspath(__file__))
  try:
    commit = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=here,
                            capture_output=True, text=True, timeout=10,
                            check=True).stdout.strip()
    status = subprocess.run(['git', 'status', '--porcelain',
                             '--untracked-files=no'], cwd=here,
                            capture_output=True, text=True, timeout=10,
                            check=True).stdout
  except (OSError, subprocess.SubprocessError):
    return None, None
  return commit, bool(status.strip())


def command_line():
  """This process's command line, as `python -m <module> <args>` when it
  runs a module."""
  main = getattr(sys.modules.get('__main__'), '__spec__', None)
  program = ['python', '-m', main.name] if main else ['python', sys.argv[0]]
  return program + sys.argv[1:]


def record_invocation(logdir, start_step, command=None):
  """Appends the command line (`command`, default this process's), source
  commit and start step to the run's `invocations.jsonl`: a resumed run
  lists every command and commit that made it."""
  commit, dirty = source_commit()
  line = dict(command=list(command or command_line()),
              commit=commit, dirty=dirty, start_step=int(start_step),
              time=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()))
  with open(os.path.join(logdir, INVOCATIONS_JSONL), 'a') as file:
    file.write(json.dumps(line) + '\n')


def read_metrics(path):
  """Rows of a metrics CSV as dicts of floats."""
  with open(path, newline='') as file:
    return [{k: float(v) if v not in ('', None) else math.nan
             for k, v in row.items()} for row in csv.DictReader(file)]


def truncate_metrics(path, max_step):
  """Drops rows after `max_step` (those written after the checkpoint a
  resumed run starts from), atomically."""
  if not os.path.exists(path):
    return
  with open(path, newline='') as file:
    rows = list(csv.DictReader(file))
  kept = [row for row in rows
          if None not in row.values() and float(row['step']) <= max_step]
  write_csv(path, METRICS_COLUMNS, kept)


def write_csv(path, columns, rows):
  """Writes `rows` (dicts) under the header `columns` to `path` atomically:
  a kill leaves the old file or the new one, never half of one."""
  temporary = path + '.tmp'
  with open(temporary, 'w', newline='') as file:
    writer = csv.DictWriter(file, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
  os.replace(temporary, path)


def append_metrics(path, row):
  """Appends `row` to the metrics CSV at `path`, first rewriting a file
  whose header is not `METRICS_COLUMNS` (a run begun before a column was
  added, then resumed) with the columns it lacks as NaN."""
  if os.path.exists(path):
    with open(path, newline='') as file:
      header = next(csv.reader(file), None)
    if header is not None and tuple(header) != METRICS_COLUMNS:
      _rewrite_with_columns(path)
  new = not os.path.exists(path) or os.path.getsize(path) == 0
  with open(path, 'a', newline='') as file:
    writer = csv.DictWriter(file, fieldnames=METRICS_COLUMNS)
    if new:
      writer.writeheader()
    writer.writerow({k: row.get(k, math.nan) for k in METRICS_COLUMNS})
    file.flush()
    os.fsync(file.fileno())


def _rewrite_with_columns(path):
  """Rewrites the CSV at `path` with `METRICS_COLUMNS`, atomically: a
  column it lacks is NaN, a column that is no longer one is refused."""
  with open(path, newline='') as file:
    rows = list(csv.DictReader(file))
  unknown = set(rows[0]) - set(METRICS_COLUMNS) if rows else set()
  if unknown:
    raise ValueError(f'{path} has columns that are not metrics columns: '
                     f'{sorted(unknown)}.')
  write_csv(path, METRICS_COLUMNS,
            [{k: row.get(k, math.nan) for k in METRICS_COLUMNS}
             for row in rows])
