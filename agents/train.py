r"""Trains a DexDLO policy with PPO as the paper did.

  python -m agents.train --task=grab_right --logdir=runs/grab_right/seed_0

Paper settings (Sec. "DexDLO Framework", "Experiment Setup"): Stable-Baselines3
PPO with its default hyperparameters except the MLP, 1024-512-128 ReLU units
for both the policy and the value function; 1e6 environment steps; one
environment; evaluation every 1e4 steps. Every deviation is a flag whose
default is the paper's setting (`--ppo_*`, `--n_envs`, `--max_episode_steps`).
The PPO is `agents.ppo.PPO`: SB3's, with the same settings and formulas,
computed faster (a rollout's critic values in one batch, fused Adam; see
agents/ppo.py and its equivalence tests in tests/test_ppo.py).

Evaluations and checkpoints happen between PPO iterations (every
`n_steps * n_envs` = 2048 steps by default), at the first iteration boundary
at or after each multiple of `--eval_every` / `--checkpoint_every`, so the
logged steps are 0, 10240, 20480, ... with the defaults.

Writes to --logdir: `metrics.csv` (one row per evaluation, columns in
agents/metrics.py), `tensorboard/` (the same scalars plus SB3's `train/*`
losses), `checkpoints/ckpt_<step>.zip` (atomic; `--resume` continues from the
newest), `config.json` and `curves.png`.
"""

import json
import os
import random
import sys
import time

from absl import app
from absl import flags

from dexdlo_suite import suite

from . import defaults
from . import normalization

_TASK = flags.DEFINE_enum('task', None, suite.TASK_NAMES, 'Task to train.')
_TOTAL_STEPS = flags.DEFINE_integer(
    'total_steps', defaults.TOTAL_STEPS,
    'Environment steps (all envs together); the '
    'paper: 1e6. Training stops at the first PPO iteration boundary at or '
    'after it.', lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of PPO (torch, numpy) and of '
                             'the environments (env i gets seed + i).')
_N_ENVS = flags.DEFINE_integer(
    'n_envs', 1, 'Parallel training environments (SubprocVecEnv when > 1); '
    'the paper: 1. Note: PPO collects n_steps per env per iteration.',
    lower_bound=1)
_LOGDIR = flags.DEFINE_string(
    'logdir', None, 'Output directory; default runs/<task>/seed_<seed>.')
_EVAL_EVERY = flags.DEFINE_integer(
    'eval_every', defaults.EVAL_EVERY,
    'Evaluate (and log a CSV row) every this many '
    'steps; the paper: 1e4.', lower_bound=1)
_EVAL_EPISODES = flags.DEFINE_integer(
    'eval_episodes', defaults.EVAL_EPISODES,
    'Deterministic evaluation episodes per evaluation '
    '(0: log training statistics only).', lower_bound=0)
_CHECKPOINT_EVERY = flags.DEFINE_integer(
    'checkpoint_every', defaults.CHECKPOINT_EVERY,
    'Write a checkpoint every this many steps '
    '(and at the end).', lower_bound=1)
_KEEP_CHECKPOINTS = flags.DEFINE_integer(
    'keep_checkpoints', 2, 'Keep this many newest checkpoints (each is ~55 MB '
    'with the paper network).', lower_bound=1)
_RESUME = flags.DEFINE_bool(
    'resume', False, 'Continue from the newest checkpoint in --logdir (starts '
    'fresh if there is none).')
_TASK_KWARGS = flags.DEFINE_string(
    'task_kwargs', '{}', 'Task keyword arguments as a JSON object, e.g. '
    '\'{"reward_ablations": ["no_disabled"]}\' (ablations) or '
    '\'{"initial_successes": 100}\' (curriculum start).')
_MAX_EPISODE_STEPS = flags.DEFINE_integer(
    'max_episode_steps', None, 'Deviation: truncate episodes after this many '
    'control steps, below the task\'s own limit (paper: 1500, pull 3000). '
    'For fast tests.', lower_bound=1)
_PPO_N_STEPS = flags.DEFINE_integer(
    'ppo_n_steps', None, 'Deviation: PPO n_steps (steps per env per '
    'iteration); default: SB3\'s 2048. Must be > 1.', lower_bound=2)
_PPO_BATCH_SIZE = flags.DEFINE_integer(
    'ppo_batch_size', None, 'Deviation: PPO minibatch size; default: SB3\'s '
    '64.', lower_bound=2)
_PPO_N_EPOCHS = flags.DEFINE_integer(
    'ppo_n_epochs', None, 'Deviation: PPO epochs per iteration; default: '
    'SB3\'s 10.', lower_bound=1)
_PPO_LEARNING_RATE = flags.DEFINE_float(
    'ppo_learning_rate', None, 'Deviation: PPO (Adam) learning rate; default: '
    'SB3\'s 3e-4.', lower_bound=1e-12)
_PPO_USE_SDE = flags.DEFINE_bool(
    'ppo_use_sde', False, 'Deviation: PPO with generalized state-dependent '
    'exploration (SB3 use_sde, noise resampled once per rollout) instead of '
    'independent Gaussian noise at every step; default: SB3\'s False.')
_NORMALIZE = flags.DEFINE_enum(
    'normalize', 'none', normalization.NORMALIZATIONS, 'Deviation: '
    'normalize the observation, or the observation and the reward, with '
    'SB3\'s VecNormalize (running statistics, saved in the checkpoints and '
    'used by agents.evaluate, agents.render and the shipped policies); '
    'default: the paper\'s raw observation and reward.')
_WARM_START = flags.DEFINE_bool(
    'warm_start', False, 'Deviation: start PPO from a hand gait instead of '
    'from scratch: clone the gait into the actor, then train the critic '
    'alone for --warm_start_critic_steps (agents/warm_start.py); default: '
    'the paper\'s start from scratch.')
_WARM_START_GAITS = flags.DEFINE_string(
    'warm_start_gaits', None, 'With --warm_start: an agents.gait_search '
    'JSON file holding a gait for --task (default: the shipped '
    'assets/gaits.json).')
_WARM_START_EPISODES = flags.DEFINE_integer(
    'warm_start_episodes', 30, 'With --warm_start: gait episodes at full '
    'randomization to clone.', lower_bound=1)
_WARM_START_EPOCHS = flags.DEFINE_integer(
    'warm_start_epochs', 40, 'With --warm_start: epochs of behaviour '
    'cloning over the demonstrations.', lower_bound=1)
_WARM_START_LOG_STD = flags.DEFINE_float(
    'warm_start_log_std', -2.0, 'With --warm_start: the cloned actor\'s '
    'log-std (SB3 starts at 0).')
_WARM_START_CRITIC_STEPS = flags.DEFINE_integer(
    'warm_start_critic_steps', 10240, 'With --warm_start: environment steps '
    'whose PPO updates train only the critic.', lower_bound=0)
_DEVICE = flags.DEFINE_string('device', 'auto', 'torch device (SB3 default: '
                              'auto).')
_PROGRESS_BAR = flags.DEFINE_bool('progress_bar', True,
                                  'Show a progress bar (tqdm + rich).')
_TORCH_THREADS = flags.DEFINE_integer(
    'torch_threads', None, 'torch CPU threads while collecting rollouts (0: '
    'one per core; default: one per core with --n_envs=1, where the other '
    'cores idle during batch-1 inference, else 1, so that SubprocVecEnv '
    'workers keep their cores). See --update_threads for the PPO update. An '
    'execution setting: the same PPO computation, summed in another order, '
    'so runs with different counts are not bit for bit the same (their '
    'actions differ at float rounding, then their episodes drift apart).',
    lower_bound=0)
_UPDATE_THREADS = flags.DEFINE_integer(
    'update_threads', 0, 'torch CPU threads during the PPO update only (0: '
    'one per core). The environments are idle during the update, so it can '
    'use every core: on the 2-core build machine 2 threads made the update '
    '1.55x faster than 1 (but 6x slower while another job held a core; then '
    'pass 1). An execution setting, as --torch_threads: the same '
    'computation, not bit for bit.',
    lower_bound=0)
_PIN_WORKERS = flags.DEFINE_bool(
    'pin_workers', True, 'With --n_envs > 1: pin SubprocVecEnv worker i to '
    'the i-th core (mod the core count); unpinned workers move between cores '
    'and lose their caches. An execution setting: the environments are the '
    'same.')
_PLOT = flags.DEFINE_bool('plot', True, 'Write curves.png at the end.')

EVAL_SEED_OFFSET = 10_000  # the evaluation env's seed is seed + this.
WARM_START_JSON = 'warm_start.json'  # what the demonstrations and cloning gave.


def ppo_kwargs_from_flags():
  """Only the deviations from SB3's defaults that were asked for."""
  kwargs = {}
  if _PPO_N_STEPS.value is not None:
    kwargs['n_steps'] = _PPO_N_STEPS.value
  if _PPO_BATCH_SIZE.value is not None:
    kwargs['batch_size'] = _PPO_BATCH_SIZE.value
  if _PPO_N_EPOCHS.value is not None:
    kwargs['n_epochs'] = _PPO_N_EPOCHS.value
  if _PPO_LEARNING_RATE.value is not None:
    kwargs['learning_rate'] = _PPO_LEARNING_RATE.value
  if _PPO_USE_SDE.value:
    kwargs['use_sde'] = True
  return kwargs


class Trainer:
  """Owns the model, the envs, the logs and the checkpoint state.

  `config` is what `_config_from_flags` builds from this binary's flags;
  `command` is the command line recorded in invocations.jsonl (default:
  this process's; agents.sweep passes the sweep's)."""

  def __init__(self, config, command=None):
    # Heavy imports here, so `--help` and flag errors are fast.
    # pylint: disable=g-import-not-at-top
    import numpy as np
    from stable_baselines3.common import logger as sb3_logger
    import torch
    from torch.utils import tensorboard
    from . import checkpoints
    from . import common
    from . import episodes
    from . import metrics
    from . import ppo
    from . import vec_envs
    # pylint: enable=g-import-not-at-top
    self._np, self._torch, self._common, self._ppo = np, torch, common, ppo
    self._checkpoints, self._episodes = checkpoints, episodes
    self._metrics = metrics
    torch.set_num_threads(
        ppo.rollout_threads(config['torch_threads'], config['n_envs']))
    self.config = config
    self.logdir = config['logdir']
    common.make_output_dir(self.logdir, '--logdir')
    checkpoints.remove_temporary_checkpoints(self.logdir)
    self.metrics_path = os.path.join(self.logdir, metrics.METRICS_CSV)

    factory = vec_envs.env_factory(config['task'], config['task_kwargs'],
                                   config['max_episode_steps'])
    self.env = normalization.wrap(
        vec_envs.make_vec_env(factory, config['n_envs'], config['seed'],
                              pin_workers=config.get('pin_workers', True)),
        config.get('normalize', 'none'),
        config['ppo_kwargs'].get('gamma', ppo.SB3_GAMMA))
    self.eval_env = factory()
    self.eval_seed = config['seed'] + EVAL_SEED_OFFSET
    self.eval_env_seeded = False

    found = checkpoints.list_checkpoints(self.logdir)
    self.state = None
    purge_step = None
    if found and not config['resume']:
      raise common.UsageError(
          f'{self.logdir!r} already has checkpoints (newest: '
          f'{found[-1][1]}); pass --resume to continue it or choose '
          f'another --logdir.')
    if found:
      self._resume(found[-1][1])
    else:
      if config['resume']:
        print(f'No checkpoint in {self.logdir}; starting a new run.')
      if os.path.exists(self.metrics_path):
        os.remove(self.metrics_path)
      self.model = ppo.make_ppo(self.env, seed=config['seed'],
                                device=config['device'],
                                **config['ppo_kwargs'])
      if config.get('warm_start'):
        from . import warm_start  # pylint: disable=g-import-not-at-top
        result = warm_start.warm_start(self.model, config)
        with open(os.path.join(self.logdir, WARM_START_JSON), 'w') as file:
          json.dump(result, file, indent=2)
      self.last_row_step = None
      self.last_checkpoint_step = 0
      self.wall_seconds = 0.0
    if self.state is not None:
      # TensorBoard drops events at or after this step from the killed run.
      purge_step = self.state['step'] + 1
    with open(os.path.join(self.logdir, metrics.CONFIG_JSON), 'w') as file:
      json.dump({k: v for k, v in config.items()}, file, indent=2,
                sort_keys=True)
    metrics.record_invocation(self.logdir, 0 if self.state is None
                              else self.state['step'], command=command)
    self.model.set_logger(sb3_logger.Logger(folder=None, output_formats=[]))
    self.writer = tensorboard.SummaryWriter(
        os.path.join(self.logdir, 'tensorboard'), purge_step=purge_step)

  # --- Resume. ---

  def _resume(self, path):
    common, checkpoints = self._common, self._checkpoints
    state = checkpoints.load_training_state(path)
    saved = state['config']
    different = [f'{k}: checkpoint {checkpoints.setting(saved, k)!r}, '
                 f'flags {checkpoints.setting(self.config, k)!r}'
                 for k in checkpoints.RESUME_KEYS
                 if checkpoints.setting(saved, k)
                 != checkpoints.setting(self.config, k)]
    if different:
      raise common.UsageError(
          f'--resume: the flags differ from the checkpoint {path}: '
          + '; '.join(different) + '.')
    self.model = checkpoints.load_ppo(
        path, env=self.env, device=self.config['device'])
    if self.model.num_timesteps != state['step']:
      raise common.UsageError(
          f'{path}: SB3 step counter {self.model.num_timesteps} != '
          f'{state["step"]}.')
    self._restore_rng(state['rng'])
    normalization.restore(self.env, state.get('normalization'))
    self.state = state
    self.last_row_step = state['last_row_step']
    self.last_checkpoint_step = state['step']
    self.wall_seconds = state['wall_seconds']
    self._metrics.truncate_metrics(self.metrics_path, state['step'])
    print(f'Resuming {self.logdir} from step {state["step"]} ({path}).')

  def _rng_state(self):
    torch, np = self._torch, self._np
    return dict(
        python=random.getstate(), numpy=np.random.get_state(),
        torch=torch.get_rng_state(),
        action_space=self.model.action_space.np_random.bit_generator.state,
        envs=self.env.env_method('get_rng_state'),
        eval_env=self.eval_env.get_rng_state(),
        eval_env_seeded=self.eval_env_seeded,
        curricula=self.env.env_method('get_curriculum_state'),
        eval_curriculum=self.eval_env.get_curriculum_state())

  def _restore_rng(self, rng):
    random.setstate(rng['python'])
    self._np.random.set_state(rng['numpy'])
    self._torch.set_rng_state(rng['torch'])
    self.model.action_space.np_random.bit_generator.state = (
        rng['action_space'])
    # PPO.load seeded the envs' next reset; the saved states replace that.
    normalization.inner(self.env)._reset_seeds()  # pylint: disable=protected-access
    for index, env_state in enumerate(rng['envs']):
      self.env.env_method('set_rng_state', env_state, indices=[index])
    for index, curriculum in enumerate(rng['curricula']):
      self.env.env_method('set_curriculum_state', curriculum,
                          indices=[index])
    self.eval_env.set_rng_state(rng['eval_env'])
    self.eval_env.set_curriculum_state(rng['eval_curriculum'])
    self.eval_env_seeded = rng['eval_env_seeded']

  # --- Logging, evaluation, checkpoints. ---

  def evaluate(self):
    """Deterministic episodes of the current policy; the eval env starts
    each evaluation at the training env 0's curriculum level."""
    self.eval_env.set_curriculum_state(
        self.env.env_method('get_curriculum_state', indices=[0])[0])
    normalize = normalization.normalizer(normalization.state(self.env))
    predict = lambda o: self.model.predict(normalize(o),
                                           deterministic=True)[0]
    results = self._episodes.run_episodes(
        self.eval_env, predict, self.config['eval_episodes'],
        seed=None if self.eval_env_seeded else self.eval_seed)
    self.eval_env_seeded = True
    return self._episodes.summarize_episodes(results)

  def log_row(self, step, episodes, timing):
    np = self._np
    start = time.time()
    summary = (self.evaluate() if self.config['eval_episodes'] > 0
               else self._episodes.summarize_episodes([]))
    timing['eval'] += time.time() - start
    counts = [c for c in self.env.env_method('get_curriculum_success_count')
              if c is not None]
    nan = float('nan')
    busy = timing['rollout'] + timing['update']
    row = dict(
        step=step,
        train_episodes=len(episodes),
        train_mean_reward=(np.mean([e['r'] for e in episodes])
                           if episodes else nan),
        train_success_rate=(np.mean([e['success'] for e in episodes])
                            if episodes else nan),
        train_mean_length=(np.mean([e['l'] for e in episodes])
                           if episodes else nan),
        train_controlled_share=(timing['controlled'] / timing['steps']
                                if timing['steps'] else nan),
        train_disabled_share=(timing['disabled'] / timing['steps']
                              if timing['steps'] else nan),
        train_mean_distance_moved_m=(
            np.mean([e['moved'] for e in episodes]) if episodes else nan),
        eval_episodes=summary['episodes'],
        eval_success_rate=summary['success_rate'],
        eval_mean_reward=summary['mean_reward'],
        eval_mean_length=summary['mean_length'],
        eval_mean_time_to_success_s=summary['mean_time_to_success_s'],
        curriculum_successes=float(np.mean(counts)) if counts else nan,
        steps_per_second=(timing['steps'] / busy if busy > 0 else nan),
        rollout_seconds=timing['rollout'],
        update_seconds=timing['update'],
        eval_seconds=timing['eval'],
        wall_seconds=self.wall_seconds)
    self._metrics.append_metrics(self.metrics_path, row)
    for key, value in row.items():
      if key != 'step' and np.isfinite(value):
        self.writer.add_scalar(f'dexdlo/{key}', value, step)
    self.writer.flush()
    self.last_row_step = step
    print(f'step {step}: eval success {row["eval_success_rate"]:.2f}, '
          f'eval reward {row["eval_mean_reward"]:.1f}, train reward '
          f'{row["train_mean_reward"]:.1f} over {len(episodes)} episodes, '
          f'{row["steps_per_second"]:.0f} steps/s', flush=True)
    return row

  def checkpoint(self, step):
    state = dict(format=self._checkpoints.CHECKPOINT_FORMAT, step=step,
                 config=self.config, last_row_step=self.last_row_step,
                 wall_seconds=self.wall_seconds, rng=self._rng_state(),
                 normalization=normalization.state(self.env))
    path = self._checkpoints.save_checkpoint(
        self.model, state, self.logdir, step,
        keep=self.config['keep_checkpoints'])
    self.last_checkpoint_step = step
    return path

  def train(self):
    remaining = self.config['total_steps'] - self.model.num_timesteps
    if remaining <= 0:
      print(f'{self.logdir} is already at step {self.model.num_timesteps} '
            f'>= --total_steps={self.config["total_steps"]}.')
    else:
      self.model.learn(
          total_timesteps=remaining, reset_num_timesteps=False,
          callback=_callback(self), progress_bar=self.config['progress_bar'])
    self.writer.close()
    self.env.close()
    self.eval_env.close()
    if self.config['plot']:
      from . import curves  # pylint: disable=g-import-not-at-top
      output = os.path.join(self.logdir, self._metrics.CURVES_PNG)
      curves.plot_runs([self.logdir], output,
                       title=f'{self.config["task"]} (seed {self.config["seed"]})')
      print(f'Curves: {output}')


def _callback(trainer):
  """The SB3 callback that times, logs, evaluates and checkpoints."""
  from stable_baselines3.common import callbacks  # pylint: disable=g-import-not-at-top
  import torch  # pylint: disable=g-import-not-at-top

  class TrainingCallback(callbacks.BaseCallback):
    """Work between PPO iterations, when the policy has just been updated."""

    def _on_training_start(self):
      self._episodes = []
      self._timing = _new_timing()
      self._first_distance = [None] * trainer.config['n_envs']
      self._rollout_end = None
      self._rollout_start = None
      self._steps_at_rollout_start = self.num_timesteps

    def _set_threads(self, phase):
      """Rollouts run batch-1 inference beside the environment; updates run
      alone: each phase gets its own torch thread count."""
      ppo = trainer._ppo  # pylint: disable=protected-access
      config = trainer.config
      torch.set_num_threads(
          ppo.rollout_threads(config['torch_threads'], config['n_envs'])
          if phase == 'rollout'
          else ppo.update_threads(config.get('update_threads')))

    def _on_rollout_start(self):
      self._set_threads('rollout')
      now = time.time()
      if self._rollout_end is not None:
        self._timing['update'] += now - self._rollout_end
        trainer.wall_seconds += now - self._rollout_end
        for key, value in self.model.logger.name_to_value.items():
          if key.startswith('train/'):
            trainer.writer.add_scalar(key, value, self.num_timesteps)
      self._between_iterations(final=False)
      self._rollout_start = time.time()
      self._steps_at_rollout_start = self.num_timesteps

    def _on_step(self):
      timing, first = self._timing, self._first_distance
      for index, (done, info) in enumerate(zip(self.locals['dones'],
                                               self.locals['infos'])):
        timing['controlled'] += info['controlled']
        timing['disabled'] += info['disabled']
        if first[index] is None:
          first[index] = info['goal_distance']
        if done:
          if 'episode' in info:
            self._episodes.append(dict(
                r=info['episode']['r'], l=info['episode']['l'],
                success=bool(info.get('is_success')),
                moved=first[index] - info['goal_distance']))
          first[index] = None
      return True

    def _on_rollout_end(self):
      self._set_threads('update')
      settings = trainer.config.get('warm_start')
      if settings:
        from . import warm_start  # pylint: disable=g-import-not-at-top
        warm_start.freeze_actor(
            self.model.policy, self.num_timesteps <= settings['critic_steps'])
      self._rollout_end = time.time()
      self._timing['rollout'] += self._rollout_end - self._rollout_start
      trainer.wall_seconds += self._rollout_end - self._rollout_start
      self._timing['steps'] += self.num_timesteps - self._steps_at_rollout_start

    def _on_training_end(self):
      now = time.time()
      if self._rollout_end is not None:
        self._timing['update'] += now - self._rollout_end
        trainer.wall_seconds += now - self._rollout_end
      self._between_iterations(final=True)

    def _between_iterations(self, final):
      step = self.num_timesteps
      every = trainer.config['eval_every']
      last = trainer.last_row_step
      if last is None or (step // every > last // every) or (
          final and step > last):
        trainer.log_row(step, self._episodes, self._timing)
        self._episodes = []
        self._timing = _new_timing()
      every = trainer.config['checkpoint_every']
      last = trainer.last_checkpoint_step
      if step > last and (step // every > last // every or final):
        trainer.checkpoint(step)

  return TrainingCallback()


def _new_timing():
  """What the callback counts between two metrics rows: seconds by phase,
  training steps, and steps in the controlled and disabled states."""
  return dict(rollout=0.0, update=0.0, eval=0.0, steps=0, controlled=0,
              disabled=0)


def _config_from_flags():
  from . import common  # pylint: disable=g-import-not-at-top
  task_kwargs = common.parse_task_kwargs(_TASK_KWARGS.value)
  common.check_task(_TASK.value, task_kwargs)
  return dict(
      task=_TASK.value, task_kwargs=task_kwargs,
      total_steps=_TOTAL_STEPS.value, seed=_SEED.value,
      n_envs=_N_ENVS.value,
      logdir=_LOGDIR.value or os.path.join(
          'runs', _TASK.value, f'seed_{_SEED.value}'),
      eval_every=_EVAL_EVERY.value, eval_episodes=_EVAL_EPISODES.value,
      checkpoint_every=_CHECKPOINT_EVERY.value,
      keep_checkpoints=_KEEP_CHECKPOINTS.value, resume=_RESUME.value,
      max_episode_steps=_MAX_EPISODE_STEPS.value,
      ppo_kwargs=ppo_kwargs_from_flags(), normalize=_NORMALIZE.value,
      warm_start=_warm_start_from_flags(_TASK.value), device=_DEVICE.value,
      progress_bar=_PROGRESS_BAR.value, torch_threads=_TORCH_THREADS.value,
      update_threads=_UPDATE_THREADS.value, pin_workers=_PIN_WORKERS.value,
      plot=_PLOT.value)


def _warm_start_from_flags(task):
  """The warm start's settings, the gait itself among them (None: the
  paper's start from scratch)."""
  if not _WARM_START.value:
    return None
  # pylint: disable=g-import-not-at-top
  from . import common
  from . import gaits
  # pylint: enable=g-import-not-at-top
  try:
    gait = gaits.check_gait(task, _WARM_START_GAITS.value)
  except (OSError, ValueError) as error:
    flag = '--warm_start_gaits' if _WARM_START_GAITS.value else '--warm_start'
    raise common.UsageError(f'{flag}: {error}') from None
  return dict(gaits_file=_WARM_START_GAITS.value or 'shipped', gait=gait,
              episodes=_WARM_START_EPISODES.value,
              epochs=_WARM_START_EPOCHS.value,
              log_std=_WARM_START_LOG_STD.value,
              critic_steps=_WARM_START_CRITIC_STEPS.value)


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}; every option is '
                         'a --flag (see --help).')
  # pylint: disable=g-import-not-at-top
  from . import checkpoints
  from . import common
  # pylint: enable=g-import-not-at-top
  config = _config_from_flags()
  if (config['ppo_kwargs'].get('batch_size', 64)
      > config['ppo_kwargs'].get('n_steps', 2048) * config['n_envs']):
    raise common.UsageError(
        '--ppo_batch_size must be at most --ppo_n_steps * --n_envs.')
  _check_device(config['device'])
  trainer = Trainer(config)
  try:
    trainer.train()
  except KeyboardInterrupt:
    found = checkpoints.list_checkpoints(config['logdir'])
    sys.exit(f'Interrupted. Newest checkpoint: '
             f'{found[-1][1] if found else "none"}; continue with the same '
             f'flags and --resume.')


def _check_device(device):
  import torch  # pylint: disable=g-import-not-at-top
  from . import common  # pylint: disable=g-import-not-at-top
  try:
    torch.device(device if device != 'auto' else 'cpu')
  except RuntimeError as error:
    raise common.UsageError(f'--device={device!r} is not a torch device '
                            f'(e.g. auto, cpu, cuda): {error}') from None


def run():
  """The `dexdlo-train` console script (setup.py) and `python -m
  agents.train`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('task')
  run_main(main)


if __name__ == '__main__':
  run()
