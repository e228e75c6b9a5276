"""What the binaries in agents/ share.

- Task keyword arguments: parsed from JSON and checked against the task.
- Checkpoints: one zip per checkpoint, `checkpoints/ckpt_<step>.zip`, that
  `agents.ppo.PPO.load` reads as it is (policy, value function and
  optimizer state; `stable_baselines3.PPO.load` reads it too, for
  prediction), plus one extra entry, `dexdlo_training_state.pkl`, with
  what SB3 does not save: the step counter, the training configuration, RNG
  states (python, numpy, torch, action space, every environment's composer
  random state) and the tasks' curriculum states. A checkpoint is written to
  `<name>.tmp`, flushed to disk and renamed (`os.replace`, atomic on POSIX),
  so a kill at any moment leaves every earlier checkpoint intact.
- Episodes: `run_episodes` runs a policy on a `DexDLOEnv`.
- Policies to run: `load_policy` (a checkpoint or `pretrained:<task>`) and
  `policy_env`, the environment its evaluation runs on.
- Vector environments: `make_vec_env`, with SubprocVecEnv workers pinned one
  per core.
- The metrics CSV and its columns.
"""

import csv
import functools
import glob
import io
import json
import math
import os
import pickle
import re
import subprocess
import sys
import time
import typing
import zipfile

import numpy as np

from dexdlo_suite import gym_env
from dexdlo_suite import suite
from dexdlo_suite.tasks import base as tasks_base

CONTROL_TIMESTEP = tasks_base.CONTROL_TIMESTEP  # s per control step.
CHECKPOINT_DIR = 'checkpoints'
TRAINING_STATE_ENTRY = 'dexdlo_training_state.pkl'
CHECKPOINT_FORMAT = 1
METRICS_CSV = 'metrics.csv'
CONFIG_JSON = 'config.json'
CURVES_PNG = 'curves.png'
_CHECKPOINT_RE = re.compile(r'^ckpt_(\d+)\.zip$')
# The training settings a resumed run must share with its checkpoint.
RESUME_KEYS = ('task', 'task_kwargs', 'n_envs', 'max_episode_steps',
               'ppo_kwargs', 'seed')

# One row per evaluation; NaN where a value is not available (no training
# episode ended since the last row, evaluation off, no success, no
# curriculum).
METRICS_COLUMNS = (
    'step',  # environment steps so far (all envs).
    'train_episodes',  # training episodes ended since the previous row.
    'train_mean_reward',  # their mean return.
    'train_success_rate',
    'train_mean_length',  # control steps.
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


class UsageError(Exception):
  """A bad flag value, path or checkpoint; the binaries print it as one line
  and exit non-zero (`agents.run_main`)."""


# --- Task keyword arguments. ---


def parse_task_kwargs(text):
  """Parses `--task_kwargs`, a JSON object."""
  try:
    value = json.loads(text) if text else {}
  except json.JSONDecodeError as error:
    raise UsageError(
        f'--task_kwargs must be a JSON object such as '
        f'\'{{"initial_successes": 0}}\'; could not parse {text!r}: '
        f'{error}.') from None
  if not isinstance(value, dict):
    raise UsageError(f'--task_kwargs must be a JSON object, got {text!r}.')
  return value


def check_task(task, task_kwargs):
  """Builds the task once so that bad kwargs fail here, clearly."""
  try:
    suite.load('dexdlo', task, task_kwargs=task_kwargs).close()
  except TypeError as error:
    raise UsageError(
        f'Task {task!r} does not accept the task kwargs {task_kwargs}: '
        f'{error}.') from None
  except ValueError as error:
    raise UsageError(f'Invalid task kwargs {task_kwargs} for task '
                     f'{task!r}: {error}') from None


def make_env(task, task_kwargs=None, max_episode_steps=None):
  """The training/evaluation environment (module-level: picklable)."""
  return gym_env.make_env(task, task_kwargs=task_kwargs,
                          max_episode_steps=max_episode_steps)


def env_factory(task, task_kwargs=None, max_episode_steps=None):
  return functools.partial(make_env, task, task_kwargs, max_episode_steps)


# --- Vector environments. ---


def _pinned(env_fn, cpu):
  """In a SubprocVecEnv worker: pins the process to `cpu`, then builds."""
  os.sched_setaffinity(0, {cpu})
  return env_fn()


def worker_cpus(n_envs):
  """The core each of `n_envs` workers runs on: worker i on the i-th core
  (mod their number) of those this process may use (`sched_getaffinity`)."""
  cpus = sorted(os.sched_getaffinity(0))
  return [cpus[i % len(cpus)] for i in range(n_envs)]


def pinned_subproc_vec_env():
  """SB3's SubprocVecEnv with worker i pinned to core `worker_cpus(n)[i]`
  (a subclass; nothing else differs). Unpinned, the scheduler moves the
  workers between cores, each move leaving the physics' data in the other
  core's cache: on the 2-core build machine, 2 pinned workers gave 1.64-1.85x
  the throughput of 1 where unpinned ones gave 1.50-1.65x (BUILD_NOTES.md,
  "SubprocVecEnv")."""
  from stable_baselines3.common import vec_env  # pylint: disable=g-import-not-at-top

  class PinnedSubprocVecEnv(vec_env.SubprocVecEnv):

    def __init__(self, env_fns, start_method=None):
      cpus = worker_cpus(len(env_fns))
      super().__init__([functools.partial(_pinned, fn, cpu)
                        for fn, cpu in zip(env_fns, cpus)], start_method)

  return PinnedSubprocVecEnv


def make_vec_env(factory, n_envs, seed, pin_workers=True):
  """`n_envs` Monitor-wrapped environments from `factory`, seeded from
  `seed` as SB3's `make_vec_env` seeds them: a DummyVecEnv for one, else a
  SubprocVecEnv, its workers pinned one per core (`pinned_subproc_vec_env`)
  unless `pin_workers` is False."""
  # pylint: disable=g-import-not-at-top
  from stable_baselines3.common import env_util
  from stable_baselines3.common import vec_env
  # pylint: enable=g-import-not-at-top
  if n_envs == 1:
    cls = vec_env.DummyVecEnv
  else:
    cls = pinned_subproc_vec_env() if pin_workers else vec_env.SubprocVecEnv
  return env_util.make_vec_env(factory, n_envs=n_envs, seed=seed,
                               vec_env_cls=cls)


# --- Episodes. ---


def run_episodes(env, predict, episodes, seed=None, on_episode=None):
  """Runs `episodes` episodes of `predict` on a `DexDLOEnv`.

  Args:
    env: a `gym_env.DexDLOEnv`.
    predict: maps a (stacked) observation to a normalized action.
    episodes: number of episodes.
    seed: seeds the first reset (None: continue the env's random state).
    on_episode: if given, called with each episode's dict when it ends.

  Returns:
    A list of dicts, one per episode: reward, length (control steps),
    success, failure, failure_reason, truncated, time_to_success_s (None
    unless success), and the true distance of X to G at the start and the
    end, with their difference, distance_moved_m (m; positive: toward G).
  """
  results = []
  for index in range(episodes):
    observation, info = env.reset(seed=seed if index == 0 else None)
    start_distance = info['goal_distance']
    total, length = 0.0, 0
    while True:
      observation, reward, terminated, truncated, info = env.step(
          predict(observation))
      total += reward
      length += 1
      if terminated or truncated:
        break
    success = bool(info['is_success'])
    results.append(dict(
        reward=total, length=length, success=success,
        failure=bool(info['is_failure']),
        failure_reason=info['failure_reason'], truncated=bool(truncated),
        time_to_success_s=length * CONTROL_TIMESTEP if success else None,
        start_distance_m=start_distance, end_distance_m=info['goal_distance'],
        distance_moved_m=start_distance - info['goal_distance']))
    if on_episode is not None:
      on_episode(results[-1])
  return results


def summarize_episodes(results):
  """Success rate, mean/std reward, mean length, mean time to success,
  mean distance X moved toward G (all episodes, and the successful ones)."""
  nan = float('nan')
  if not results:
    return dict(episodes=0, success_rate=nan, mean_reward=nan,
                std_reward=nan, mean_length=nan, mean_time_to_success_s=nan,
                mean_distance_moved_m=nan,
                mean_distance_moved_in_success_m=nan)
  rewards = np.array([r['reward'] for r in results])
  times = [r['time_to_success_s'] for r in results if r['success']]
  return dict(
      episodes=len(results),
      success_rate=float(np.mean([r['success'] for r in results])),
      mean_reward=float(rewards.mean()),
      std_reward=float(rewards.std()),
      mean_length=float(np.mean([r['length'] for r in results])),
      mean_time_to_success_s=float(np.mean(times)) if times else nan,
      mean_distance_moved_m=float(np.mean(
          [r['distance_moved_m'] for r in results])),
      mean_distance_moved_in_success_m=float(np.mean(
          [r['distance_moved_m'] for r in results if r['success']]))
      if times else nan)


# --- Checkpoints. ---


def checkpoint_dir(logdir):
  return os.path.join(logdir, CHECKPOINT_DIR)


def checkpoint_path(logdir, step):
  return os.path.join(checkpoint_dir(logdir), f'ckpt_{step:010d}.zip')


def list_checkpoints(logdir):
  """[(step, path)] of complete checkpoints, oldest first."""
  found = []
  for path in glob.glob(os.path.join(checkpoint_dir(logdir), 'ckpt_*.zip')):
    match = _CHECKPOINT_RE.match(os.path.basename(path))
    if match:
      found.append((int(match.group(1)), path))
  return sorted(found)


def resolve_checkpoint(path):
  """A checkpoint file, or the newest checkpoint of a log directory."""
  if os.path.isfile(path):
    return path
  if os.path.isdir(path):
    found = list_checkpoints(path) or (
        list_checkpoints(os.path.dirname(path.rstrip('/')))
        if os.path.basename(path.rstrip('/')) == CHECKPOINT_DIR else [])
    if found:
      return found[-1][1]
    raise UsageError(f'No checkpoint in {path!r} (looked for '
                     f'{os.path.join(path, CHECKPOINT_DIR, "ckpt_*.zip")}).')
  raise UsageError(f'--checkpoint {path!r} is neither a checkpoint file nor '
                   f'a log directory.')


def save_checkpoint(model, training_state, logdir, step, keep=None):
  """Writes `ckpt_<step>.zip` atomically; keeps the newest `keep`."""
  os.makedirs(checkpoint_dir(logdir), exist_ok=True)
  buffer = io.BytesIO()
  model.save(buffer)
  with zipfile.ZipFile(buffer, 'a') as archive:
    archive.writestr(TRAINING_STATE_ENTRY, pickle.dumps(training_state))
  final = checkpoint_path(logdir, step)
  temporary = final + '.tmp'
  with open(temporary, 'wb') as file:
    file.write(buffer.getvalue())
    file.flush()
    os.fsync(file.fileno())
  os.replace(temporary, final)
  _fsync_dir(checkpoint_dir(logdir))
  if keep is not None:
    for _, old in list_checkpoints(logdir)[:-keep]:
      os.remove(old)
  return final


def load_training_state(path):
  """The training state stored in a checkpoint zip; a UsageError naming
  `path` if it is not one (not a zip, no state entry, corrupt)."""
  try:
    with zipfile.ZipFile(path) as archive:
      payload = archive.read(TRAINING_STATE_ENTRY)
    # Corrupt bytes can make unpickling raise almost any exception.
    state = pickle.loads(payload)
  except OSError:
    raise  # Unreadable: the binaries report the path and the reason.
  except Exception as error:  # pylint: disable=broad-except
    raise UsageError(f'{path!r} is not a dexdlo training checkpoint '
                     f'({type(error).__name__}: {error}).') from error
  if not isinstance(state, dict) or state.get('format') != CHECKPOINT_FORMAT:
    found = state.get('format') if isinstance(state, dict) else None
    raise UsageError(f'{path!r} has checkpoint format {found}; this code '
                     f'reads {CHECKPOINT_FORMAT}.')
  return state


def finished_step(config):
  """The step of the newest checkpoint in `config['logdir']` (a training
  configuration, as agents.train builds it) when that run has the same
  `RESUME_KEYS` settings and is at or past `config['total_steps']`, so
  that resuming it would train nothing; else None."""
  checkpoints = list_checkpoints(config['logdir'])
  if not checkpoints or checkpoints[-1][0] < config['total_steps']:
    return None
  saved = load_training_state(checkpoints[-1][1])['config']
  if any(saved.get(key) != config[key] for key in RESUME_KEYS):
    return None
  return checkpoints[-1][0]


def load_ppo(path, **kwargs):
  """`agents.ppo.PPO.load(path, **kwargs)`; a UsageError naming `path` if
  the file is not a PPO model that SB3 can read (its errors for a corrupt
  file range from ValueError and KeyError to torch's RuntimeError)."""
  from . import ppo  # pylint: disable=g-import-not-at-top
  try:
    return ppo.PPO.load(path, **kwargs)
  except OSError:
    raise
  except (ValueError, KeyError, RuntimeError, EOFError,
          pickle.UnpicklingError, zipfile.BadZipFile) as error:
    raise UsageError(f'{path!r} is not a PPO checkpoint that '
                     f'Stable-Baselines3 can read ({type(error).__name__}: '
                     f'{error}).') from error


def make_output_dir(path, flag):
  """Creates the directory `path` (and its parents), where `flag` writes,
  or raises a UsageError saying why it cannot."""
  try:
    os.makedirs(path, exist_ok=True)
  except OSError as error:
    blocker = next((p for p in _ancestors(path)
                    if os.path.exists(p) and not os.path.isdir(p)), None)
    if blocker == os.path.abspath(path):
      why = 'a file of that name exists'
    elif blocker:
      why = f'{blocker!r} is a file, not a directory'
    else:
      why = error.strerror or str(error)
    raise UsageError(f'{flag}: cannot create the directory {path!r}: '
                     f'{why}.') from error
  if not os.access(path, os.W_OK):
    raise UsageError(f'{flag}: the directory {path!r} is not writable.')


def _ancestors(path):
  """`path` and the folders above it, nearest first."""
  path = os.path.abspath(path)
  while True:
    yield path
    parent = os.path.dirname(path)
    if parent == path:
      return
    path = parent


def remove_temporary_checkpoints(logdir):
  for path in glob.glob(os.path.join(checkpoint_dir(logdir), '*.tmp')):
    os.remove(path)


def _fsync_dir(path):
  try:
    descriptor = os.open(path, os.O_RDONLY)
  except OSError:
    return
  try:
    os.fsync(descriptor)
  finally:
    os.close(descriptor)


# --- Metrics CSV. ---


INVOCATIONS_JSONL = 'invocations.jsonl'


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
  new = not os.path.exists(path)
  with open(path, 'a', newline='') as file:
    writer = csv.DictWriter(file, fieldnames=METRICS_COLUMNS)
    if new:
      writer.writeheader()
    writer.writerow({k: row.get(k, math.nan) for k in METRICS_COLUMNS})
    file.flush()
    os.fsync(file.fileno())


def policy_from_checkpoint(path, dm_env):
  """A `TimeStep -> joint targets` callable running a PPO checkpoint on a
  DexDLO composer environment (deterministic actions, the adapter's frame
  stack and action scaling). `path`: a checkpoint file or a log directory."""
  model = load_ppo(resolve_checkpoint(path), device='cpu')
  return gym_env.DmEnvPolicy(
      dm_env, lambda o: model.predict(o, deterministic=True)[0])


# --- Policies to run (agents.evaluate, agents.tsne). ---


def _evaluation_task_kwargs(config, initial_successes):
  """The training kwargs, with `initial_successes` when one is asked for."""
  kwargs = dict(config['task_kwargs'])
  if initial_successes is None:
    return kwargs, None
  return dict(kwargs, initial_successes=initial_successes), initial_successes


class Policy(typing.NamedTuple):
  """A policy to run (`load_policy`): `predict` maps a stacked observation
  to a normalized action; `config` is its training configuration (task,
  task_kwargs, max_episode_steps); `curriculum_state` the level its run
  reached; `source` the checkpoint path or `pretrained:<task>`."""
  predict: typing.Callable
  config: dict
  curriculum_state: typing.Any
  source: str
  step: int


def load_checkpoint_policy(path):
  """A checkpoint zip's deterministic policy (its mean action)."""
  # pylint: disable=g-import-not-at-top
  from . import ppo
  import torch
  # pylint: enable=g-import-not-at-top
  torch.set_num_threads(ppo.rollout_threads(None, n_envs=1))
  state = load_training_state(path)
  model = load_ppo(path, device='cpu')
  return Policy(lambda o: model.predict(o, deterministic=True)[0],
                state['config'], state['rng']['curricula'][0], path,
                state['step'])


def load_pretrained_policy(name):
  """A shipped policy, `pretrained:<task>` (agents.pretrained)."""
  from . import pretrained  # pylint: disable=g-import-not-at-top
  policy = pretrained.load(name)
  config = policy.metadata
  return Policy(policy, config, config['curriculum_state'],
                pretrained.PREFIX + policy.task, config['step'])


def load_policy(name):
  """`pretrained:<task>`, a checkpoint zip or a training log directory (its
  newest checkpoint), as `Policy`."""
  from . import pretrained  # pylint: disable=g-import-not-at-top
  if name.startswith(pretrained.PREFIX):
    return load_pretrained_policy(name)
  return load_checkpoint_policy(resolve_checkpoint(name))


def policy_env(config, curriculum_state, initial_successes=None,
               max_episode_steps=None):
  """The environment a policy of the training `config` is evaluated on:
  its task with its training kwargs, at `initial_successes` when given,
  else at `curriculum_state`; its episode limit unless `max_episode_steps`
  overrides it. Returns (env, task_kwargs, initial_successes used,
  episode limit)."""
  task_kwargs, used_successes = _evaluation_task_kwargs(config,
                                                        initial_successes)
  limit = max_episode_steps or config['max_episode_steps']
  env = make_env(config['task'], task_kwargs, limit)
  if used_successes is None:
    env.set_curriculum_state(curriculum_state)
  return env, task_kwargs, used_successes, limit
