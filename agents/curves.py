"""The paper's training-curve figure (library part of `agents.plot`, which
`agents.train` and `agents.sweep`'s figures also use; no flags here, so any
binary can import it).

Success rate of the evaluations (blue, left axis) and mean training episode
reward (red, right axis) against environment steps: the mean over the runs,
shaded +- one standard deviation (paper Figs. "Training curves"). Runs are
aligned on the steps that all of them logged.
"""

import os
import warnings

from matplotlib import figure as figure_lib
import numpy as np

from . import common
from . import metrics

SUCCESS_COLOR = 'tab:blue'  # paper: blue is the success rate.
REWARD_COLOR = 'tab:red'  # paper: red is the mean reward per episode.


def aligned(logdirs, column, every_step=False):
  """(steps, values[run, step]) on the steps every run logged, or with
  `every_step` on the steps any run logged (NaN where a run has none: a
  run that stopped early leaves the others' later steps in place)."""
  runs = []
  for logdir in logdirs:
    path = os.path.join(logdir, metrics.METRICS_CSV)
    if not os.path.exists(path):
      raise common.UsageError(f'{path} does not exist.')
    runs.append({row['step']: row[column]
                 for row in metrics.read_metrics(path)})
  combine = set.union if every_step else set.intersection
  steps = sorted(combine(*(set(r) for r in runs)))
  nan = float('nan')
  return np.array(steps), np.array([[r.get(s, nan) for s in steps]
                                    for r in runs])


def draw_mean_std(axis, steps, values, color, label):
  """The mean over runs (`values[run, step]`) as a line with dots, shaded
  +- one standard deviation; steps where no run has a value stay gaps."""
  with warnings.catch_warnings():
    # All-NaN steps (no episode ended, evaluation off) stay NaN: a gap.
    warnings.simplefilter('ignore', RuntimeWarning)
    mean = np.nanmean(values, axis=0)
    std = np.nanstd(values, axis=0)
  axis.plot(steps, mean, color=color, label=label, marker='.')
  axis.fill_between(steps, mean - std, mean + std, color=color, alpha=0.25,
                    linewidth=0)


def plot_runs(logdirs, output, title=None):
  """Writes the figure for `logdirs` to `output` (PNG) and returns it."""
  figure = figure_lib.Figure(figsize=(6, 4))
  success_axis = figure.subplots()
  reward_axis = success_axis.twinx()
  for axis, column, color, label in (
      (success_axis, 'eval_success_rate', SUCCESS_COLOR, 'success rate'),
      (reward_axis, 'train_mean_reward', REWARD_COLOR,
       'mean episode reward')):
    draw_mean_std(axis, *aligned(logdirs, column), color, label)
    axis.set_ylabel(label, color=color)
    axis.tick_params(axis='y', labelcolor=color)
  success_axis.set_ylim(-0.02, 1.02)
  success_axis.set_xlabel('environment steps')
  runs = len(logdirs)
  success_axis.set_title(
      (title or 'DexDLO training') + f' ({runs} run{"s" if runs > 1 else ""})')
  figure.tight_layout()
  os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
  figure.savefig(output, dpi=120)
  return output


def plot(logdirs, output=None, title=None):
  """agents.plot: the figure of `logdirs` in `output` (default: the first
  one's curves.png), checked writable before anything is read. Returns
  the path written."""
  if output:
    common.make_output_dir(os.path.dirname(os.path.abspath(output)),
                           '--output')
  return plot_runs(logdirs, output or os.path.join(logdirs[0],
                                                   metrics.CURVES_PNG), title)
