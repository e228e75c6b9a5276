"""What agents.sweep runs on Ray Tune (imports Ray: the `sweep` extra).

- `run_trial`, the trainable: one trial is agents.train's `Trainer` in the
  Ray worker's own process, with the configuration agents.train builds
  from its flags (`experiments.train_config`), so a trial writes what a
  plain agents.train run writes and logs the same metrics. Each evaluation
  row goes to Tune as a result. The trial's output goes to its folder's
  train.log; a failure leaves the traceback in its error.txt.
- `run`: the Tuner. Ray Tune schedules the trials on the CPUs of the local
  machine or of a cluster (`--address`), one CPU each by default (one
  environment, as the paper), at most `--max_concurrent` at a time, and
  keeps each trial's state in `<logdir>/ray/<experiment>`. Run again, it
  restores that state (`Tuner.restore`): finished trials are not run
  again, interrupted and failed ones are run again, and each of those
  continues from the newest checkpoint in its folder (agents.train's
  `--resume`, which the trial always passes). A trial that Tune's state
  still shows as running although its folder holds the finished run
  (a kill within the seconds before Tune saved its state) returns at once.
- `Reporter`: a line on stdout per trial event (started or resumed,
  evaluated, finished, failed) and a bar of the steps of all trials.
"""

import contextlib
import fcntl
import logging
import os
import re
import socket
import sys
import time
import traceback

# Tune's own status tables and its tracebacks of failed trials are off (the
# Reporter's lines and the trials' error.txt replace them); values set in
# the environment are kept.
os.environ.setdefault('RAY_AIR_NEW_OUTPUT', '0')
os.environ.setdefault('TUNE_PRINT_ALL_TRIAL_ERRORS', '0')

# pylint: disable=g-import-not-at-top,wrong-import-position
import ray
from ray import tune

from . import checkpoints
from . import common
from . import experiments
from . import progress
# pylint: enable=g-import-not-at-top,wrong-import-position

# Restoring a sweep killed before Tune wrote a trial's first result warns
# that it has none; the trial's own folder has them.
logging.getLogger('ray.tune.analysis.experiment_analysis').setLevel(
    logging.ERROR)

LOCK_WAIT_S = 120  # how long a trial waits for its folder's lock.
_LOCK = '.lock'
_SWEEP_LOCK = '.sweep.lock'


# --- The trial, in a Ray worker. ---


def run_trial(tune_config):
  """Ray Tune's function trainable. `tune_config['trial']`: the trial's
  name, train_config (agents.train's configuration) and command (the
  sweep's command line)."""
  spec = tune_config['trial']
  config = spec['train_config']
  logdir = config['logdir']
  os.makedirs(logdir, exist_ok=True)
  with _locked(os.path.join(logdir, _LOCK), wait_s=LOCK_WAIT_S,
               busy=f'{logdir} is being trained by another process (a '
               'second sweep on the same --logdir?)'), _output_to(
                   os.path.join(logdir, experiments.TRIAL_LOG)):
    error_path = os.path.join(logdir, experiments.ERROR_TXT)
    if os.path.exists(error_path):
      os.remove(error_path)
    try:
      step = checkpoints.finished_step(config)
      if step is not None:
        print(f'{logdir} is already at step {step} >= --total_steps='
              f'{config["total_steps"]}; nothing to train.', flush=True)
        rows = experiments.trial_metrics(logdir)
        if rows:
          tune.report(_result(rows[-1]))
        return
      trainer = _reporting_trainer()(config, command=spec['command'])
      trainer.train()
    except BaseException:
      with open(error_path, 'w') as file:
        file.write(traceback.format_exc())
      raise


def _result(row):
  return {key: float(value) for key, value in row.items()}


def _reporting_trainer():
  """agents.train's Trainer, each of whose metrics rows is a Tune result.
  (Imported here: agents.train defines its flags at import, which must not
  meet agents.sweep's in the driver.)"""
  from . import train  # pylint: disable=g-import-not-at-top

  class ReportingTrainer(train.Trainer):

    def log_row(self, step, episodes, timing):
      row = super().log_row(step, episodes, timing)
      tune.report(_result(row))
      return row

  return ReportingTrainer


@contextlib.contextmanager
def _locked(path, wait_s, busy):
  """Holds an exclusive lock on `path` (flock; released when the process
  dies, SIGKILL included); waits up to `wait_s` s, then raises a UsageError
  saying `busy`."""
  with open(path, 'a') as file:
    deadline = time.monotonic() + wait_s
    while True:
      try:
        fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        break
      except BlockingIOError:
        if time.monotonic() >= deadline:
          raise common.UsageError(f'{busy}.') from None
        time.sleep(0.5)
    yield


@contextlib.contextmanager
def _output_to(path):
  """Sends this process's stdout and stderr (file descriptors 1 and 2:
  Python's prints, absl's logs and MuJoCo's warnings alike) to `path`,
  appended."""
  sys.stdout.flush()
  sys.stderr.flush()
  saved = os.dup(1), os.dup(2)
  with open(path, 'a') as log:
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
  try:
    yield
  finally:
    sys.stdout.flush()
    sys.stderr.flush()
    for descriptor, original in zip((1, 2), saved):
      os.dup2(original, descriptor)
      os.close(original)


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


class Reporter:
  """The sweep's output: one line per trial event, and the overall bar."""

  def __init__(self, trials, root, total_steps, bar):
    self._trials = {t.name: t for t in trials}
    self._root = root
    self._total_steps = total_steps
    self._bar = bar
    self._start = time.monotonic()
    self._trial_start = {}
    self._steps = {}
    self._finished = 0
    for trial in trials:
      rows = experiments.trial_metrics(trial.logdir(root))
      step = int(rows[-1]['step']) if rows else 0
      self._steps[trial.name] = min(step, total_steps)
      if rows and step >= total_steps and not experiments.trial_error(
          trial.logdir(root)):
        self._finished += 1
    self._update_bar()

  @property
  def finished_earlier(self):
    return self._finished

  def _update_bar(self):
    self._bar.update(sum(self._steps.values()))

  def _line(self, name, text):
    elapsed = time.monotonic() - self._start
    hours, rest = divmod(int(elapsed), 3600)
    print(f'[{hours}:{rest // 60:02d}:{rest % 60:02d}] {name}: {text}',
          flush=True)

  def started(self, name):
    self._trial_start[name] = time.monotonic()
    found = checkpoints.list_checkpoints(
        self._trials[name].logdir(self._root))
    self._line(name, f'resumed from step {found[-1][0]}' if found
               else 'started')

  def evaluated(self, name, result):
    if 'step' not in result:
      return
    step = int(result['step'])
    self._steps[name] = min(step, self._total_steps)
    self._update_bar()
    self._line(name, f'evaluated at step {step}: success '
               f'{_number(result["eval_success_rate"], 2)}, eval reward '
               f'{_number(result["eval_mean_reward"], 1)}, train reward '
               f'{_number(result["train_mean_reward"], 1)}')

  def finished(self, name):
    self._finished += 1
    row = experiments.summary_row(self._trials[name], self._root,
                                  self._total_steps)
    self._steps[name] = min(row['steps'], self._total_steps)
    self._update_bar()
    took = time.monotonic() - self._trial_start.get(name, self._start)
    self._line(name, f'finished at step {row["steps"]} in {_duration(took)}: '
               f'success {_number(row["final_eval_success_rate"], 2)} (best '
               f'{_number(row["best_eval_success_rate"], 2)}) '
               f'[{self._finished} of {len(self._trials)} trials finished]')

  def failed(self, name, error):
    logdir = self._trials[name].logdir(self._root)
    self._line(name, f'failed: {error} (traceback: '
               f'{os.path.join(logdir, experiments.ERROR_TXT)})')


_reporter = None  # The driver's Reporter while `run` runs.


class TrialEvents(tune.Callback):
  """Passes Tune's trial events to the driver's `Reporter`. Tune pickles
  its callbacks into the experiment and restores them with it, so this
  holds nothing: the Reporter of the command that runs is the one told."""

  def on_trial_start(self, iteration, trials, trial, **info):
    _reporter.started(_trial_name(trial))

  def on_trial_result(self, iteration, trials, trial, result, **info):
    _reporter.evaluated(_trial_name(trial), result)

  def on_trial_complete(self, iteration, trials, trial, **info):
    _reporter.finished(_trial_name(trial))

  def on_trial_error(self, iteration, trials, trial, **info):
    error = None
    if trial.error_file and os.path.exists(trial.error_file):
      with open(trial.error_file) as file:
        error = file.read()
    _reporter.failed(_trial_name(trial),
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


def run(experiment, trials, settings, root, command, max_concurrent=None,
        address=None, progress_bar=True):
  """Runs (or resumes) the sweep of `trials` in `root`; returns trial name
  -> error line of the trials that failed."""
  path = os.path.join(root, experiments.RAY_DIR, experiment.name)
  with _locked(os.path.join(root, _SWEEP_LOCK), wait_s=0,
               busy=f'Another agents.sweep is running on --logdir={root!r}'):
    specs = []
    for trial in trials:
      config = experiments.train_config(trial, root, settings)
      os.makedirs(config['logdir'], exist_ok=True)
      experiments.write_trial_record(trial, config, command)
      specs.append(dict(name=trial.name, train_config=config,
                        command=list(command)))
    _start_ray(address)
    try:
      trainable = tune.with_resources(run_trial,
                                      {'cpu': settings.cpus_per_trial})
      restoring = tune.Tuner.can_restore(path)
      if restoring:
        tuner = tune.Tuner.restore(path, trainable, resume_unfinished=True,
                                   resume_errored=True)
      else:
        tuner = tune.Tuner(
            trainable, param_space={'trial': tune.grid_search(specs)},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=max_concurrent, reuse_actors=False,
                trial_name_creator=_trial_name,
                trial_dirname_creator=_trial_dirname),
            run_config=tune.RunConfig(
                name=experiment.name,
                storage_path=os.path.join(root, experiments.RAY_DIR),
                verbose=0, callbacks=[TrialEvents()],
                failure_config=tune.FailureConfig(max_failures=0)))
      total = settings.total_steps * len(trials)
      with progress.bar(f'{experiment.name}: steps of {len(trials)} trials',
                        total=total, enabled=progress_bar,
                        stdout_above=True) as bar:
        global _reporter  # pylint: disable=global-statement
        _reporter = Reporter(trials, root, settings.total_steps, bar)
        if restoring:
          print(f'Resuming the sweep in {root}: {_reporter.finished_earlier} '
                f'of {len(trials)} trials finished earlier.', flush=True)
        try:
          results = tuner.fit()
        finally:
          _reporter = None
    finally:
      if not address:
        ray.shutdown()
  errors = {}
  for result in results:
    if result.error is not None:
      spec = result.config['trial']
      errors[spec['name']] = _record_error(spec, result.error)
  return errors
