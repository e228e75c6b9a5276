"""Running an experiment's trials on Ray Tune (the part of agents.sweep that
imports Ray: the `sweep` extra).

- `sweep`: what agents.sweep does. It refuses another sweep's folder and
  a second agents.sweep on the same folder, runs the trials that are not
  finished, then writes `summary.csv` and the experiment's figure.
- `run_trial`, the trainable: one trial is agents.train's training
  (`training.train`) in the Ray worker's own process, with the trial's
  `configs.TrainConfig` (`experiments.train_config`), so a trial writes
  what a plain agents.train run writes and logs the same metrics. Each
  metrics row goes to Tune as a result. The trial's lines, and the log
  records and warnings of the libraries it runs, go to its folder's
  train.log through `logging`; a failure leaves the traceback in its
  error.txt.
- `run`: the Tuner. Ray Tune schedules the trials on the CPUs of the local
  machine or of a cluster (`address`), `cpus_per_trial` each (one
  environment, as the paper), at most `max_concurrent` at a time. Run
  again, a sweep gives Tune the trials whose folders do not hold their
  finished run, and each of those continues from the newest checkpoint in
  its folder (agents.train's `--resume`, which every trial has), so
  interrupted and failed trials go on and finished ones are not run again.
- `Reporter`: a line on stdout per trial event (started or resumed,
  evaluated, finished, failed) and a bar of the steps of all trials.
"""

import contextlib
import fcntl
import logging
import os
import re
import socket
import time
import traceback

import ray
from ray import tune

from . import checkpoints
from . import common
from . import configs
from . import experiments
from . import progress
from . import training

_SWEEP_LOCK = '.sweep.lock'


# --- The trial, in a Ray worker. ---


def run_trial(tune_config):
  """Ray Tune's function trainable. `tune_config['trial']`: the trial's
  name, train_config (its `TrainConfig.to_dict`) and command (the sweep's
  command line)."""
  spec = tune_config['trial']
  config = configs.from_dict(spec['train_config'])
  os.makedirs(config.logdir, exist_ok=True)
  error_path = os.path.join(config.logdir, experiments.ERROR_TXT)
  if os.path.exists(error_path):
    os.remove(error_path)
  with _logging_to(os.path.join(config.logdir,
                                experiments.TRIAL_LOG)) as logger:
    try:
      step = checkpoints.finished_step(config)
      if step is not None:
        logger.info(f'{config.logdir} is already at step {step} >= '
                    f'--total_steps={config.total_steps}; nothing to train.')
        rows = experiments.trial_metrics(config.logdir)
        if rows:
          tune.report(_result(rows[-1]))
        return
      training.train(config, command=spec['command'], log=logger.info,
                     on_row=lambda row: tune.report(_result(row)))
    except BaseException:
      logger.exception('The trial failed.')
      with open(error_path, 'w') as file:
        file.write(traceback.format_exc())
      raise


def _result(row):
  return {key: float(value) for key, value in row.items()}


@contextlib.contextmanager
def _logging_to(path):
  """Yields the trial's logger; while the block runs, this process's log
  records at INFO and above (the trial's lines, absl's logs) and Python's
  warnings are appended to `path` too."""
  handler = logging.FileHandler(path)
  handler.setFormatter(logging.Formatter('%(message)s'))
  root = logging.getLogger()
  level = root.level
  root.addHandler(handler)
  root.setLevel(logging.INFO)
  logging.captureWarnings(True)
  try:
    yield logging.getLogger(__name__)
  finally:
    logging.captureWarnings(False)
    root.setLevel(level)
    root.removeHandler(handler)
    handler.close()


# --- The driver. ---


def _trial_name(trial):
  return trial.config['trial']['name']


def _trial_dirname(trial):
  return trial.config['trial']['name'].replace('/', '_')


def _duration(seconds):
  minutes, seconds = divmod(int(round(seconds)), 60)
  hours, minutes = divmod(minutes, 60)
  return (f'{hours} h {minutes} min' if hours else
          f'{minutes} min {seconds} s' if minutes else f'{seconds} s')


def _number(value, digits):
  return 'n/a' if value != value else f'{value:.{digits}f}'


def _finished(config):
  """Whether the trial of `config` holds its finished run without an
  error; a checkpoint that cannot be read is the trial's to report."""
  try:
    step = checkpoints.finished_step(config)
  except common.UsageError:
    return False
  return step is not None and experiments.trial_error(config.logdir) is None


class Reporter:
  """The sweep's output: one line per trial event, and the overall bar.
  `trials`: trial name -> (Trial, TrainConfig); `finished_earlier`: how
  many of them an earlier run of the sweep finished."""

  def __init__(self, trials, root, bar, finished_earlier):
    self._trials = trials
    self._root = root
    self._bar = bar
    self._start = time.monotonic()
    self._trial_start = {}
    self._steps = {}
    for name, (_, config) in trials.items():
      rows = experiments.trial_metrics(config.logdir)
      step = int(rows[-1]['step']) if rows else 0
      self._steps[name] = min(step, config.total_steps)
    self._finished = finished_earlier
    self._update_bar()

  def _update_bar(self):
    self._bar.update(sum(self._steps.values()))

  def _line(self, name, text):
    elapsed = time.monotonic() - self._start
    hours, rest = divmod(int(elapsed), 3600)
    print(f'[{hours}:{rest // 60:02d}:{rest % 60:02d}] {name}: {text}',
          flush=True)

  def started(self, name):
    self._trial_start[name] = time.monotonic()
    found = checkpoints.list_checkpoints(self._trials[name][1].logdir)
    self._line(name, f'resumed from step {found[-1][0]}' if found
               else 'started')

  def evaluated(self, name, result):
    if 'step' not in result:
      return
    step = int(result['step'])
    self._steps[name] = min(step, self._trials[name][1].total_steps)
    self._update_bar()
    self._line(name, f'evaluated at step {step}: success '
               f'{_number(result["eval_success_rate"], 2)}, eval reward '
               f'{_number(result["eval_mean_reward"], 1)}, train reward '
               f'{_number(result["train_mean_reward"], 1)}')

  def finished(self, name):
    self._finished += 1
    trial, config = self._trials[name]
    row = experiments.summary_row(trial, self._root, config.total_steps)
    self._steps[name] = min(row['steps'], config.total_steps)
    self._update_bar()
    took = time.monotonic() - self._trial_start.get(name, self._start)
    self._line(name, f'finished at step {row["steps"]} in {_duration(took)}: '
               f'success {_number(row["final_eval_success_rate"], 2)} (best '
               f'{_number(row["best_eval_success_rate"], 2)}) '
               f'[{self._finished} of {len(self._trials)} trials finished]')

  def failed(self, name, error):
    logdir = self._trials[name][1].logdir
    self._line(name, f'failed: {error} (traceback: '
               f'{os.path.join(logdir, experiments.ERROR_TXT)})')


class TrialEvents(tune.Callback):
  """Passes Tune's trial events to the sweep's `Reporter`."""

  def __init__(self, reporter):
    self._reporter = reporter

  def __reduce__(self):
    # Tune pickles its callbacks into the experiment's state, for a
    # Tuner.restore that a sweep does not use; the Reporter, with its
    # terminal, stays here.
    return (TrialEvents, (None,))

  def on_trial_start(self, iteration, trials, trial, **info):
    self._reporter.started(_trial_name(trial))

  def on_trial_result(self, iteration, trials, trial, result, **info):
    self._reporter.evaluated(_trial_name(trial), result)

  def on_trial_complete(self, iteration, trials, trial, **info):
    self._reporter.finished(_trial_name(trial))

  def on_trial_error(self, iteration, trials, trial, **info):
    error = None
    if trial.error_file and os.path.exists(trial.error_file):
      with open(trial.error_file) as file:
        error = file.read()
    self._reporter.failed(_trial_name(trial),
                          _record_error(trial.config['trial'], error))


def _record_error(spec, error):
  """The trial's error line. A failure the trial could not record itself
  (its worker died, or it failed before its folder's error.txt was open) is
  written to that error.txt from Tune's error text."""
  logdir = spec['train_config']['logdir']
  line = experiments.trial_error(logdir)
  if line is None and error is not None:
    with open(os.path.join(logdir, experiments.ERROR_TXT), 'w') as file:
      file.write(re.sub(r'\x1b\[[0-9;]*m', '', str(error)).rstrip() + '\n')
    line = experiments.trial_error(logdir)
  return line or 'failed'


def _worker_env():
  """Environment variables of the trials' workers: the checkout on the
  path (in a checkout this package is `agents`, which is not installed),
  and the working directory left alone (Tune would move it to its trial
  folder; the trials write to absolute paths)."""
  env = {'RAY_CHDIR_TO_TRIAL_DIR': '0'}
  if __package__ == 'agents':
    checkout = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env['PYTHONPATH'] = checkout + os.pathsep + '${PYTHONPATH}'
  return env


def check_address(address):
  """A UsageError for a Ray address a sweep cannot run on."""
  if address and address.startswith('ray://'):
    raise common.UsageError(
        f'--address={address!r}: give the cluster\'s own address '
        '(<head>:6379, as `ray start --head` prints it) and run the sweep on '
        'a machine of the cluster; it reads its trials\' folders, which a '
        'Ray Client (ray://) connection from outside cannot.')


def _start_ray(address):
  """A local Ray on this machine's cores (`address` None), or a connection
  to the cluster at `address`; a cluster that does not answer is a
  UsageError."""
  options = dict(include_dashboard=False, logging_level=logging.WARNING,
                 log_to_driver=False, runtime_env={'env_vars': _worker_env()})
  if not address:
    ray.init(address='local', num_cpus=len(os.sched_getaffinity(0)),
             **options)
    return
  host, _, port = address.rpartition(':')
  if host and port.isdigit():
    # Ray retries an address where nothing listens for minutes.
    try:
      socket.create_connection((host, int(port)), timeout=10).close()
    except OSError as error:
      raise common.UsageError(
          f'--address={address!r}: no Ray cluster answers there '
          f'({error.strerror or error}); start one with `ray start --head` '
          'and pass the address it prints.') from None
  try:
    ray.init(address=address, **options)
  except (ConnectionError, RuntimeError, SystemExit) as error:
    # Ray exits (SystemExit 15) when no cluster answers at the address.
    raise common.UsageError(
        f'--address={address!r}: no Ray cluster answered there '
        f'({type(error).__name__}: {error}); start one with `ray start '
        '--head` and pass the address it prints.') from None


def run(experiment, specs, root, reporter, cpus_per_trial,
        max_concurrent=None, address=None):
  """Runs the trials `specs` (`run_trial`'s) on Ray Tune, telling
  `reporter` their events; returns trial name -> error line of the trials
  that failed."""
  # Tune's own status tables and its tracebacks of failed trials are off
  # (the Reporter's lines and the trials' error.txt replace them); values
  # set in the environment are kept. Tune reads them when it runs.
  os.environ.setdefault('RAY_AIR_NEW_OUTPUT', '0')
  os.environ.setdefault('TUNE_PRINT_ALL_TRIAL_ERRORS', '0')
  _start_ray(address)
  try:
    tuner = tune.Tuner(
        tune.with_resources(run_trial, {'cpu': cpus_per_trial}),
        param_space={'trial': tune.grid_search(specs)},
        tune_config=tune.TuneConfig(
            max_concurrent_trials=max_concurrent, reuse_actors=False,
            trial_name_creator=_trial_name,
            trial_dirname_creator=_trial_dirname),
        run_config=tune.RunConfig(
            name=experiment.name,
            storage_path=os.path.join(root, experiments.RAY_DIR), verbose=0,
            callbacks=[TrialEvents(reporter)],
            failure_config=tune.FailureConfig(max_failures=0)))
    results = tuner.fit()
  finally:
    if not address:
      ray.shutdown()
  return {result.config['trial']['name']: _record_error(
      result.config['trial'], result.error)
          for result in results if result.error is not None}


@contextlib.contextmanager
def _only_sweep_on(root):
  """Holds `root`'s sweep lock (flock: released when the process dies,
  SIGKILL included), or raises a UsageError when another agents.sweep
  holds it."""
  with open(os.path.join(root, _SWEEP_LOCK), 'a') as file:
    try:
      fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      raise common.UsageError(f'Another agents.sweep is running on '
                              f'--logdir={root!r}.') from None
    yield


def sweep(experiment, tasks, conditions, seeds, settings, root, command,
          max_concurrent=None, address=None, progress_bar=True):
  """agents.sweep: runs (or resumes) the trials of `experiment`'s `tasks`
  x `conditions` x `seeds` seeds with `settings` in the folder `root`,
  then writes summary.csv and the figure and prints the table. `command`:
  the sweep's command line, which each trial records. Returns the summary
  rows."""
  check_address(address)
  trials = experiments.grid(tasks, conditions, seeds)
  named = {trial.name: (trial, experiments.train_config(trial, root,
                                                       settings))
           for trial in trials}
  for _, config in named.values():
    training.check(config)
  common.make_output_dir(root, '--logdir')
  with _only_sweep_on(root):
    resumed = experiments.check_same_sweep(root, experiments.sweep_record(
        experiment, tasks, conditions, seeds, settings))
    print(f'{experiment.name} ({experiment.paper}): {len(trials)} '
          f'trial{"s" if len(trials) > 1 else ""} in {root}', flush=True)
    for trial, config in named.values():
      os.makedirs(config.logdir, exist_ok=True)
      experiments.write_trial_record(trial, config, command)
    errors = {}
    with progress.bar(
        f'{experiment.name}: steps of {len(trials)} trials',
        total=sum(config.total_steps for _, config in named.values()),
        enabled=progress_bar, stdout_above=True) as bar:
      unfinished = [name for name, (_, config) in named.items()
                    if not _finished(config)]
      finished = len(trials) - len(unfinished)
      reporter = Reporter(named, root, bar, finished)
      if resumed:
        print(f'Resuming the sweep in {root}: {finished} of {len(trials)} '
              'trials finished earlier.', flush=True)
      specs = [dict(name=name, train_config=named[name][1].to_dict(),
                    command=list(command)) for name in unfinished]
      if specs:
        errors = run(experiment, specs, root, reporter,
                     settings.cpus_per_trial, max_concurrent, address)
  summary, rows = experiments.write_summary(trials, root, settings, errors)
  figure = experiments.plot_experiment(
      experiment, trials, root, os.path.join(root, f'{experiment.name}.png'))
  print(experiments.summary_table(rows))
  print(f'Summary: {summary}\nFigure: {figure}', flush=True)
  return rows
