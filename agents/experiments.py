"""The experiments of the paper's Sec. IV, each a named grid of training runs.

The library part of `agents.sweep` (no Ray here, so that any binary, Ray's
workers and the tests can import it; agents/ray_sweep.py runs a sweep):

- `EXPERIMENTS`: each experiment defined once, with the paper's figure it
  reproduces: tasks x conditions x seeds. A condition is a set of task
  kwargs (the ablations, the readings) and of training settings, any field
  of `configs.TrainConfig` but those a trial sets itself (`TRIAL_FIELDS`).
- `Trial` and `train_config`: one trial is one agents.train run, whose
  `configs.TrainConfig` is the sweep's `Settings` (agents.sweep's flags of
  the training settings, `SWEEP_SETTINGS`) with its condition's on top.
- `write_summary` and `plot_experiment`: `summary.csv` and the experiment's
  figure from the trials' folders.

A sweep's folder (`--logdir`) holds one folder per trial,
`<task>/<condition>/seed_<seed>`, with what agents.train writes
(metrics.csv, tensorboard/, checkpoints/, config.json, curves.png,
invocations.jsonl) and three files of the sweep's: `trial.json` (the trial
and the agents.train command that runs it alone), `train.log` (its output)
and, after a failure, `error.txt` (the traceback). Beside them:
`sweep.json` (the grid and the settings, which a re-run must repeat),
`summary.csv`, `<experiment>.png` and `ray/` (Ray Tune's experiment state).
"""

import dataclasses
import json
import math
import os
import textwrap
import types
import typing
import warnings

import matplotlib
from matplotlib import figure as figure_lib

from dexdlo_suite import suite

from . import common
from . import configs
from . import curves
from . import metrics

SWEEP_JSON = 'sweep.json'
SUMMARY_CSV = 'summary.csv'
TRIAL_JSON = 'trial.json'
TRIAL_LOG = 'train.log'
ERROR_TXT = 'error.txt'
RAY_DIR = 'ray'  # Ray Tune's storage_path: experiment state, trial results.


_NO_SETTINGS = types.MappingProxyType({})
# What a trial sets itself, which no condition may: its task and seed (the
# grid's), its task kwargs (its condition's own), its folder and `resume`
# (a re-run of the sweep continues it).
TRIAL_FIELDS = ('task', 'task_kwargs', 'seed', 'logdir', 'resume')
# How a trial executes unless its condition says otherwise: on the CPU,
# without agents.train's bar (its output is its train.log), with as many
# torch threads as Ray gives it CPUs (`Settings.cpus_per_trial`).
_TRIAL_EXECUTION = ('device', 'progress_bar', 'torch_threads',
                    'update_threads')
# agents.sweep's flags of the training settings, for every trial: every
# other field of `configs.TrainConfig`, by its name.
SWEEP_SETTINGS = tuple(name for name in configs.names()
                       if name not in TRIAL_FIELDS + _TRIAL_EXECUTION)


@dataclasses.dataclass(frozen=True)
class Condition:
  """One arm of an experiment: `task_kwargs` on top of the task's own, and
  `train_settings`, fields of `configs.TrainConfig` (any but
  `TRIAL_FIELDS`) -> the value its trials train with, e.g.
  `normalize='observation_and_reward'`."""
  name: str  # --conditions and the trial folder.
  label: str  # the figure's legend.
  task_kwargs: types.MappingProxyType = dataclasses.field(compare=False)
  train_settings: types.MappingProxyType = dataclasses.field(
      default_factory=lambda: _NO_SETTINGS, compare=False)

  def __post_init__(self):
    settable = [n for n in configs.names() if n not in TRIAL_FIELDS]
    wrong = [n for n in self.train_settings if n not in settable]
    if wrong:
      raise ValueError(f'Condition {self.name!r}: {", ".join(wrong)} cannot '
                       f'be set by a condition; its training settings are '
                       f'{", ".join(settable)}.')


@dataclasses.dataclass(frozen=True)
class Experiment:
  name: str  # --experiment.
  paper: str  # what it reproduces.
  tasks: typing.Tuple[str, ...]
  conditions: typing.Tuple[Condition, ...]

  def condition(self, name):
    return next(c for c in self.conditions if c.name == name)


def _condition(name, label, train_settings=None, **task_kwargs):
  return Condition(name, label, types.MappingProxyType(task_kwargs),
                   types.MappingProxyType(dict(train_settings or {})))


FULL = _condition('full', 'full')


def _reward_ablation(*removed):
  """The paper's reward without `removed` (dexdlo_suite.rewards
  REWARD_ABLATIONS): 'no_controlled_gating' pays r_reach's positive part
  outside the controlled state too; 'no_disabled' drops r_disabled and its
  failure."""
  labels = {'no_controlled_gating': 'no 1_controlled gating',
            'no_disabled': 'no R_disabled'}
  return _condition('+'.join(removed), ', '.join(labels[r] for r in removed),
                    reward_ablations=list(removed))


# The paper's numbered observation groups (Fig. 8 c, d) and the
# observation_ablations that remove them (dexdlo_suite.tasks.base).
OBSERVATION_GROUPS = {
    '①': 'no_palm',  # palm position, DLO-to-palm vectors (and distances): 103.
    '②': 'no_joint_velocities',  # hand joint velocities: 24.
    '③': 'nine_keypoints',  # 16 of the 25 keypoints: 192.
}


def _observation_ablation(*groups):
  return _condition('+'.join(OBSERVATION_GROUPS[g] for g in groups),
                    '−' + ''.join(groups),
                    observation_ablations=[OBSERVATION_GROUPS[g]
                                           for g in groups])


# The readings of what the paper leaves open (dexdlo_suite.tasks.config
# TaskConfig; docs/tasks.md "Readings where the paper is open"), each
# against the default: name -> config_overrides.
TASK_READINGS = {
    'vertical': dict(disabled_surface='vertical'),
    'smooth': dict(dlo_capsules='overlapping'),
    'contact': dict(dlo_contact='hand'),
    'joint_limit': dict(target_limit='joint_angle'),
}
# The action as the change of each joint target from the previous step's
# (dexdlo_suite.tasks.actions ACTIONS): an exploration change, not a reading
# of the paper's words ("clipping actions outside of the limit" makes its
# actions targets), so neither the probes nor the all-readings conditions
# take it: name -> config_overrides.
ACTION_CHANGES = {'change': dict(action='target_change')}
# Every name that sets task kwargs: name -> config_overrides.
TASK_OVERRIDES = types.MappingProxyType({**TASK_READINGS, **ACTION_CHANGES})
# Training settings a condition may add to the paper's: name -> fields of
# configs.TrainConfig.
TRAINING_SETTINGS = {
    # SB3's VecNormalize on the observation and the reward, or on the
    # observation alone.
    'normalized': dict(normalize='observation_and_reward'),
    'obs_normalized': dict(normalize='observation'),
    # SB3's target_kl, ours: the paper's settings let one update move the
    # policy far once it holds the DLO (docs/results.md "From scratch: the
    # study").
    'kl0.02': dict(ppo_target_kl=0.02),
    'kl0.05': dict(ppo_target_kl=0.05),
    # The paper's updates until the curriculum's 10th success (where the
    # paper starts to randomize), then bounded: they find the grab, and
    # unbounded they undo it (docs/results.md "From scratch: the study").
    'kl0.02_after10': dict(ppo_target_kl=0.02,
                           ppo_target_kl_after_successes=10),
    # The same switch to a tenth of SB3's learning rate, at which PPO keeps
    # the grab it found (docs/results.md "From scratch: the study").
    'lr3e-5_after10': dict(ppo_learning_rate=3e-5,
                           ppo_learning_rate_after_successes=10),
    # A third of SB3's learning rate (3e-4).
    'lr1e-4': dict(ppo_learning_rate=1e-4),
    # Exploration: SB3's state-dependent noise, or an initial std of 0.37
    # instead of 1 (of the action range's half-width). With the state-
    # dependent noise the std is per feature of the actor's last layer, and
    # an action's noise is that of all its features together: 0.14 brings
    # it near the independent noise's 1.
    'sde': dict(ppo_use_sde=True),
    'std0.37': dict(ppo_log_std_init=-1.0),
    'std0.14': dict(ppo_log_std_init=-2.0),
    # Colored exploration noise (--ppo_noise_color's help): the grabs' gaits
    # cycle the thumb and index finger at about 4 Hz, which independent
    # draws at 100 Hz leave to the actuators and the 0.4 rad limit to
    # filter. 0.5: what Hollenstein et al. (2024) found best for PPO; 1:
    # pink, Eberhard et al. (2023).
    'colored0.5': dict(ppo_noise_color=0.5),
    'pink': dict(ppo_noise_color=1.0),
    # A longer horizon than SB3's discount of 0.99 (--ppo_gamma's help).
    'gamma0.995': dict(ppo_gamma=0.995),
}
NORMALIZED = 'normalized'


def combination(*names):
  """The condition of readings `names` (of `TASK_READINGS`,
  `ACTION_CHANGES` and `TRAINING_SETTINGS`), named by them joined with '+'
  in the order given and labelled by them joined with ' + '."""
  overrides, train_settings = {}, {}
  for name in names:
    if name in TRAINING_SETTINGS:
      train_settings.update(TRAINING_SETTINGS[name])
    else:
      overrides.update(TASK_OVERRIDES[name])
  kwargs = dict(config_overrides=overrides) if overrides else {}
  return _condition('+'.join(names), ' + '.join(names),
                    train_settings=train_settings or None, **kwargs)


def _registry(*experiments):
  """name -> Experiment; refuses a name twice, within an experiment too."""
  registry = {}
  for experiment in experiments:
    names = [c.name for c in experiment.conditions]
    if experiment.name in registry or len(set(names)) != len(names):
      raise ValueError(f'Duplicate experiment or condition: {experiment}.')
    registry[experiment.name] = experiment
  return types.MappingProxyType(registry)


EXPERIMENTS = _registry(
    Experiment(
        'main', 'Sec. IV-B, Fig. 5 (grab right, grab left, pull) and Fig. 6 '
        '(end-tip control, bend): the five tasks with the paper\'s reward '
        'and observations', suite.TASK_NAMES, (FULL,)),
    Experiment(
        'reward_ablation', 'Sec. IV-D, Fig. 8 (a) success rate and (b) '
        'reward: grab right without the pose-regularized reward terms, one '
        'or both', ('grab_right',),
        (FULL, _reward_ablation('no_controlled_gating'),
         _reward_ablation('no_disabled'),
         _reward_ablation('no_controlled_gating', 'no_disabled'))),
    Experiment(
        # The paper removes ①, ② and ③ one at a time and "gradually": ①
        # then ② then ③ together, the combinations its caption mentions.
        'observation_ablation', 'Sec. IV-D, Fig. 8 (c) success rate and (d) '
        'reward: grab right without observation groups ① (palm and '
        'DLO-palm vectors), ② (joint velocities), ③ (16 of the 25 '
        'keypoints), and ①② and ①②③ together', ('grab_right',),
        (_condition('full', 'full obs'), _observation_ablation('①'),
         _observation_ablation('②'), _observation_ablation('③'),
         _observation_ablation('①', '②'),
         _observation_ablation('①', '②', '③'))),
    Experiment(
        'from_scratch', 'Sec. IV-B, Fig. 5: what lets the paper\'s PPO learn '
        'the grabs and pull from scratch: the readings of what the paper '
        'leaves open, one at a time and together, and VecNormalize',
        ('grab_left', 'grab_right', 'pull'),
        (_condition('paper', 'paper'), combination(NORMALIZED),
         *(combination(name) for name in TASK_READINGS),
         combination('joint_limit', NORMALIZED),
         combination('vertical', 'joint_limit'),
         combination('vertical', 'joint_limit', NORMALIZED),
         combination('vertical', 'smooth', 'joint_limit'),
         combination('vertical', 'smooth', 'joint_limit', NORMALIZED),
         combination(*TASK_READINGS), combination(*TASK_READINGS,
                                                  NORMALIZED),
         *(combination('vertical', 'joint_limit', *settings)
           for settings in (('kl0.02',), ('normalized', 'kl0.02'),
                            ('normalized', 'kl0.05'),
                            ('obs_normalized', 'kl0.02'),
                            ('normalized', 'lr1e-4'), ('lr1e-4',),
                            ('sde',), ('normalized', 'sde'), ('std0.37',),
                            ('normalized', 'std0.37'), ('sde', 'std0.14'),
                            ('gamma0.995',), ('colored0.5',), ('pink',),
                            ('normalized', 'colored0.5'),
                            ('normalized', 'pink'),
                            ('normalized', 'kl0.02', 'colored0.5'),
                            ('normalized', 'kl0.02', 'pink'),
                            ('kl0.02_after10',), ('lr3e-5_after10',))),
         combination('vertical', 'smooth', 'joint_limit', NORMALIZED,
                     'kl0.02'),
         *(combination('vertical', *limit, 'change', *settings)
           for limit in ((), ('joint_limit',))
           for settings in ((), ('kl0.02',), ('normalized', 'kl0.02'))))),
)


def get(name):
  """The experiment `name`, or a UsageError listing the valid ones."""
  if name not in EXPERIMENTS:
    raise common.UsageError(
        f'--experiment={name!r} is not an experiment; valid: '
        f'{", ".join(EXPERIMENTS)}.')
  return EXPERIMENTS[name]


def narrow(experiment, tasks=None, conditions=None):
  """(tasks, conditions) of `experiment`, narrowed to the names given (in
  the experiment's order); a UsageError lists the valid names of an unknown
  one."""
  def pick(flag, names, valid):
    if not names:
      return tuple(valid)
    unknown = [n for n in names if n not in valid]
    if unknown:
      raise common.UsageError(
          f'--{flag}: {", ".join(map(repr, unknown))} not in experiment '
          f'{experiment.name!r}; valid: {", ".join(valid)}.')
    return tuple(n for n in valid if n in names)
  tasks = pick('tasks', tasks, experiment.tasks)
  names = pick('conditions', conditions,
               [c.name for c in experiment.conditions])
  return tasks, tuple(experiment.condition(n) for n in names)


@dataclasses.dataclass(frozen=True)
class Settings:
  """What every trial of a sweep trains with: `train`, agents.sweep's flags
  of the training settings (`SWEEP_SETTINGS` -> value; one left out keeps
  its `configs.TrainConfig` default), and `cpus_per_trial`, the CPUs Ray
  gives a trial, which are its torch threads."""
  train: typing.Mapping[str, typing.Any] = dataclasses.field(
      default_factory=dict)
  cpus_per_trial: int = 1

  def flags(self):
    """agents.sweep's flags that give these settings: name -> value."""
    values = configs.defaults()
    values.update(self.train)
    return dict({name: values[name] for name in SWEEP_SETTINGS},
                cpus_per_trial=self.cpus_per_trial)


@dataclasses.dataclass(frozen=True)
class Trial:
  task: str
  condition: Condition
  seed: int

  @property
  def name(self):
    return f'{self.task}/{self.condition.name}/seed_{self.seed}'

  def logdir(self, root):
    return os.path.join(os.path.abspath(root), self.task, self.condition.name,
                        f'seed_{self.seed}')


def grid(tasks, conditions, seeds):
  """Every trial: tasks x conditions x seeds 0..seeds-1, in that order."""
  return [Trial(task, condition, seed) for task in tasks
          for condition in conditions for seed in range(seeds)]


def with_condition(settings, name, given=()):
  """agents.train --condition: `settings` (`configs.TrainConfig` fields ->
  values) with the from_scratch condition `name`'s task kwargs added to
  `task_kwargs` and its training settings set, as its trials train. A
  UsageError names an unknown condition (listing the valid ones), or a
  field in `given` (set on the command line) or a task kwarg that the
  condition sets."""
  experiment = get('from_scratch')
  valid = [c.name for c in experiment.conditions]
  if name not in valid:
    raise common.UsageError(
        f'--condition={name!r} is not a condition of the from_scratch '
        f'experiment; valid: {", ".join(valid)}.')
  condition = experiment.condition(name)
  task_kwargs = dict(settings['task_kwargs'] or {})
  clashes = [f'--{field}' for field in condition.train_settings
             if field in given] + [
                 f'--task_kwargs key {key!r}' for key in condition.task_kwargs
                 if key in task_kwargs]
  if clashes:
    raise common.UsageError(
        f'--condition={name} sets {", ".join(clashes)}; give either the '
        f'condition or the setting.')
  task_kwargs.update(condition.task_kwargs)
  return {**settings, **condition.train_settings, 'task_kwargs': task_kwargs}


def train_config(trial, root, settings):
  """The `configs.TrainConfig` of `trial`: the sweep's `settings`, executed
  as `_TRIAL_EXECUTION` says, with its condition's training settings on
  top, in the trial's folder under `root`; `resume`, so that a re-run
  continues that folder."""
  cpus = settings.cpus_per_trial
  return configs.TrainConfig(**{
      **settings.train,
      **dict(device='cpu', progress_bar=False, torch_threads=cpus,
             update_threads=cpus),
      **trial.condition.train_settings,
      **dict(task=trial.task, task_kwargs=dict(trial.condition.task_kwargs),
             seed=trial.seed, logdir=trial.logdir(root), resume=True)})


def train_command(config):
  """The agents.train command line that trains `config` alone (the trial
  of a sweep, outside it)."""
  return ['python', '-m', 'agents.train', *configs.flag_arguments(config)]


def sweep_record(experiment, tasks, conditions, seeds, settings):
  """What `sweep.json` holds: agents.sweep's flags that make the grid and
  the settings, name -> value. A re-run on the same folder must give the
  same (`check_same_sweep`)."""
  return dict(experiment=experiment.name, tasks=list(tasks),
              conditions=[c.name for c in conditions], seeds=seeds,
              **settings.flags())


def check_same_sweep(logdir, record):
  """Writes `sweep.json` in a new sweep folder and returns False; in one
  that has it, returns True, or raises a UsageError naming what differs
  unless `record` is the same (a setting the file lacks counts as its
  default)."""
  path = os.path.join(logdir, SWEEP_JSON)
  if not os.path.exists(path):
    with open(path, 'w') as file:
      json.dump(record, file, indent=2)
    return False
  with open(path) as file:
    saved = dict(Settings().flags(), **json.load(file))
  different = [f'--{key}: {saved.get(key)!r} there, {value!r} now'
               for key, value in record.items() if saved.get(key) != value]
  if different:
    raise common.UsageError(
        f'--logdir={logdir!r} holds another sweep ({"; ".join(different)}). '
        'Re-run its command to resume it, or choose another --logdir.')
  return True


def write_trial_record(trial, config, sweep_command):
  """The trial's `trial.json`: what it is, the sweep's command and the
  agents.train command that trains its `config` alone."""
  with open(os.path.join(config.logdir, TRIAL_JSON), 'w') as file:
    json.dump(dict(name=trial.name, task=trial.task,
                   condition=trial.condition.name, seed=trial.seed,
                   task_kwargs=config.task_kwargs,
                   sweep_command=list(sweep_command),
                   train_command=train_command(config)), file, indent=2)


# --- What a trial's folder says. ---


def trial_metrics(logdir):
  """The rows of a trial's metrics.csv ([] before its first)."""
  path = os.path.join(logdir, metrics.METRICS_CSV)
  return metrics.read_metrics(path) if os.path.exists(path) else []


def trial_error(logdir):
  """The last line of a trial's error.txt (the exception), or None."""
  path = os.path.join(logdir, ERROR_TXT)
  if not os.path.exists(path):
    return None
  with open(path) as file:
    lines = [line.strip() for line in file if line.strip()]
  return lines[-1] if lines else 'failed (empty error.txt)'


SUMMARY_COLUMNS = (
    'task', 'condition', 'seed',
    'status',  # finished, failed or unfinished (interrupted, not yet run).
    'steps',  # the last evaluation's environment step.
    'final_eval_success_rate', 'best_eval_success_rate', 'best_eval_step',
    'final_eval_mean_reward',
    'final_train_mean_reward',  # training episodes since the previous row.
    'final_eval_time_to_success_s',  # mean over its successful episodes.
    # What explains the outcome, over all training steps: the successful
    # training episodes, the shares of steps in the controlled and disabled
    # states, and X's mean move toward G per training episode (m).
    'train_successes',
    'train_controlled_share',
    'train_disabled_share',
    'train_mean_distance_moved_m',
    # The PPO updates' mean approximate KL (metrics.csv's ppo_approx_kl,
    # weighted by the steps each row covers).
    'ppo_approx_kl',
    'wall_seconds',  # training and evaluation time (metrics.csv), resumes
                     # summed, the work a kill lost not counted.
    'error',  # failed: the exception (the traceback is in error.txt).
    'logdir',
)


def summary_row(trial, root, total_steps, error=None):
  """One `summary.csv` row from the trial's folder; `error`: why it
  failed (None: it did not)."""
  logdir = trial.logdir(root)
  rows = trial_metrics(logdir)
  previous = 0.0
  for row in rows:  # The training steps each row covers.
    row['step_weight'], previous = row['step'] - previous, row['step']
  nan = math.nan
  last = rows[-1] if rows else {}
  evaluated = [r for r in rows if not math.isnan(r['eval_success_rate'])]
  best = max(evaluated, key=lambda r: r['eval_success_rate'], default={})
  steps = int(last.get('step', 0))
  if error:
    status = 'failed'
  elif rows and steps >= total_steps:
    status = 'finished'
  else:
    status = 'unfinished'
  return dict(
      task=trial.task, condition=trial.condition.name, seed=trial.seed,
      status=status, steps=steps,
      final_eval_success_rate=last.get('eval_success_rate', nan),
      best_eval_success_rate=best.get('eval_success_rate', nan),
      best_eval_step=int(best['step']) if best else '',
      final_eval_mean_reward=last.get('eval_mean_reward', nan),
      final_train_mean_reward=last.get('train_mean_reward', nan),
      final_eval_time_to_success_s=last.get('eval_mean_time_to_success_s',
                                            nan),
      **_training_indicators(rows),
      wall_seconds=(last.get('wall_seconds', 0.0)
                    + sum(r['eval_seconds'] for r in rows
                          if not math.isnan(r['eval_seconds']))),
      error=error or '', logdir=os.path.relpath(logdir, root))


def _training_indicators(rows):
  """The summary's training columns from a trial's metrics rows (rows
  written before a column existed count as missing)."""
  nan = math.nan

  def total(column, weight):
    pairs = [(r.get(column, nan), r[weight]) for r in rows]
    pairs = [(v, w) for v, w in pairs if not math.isnan(v) and w > 0]
    weights = sum(w for _, w in pairs)
    return sum(v * w for v, w in pairs) / weights if weights else nan

  episodes = [r for r in rows if r['train_episodes'] > 0]
  return dict(
      train_successes=int(round(sum(
          r['train_success_rate'] * r['train_episodes'] for r in episodes))),
      train_controlled_share=total('train_controlled_share', 'step_weight'),
      train_disabled_share=total('train_disabled_share', 'step_weight'),
      train_mean_distance_moved_m=total('train_mean_distance_moved_m',
                                        'train_episodes'),
      ppo_approx_kl=total('ppo_approx_kl', 'step_weight'))


def write_summary(trials, root, settings, errors):
  """Writes `<root>/summary.csv`, one row per trial of a sweep with
  `settings`; `errors`: trial name -> its error for the failed ones.
  Returns (path, rows)."""
  rows = [summary_row(t, root, train_config(t, root, settings).total_steps,
                      errors.get(t.name)) for t in trials]
  path = os.path.join(root, SUMMARY_CSV)
  metrics.write_csv(path, SUMMARY_COLUMNS, rows)
  return path, rows


def summary_table(rows):
  """The summary's rows as the table agents.sweep prints."""
  header = ('trial', 'status', 'steps', 'final success', 'best success',
            'wall time')
  number = lambda v: 'n/a' if v != v else f'{v:.2f}'
  lines = [header]
  for row in rows:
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


def incomplete_message(rows):
  """Why a sweep whose summary has `rows` ends with a non-zero status (its
  failed or unfinished trials, and how to go on), or None."""
  failed = [r for r in rows if r['status'] == 'failed']
  unfinished = [r for r in rows if r['status'] == 'unfinished']
  if failed:
    return (f'Error: {len(failed)} of {len(rows)} trials failed (their '
            'errors are in summary.csv, their tracebacks in their folders\' '
            f'{ERROR_TXT}); run the same command again to retry them.')
  if unfinished:
    return (f'{len(unfinished)} of {len(rows)} trials are unfinished; run '
            'the same command again to resume them.')
  return None


# --- The figure. ---

_PANELS_PER_ROW = 3  # Fig. 5's row of three; Fig. 6's two go below.


def _seeds(count):
  return f'{count} seed{"" if count == 1 else "s"}'


def _logs_column(logdir, column):
  """Whether a trial's metrics log `column` (older runs lack the newer
  columns)."""
  rows = trial_metrics(logdir)
  return bool(rows) and any(not math.isnan(r.get(column, math.nan))
                            for r in rows)


# What explains a trial's outcome, a panel each where a trial logs it.
_INDICATOR_PANELS = (
    ('train_controlled_share', 'controlled share'),
    ('train_mean_distance_moved_m', 'X moved toward G per episode (m)'))


def plot_experiment(experiment, trials, root, output):
  """The experiment's figure in the paper's layout, the mean +- std over
  the seeds that logged each step (agents.curves):

  - one condition (`main`, Figs. 5 and 6): a panel per task, success rate
    (blue, left axis) and mean training reward (red, right axis), as
    agents.plot draws one run;
  - several conditions (the ablations, Fig. 8): a row per task, (a) the
    success rate and (b) the mean reward, one line per condition, with a
    legend beside the row, (c) the controlled share of the training steps
    and (d) X's mean move toward G per training episode, where the trials
    log them.

  Trials without metrics yet are left out. Returns `output`."""

  def logdirs(task, condition):
    return [t.logdir(root) for t in trials
            if (t.task, t.condition) == (task, condition)
            and trial_metrics(t.logdir(root))]

  tasks = list(dict.fromkeys(t.task for t in trials))
  conditions = list(dict.fromkeys(t.condition for t in trials))
  letters = iter('abcdefghijklmnopqrstuvwxyz')
  legends = []
  if len(conditions) == 1:
    columns = min(len(tasks), _PANELS_PER_ROW)
    rows = math.ceil(len(tasks) / columns)
    figure = figure_lib.Figure(figsize=(5 * columns, 3.6 * rows))
    axes = figure.subplots(rows, columns, squeeze=False)
    for axis in axes.flat[len(tasks):]:
      axis.set_visible(False)
    for axis, task in zip(axes.flat, tasks):
      runs = logdirs(task, conditions[0])
      reward_axis = axis.twinx()
      for panel, column, color, label in (
          (axis, 'eval_success_rate', curves.SUCCESS_COLOR, 'success rate'),
          (reward_axis, 'train_mean_reward', curves.REWARD_COLOR,
           'mean episode reward')):
        if runs:
          curves.draw_mean_std(panel, *curves.aligned(runs, column,
                                                      every_step=True),
                               color, label)
        panel.set_ylabel(label, color=color)
        panel.tick_params(axis='y', labelcolor=color)
      axis.set_ylim(-0.02, 1.02)
      axis.set_xlabel('environment steps')
      axis.set_title(f'({next(letters)}) {task} ({_seeds(len(runs))})')
  else:
    panels = [('eval_success_rate', 'success rate'),
              ('train_mean_reward', 'mean episode reward')] + [
                  (column, label) for column, label in _INDICATOR_PANELS
                  if any(_logs_column(t.logdir(root), column)
                         for t in trials)]
    figure = figure_lib.Figure(figsize=(5.5 * len(panels), 3.8 * len(tasks)))
    axes = figure.subplots(len(tasks), len(panels), squeeze=False)
    # tab20's ten dark colors, then their light pairs.
    colors = (matplotlib.colormaps['tab20'].colors[0::2]
              + matplotlib.colormaps['tab20'].colors[1::2])
    for row, task in zip(axes, tasks):
      for axis, (column, label) in zip(row, panels):
        for index, condition in enumerate(conditions):
          runs = [run for run in logdirs(task, condition)
                  if _logs_column(run, column)]
          if runs:
            curves.draw_mean_std(
                axis, *curves.aligned(runs, column, every_step=True),
                colors[index % len(colors)],
                f'{condition.label} ({_seeds(len(runs))})')
        axis.set_xlabel('environment steps')
        axis.set_ylabel(label)
        axis.set_title(f'({next(letters)}) {task}: {label}')
        if column in ('eval_success_rate', 'train_controlled_share'):
          axis.set_ylim(-0.02, 1.02)
      # Beside the row, where it hides no curve.
      with warnings.catch_warnings():  # No run has metrics yet.
        warnings.simplefilter('ignore', UserWarning)
        handles, labels = row[0].get_legend_handles_labels()
        legend = row[-1].legend(handles, labels, fontsize='small',
                                loc='upper left', bbox_to_anchor=(1.02, 1.0),
                                ncol=max(1, math.ceil(len(labels) / 12)))
        legend.set_in_layout(False)
        legends.append(legend)
  width_inches = figure.get_size_inches()[0]
  figure.suptitle(textwrap.fill(f'{experiment.name}: {experiment.paper}',
                                width=int(width_inches * 15)),
                  fontsize='small')
  figure.tight_layout()
  figure.savefig(output, dpi=120, bbox_inches='tight',
                 bbox_extra_artists=legends)
  return output
