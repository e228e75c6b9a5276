"""Training a DexDLO policy with PPO as the paper did (the library part of
`agents.train`; a sweep's trials run it too).

Paper settings (Sec. "DexDLO Framework", "Experiment Setup"): Stable-Baselines3
PPO with its default hyperparameters except the MLP, 1024-512-128 ReLU units
for both the policy and the value function; 1e6 environment steps; one
environment; evaluation every 1e4 steps. Every deviation is a field of
`configs.TrainConfig` whose default is the paper's setting. The PPO is
`agents.ppo.PPO`: SB3's, with the same settings and formulas, computed
faster (a rollout's critic values in one batch, fused Adam; see agents/ppo.py
and its equivalence tests in tests/test_ppo.py).

Evaluations and checkpoints happen between PPO iterations (every
`n_steps * n_envs` = 2048 steps by default), at the first iteration boundary
at or after each multiple of `eval_every` / `checkpoint_every`, so the
logged steps are 0, 10240, 20480, ... with the defaults.

Writes to the config's logdir: `metrics.csv` (one row per evaluation,
columns in agents/metrics.py), `tensorboard/` (the same scalars plus SB3's
`train/*` losses), `checkpoints/ckpt_<step>.zip` (atomic; `resume` continues
from the newest), `config.json` (`configs.save`), `invocations.jsonl`,
`curves.png` and, with a warm start, `warm_start.json`.
"""

import json
import os
import random
import time

import numpy as np
from stable_baselines3.common import callbacks
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common import utils as sb3_utils
import torch
from torch.utils import tensorboard

from . import checkpoints
from . import common
from . import configs
from . import curves
from . import episodes
from . import gaits
from . import metrics
from . import normalization
from . import ppo
from . import vec_envs
from . import warm_start

EVAL_SEED_OFFSET = 10_000  # the evaluation env's seed is seed + this.
WARM_START_JSON = 'warm_start.json'  # what the demonstrations and cloning gave.


def check(config):
  """A UsageError, naming the flag, for a config agents.train cannot train:
  a minibatch larger than a rollout, a device torch does not know, a warm
  start without a gait for the task. The task kwargs are `check_task`'s."""
  kwargs = config.ppo_kwargs
  if (kwargs.get('batch_size', ppo.SB3_BATCH_SIZE)
      > kwargs.get('n_steps', ppo.SB3_N_STEPS) * config.n_envs):
    raise common.UsageError(
        '--ppo_batch_size must be at most --ppo_n_steps * --n_envs.')
  try:
    torch.device(config.device if config.device != 'auto' else 'cpu')
  except RuntimeError as error:
    raise common.UsageError(f'--device={config.device!r} is not a torch '
                            f'device (e.g. auto, cpu, cuda): {error}') from None
  if config.ppo_noise_color is not None and config.ppo_use_sde:
    raise common.UsageError('--ppo_noise_color and --ppo_use_sde are two '
                            'kinds of exploration noise; pass one.')
  if config.ppo_target_kl_after_successes and config.ppo_target_kl is None:
    raise common.UsageError('--ppo_target_kl_after_successes needs the '
                            'bound it turns on, --ppo_target_kl.')
  if (config.ppo_learning_rate_after_successes
      and config.ppo_learning_rate is None):
    raise common.UsageError('--ppo_learning_rate_after_successes needs the '
                            'rate it turns to, --ppo_learning_rate.')
  if config.warm_start and config.start_from:
    raise common.UsageError('--warm_start and --start_from are two starts; '
                            'pass one.')
  if config.warm_start:
    warm_start_gait(config)


def check_task(config):
  """Builds the config's task once, so that bad task kwargs fail here."""
  common.check_task(config.task, config.task_kwargs)


def warm_start_gait(config):
  """The gait a warm start clones, or a UsageError naming the flag."""
  try:
    return gaits.check_gait(config.task, config.warm_start_gaits)
  except (OSError, ValueError) as error:
    flag = '--warm_start_gaits' if config.warm_start_gaits else '--warm_start'
    raise common.UsageError(f'{flag}: {error}') from None


def train(config, command=None, log=common.print_line, on_row=None):
  """Trains `config` (a `configs.TrainConfig`) to its total_steps; see
  `Trainer` for the arguments."""
  Trainer(config, command=command, log=log, on_row=on_row).train()


def interrupted_message(config):
  """What a run interrupted by the user says: where it can go on from."""
  found = checkpoints.list_checkpoints(config.logdir)
  return (f'Interrupted. Newest checkpoint: '
          f'{found[-1][1] if found else "none"}; continue with the same '
          f'flags and --resume.')


class Trainer:
  """Owns the model, the envs, the logs and the checkpoint state.

  `config`: a `configs.TrainConfig`; `command`: the command line recorded
  in invocations.jsonl (default: this process's; a sweep passes its own);
  `log`: where the run's lines go; `on_row`: called with each metrics row
  (a sweep reports them to Ray Tune)."""

  def __init__(self, config, command=None, log=common.print_line,
               on_row=None):
    torch.set_num_threads(
        ppo.rollout_threads(config.torch_threads, config.n_envs))
    self.config = config
    self.logdir = config.logdir
    self.log = log
    self.on_row = on_row
    common.make_output_dir(self.logdir, '--logdir')
    checkpoints.remove_temporary_checkpoints(self.logdir)
    self.metrics_path = os.path.join(self.logdir, metrics.METRICS_CSV)

    factory = vec_envs.env_factory(config.task, config.task_kwargs,
                                   config.max_episode_steps)
    self.env = normalization.wrap(
        vec_envs.make_vec_env(factory, config.n_envs, config.seed,
                              pin_workers=config.pin_workers),
        config.normalize, config.ppo_kwargs.get('gamma', ppo.SB3_GAMMA))
    self.eval_env = factory()
    self.eval_seed = config.seed + EVAL_SEED_OFFSET
    self.eval_env_seeded = False

    found = checkpoints.list_checkpoints(self.logdir)
    self.state = None
    self.warm_start_record = None
    purge_step = None
    if found and not config.resume:
      raise common.UsageError(
          f'{self.logdir!r} already has checkpoints (newest: '
          f'{found[-1][1]}); pass --resume to continue it or choose '
          f'another --logdir.')
    start_step = 0
    if found:
      self._resume(found[-1][1])
    else:
      if config.resume:
        log(f'No checkpoint in {self.logdir}; starting a new run.')
      if os.path.exists(self.metrics_path):
        os.remove(self.metrics_path)
      if config.start_from:
        self._start_from(config.start_from)
        start_step = self.model.num_timesteps
      else:
        self.model = ppo.make_ppo(self.env, seed=config.seed,
                                  device=config.device, **config.ppo_kwargs)
      if config.warm_start:
        self._warm_start()
      self.last_row_step = None
      self.last_checkpoint_step = start_step
      self.wall_seconds = 0.0
    if self.state is not None:
      # TensorBoard drops events at or after this step from the killed run.
      purge_step = self.state['step'] + 1
    configs.save(config, os.path.join(self.logdir, metrics.CONFIG_JSON))
    metrics.record_invocation(self.logdir, start_step if self.state is None
                              else self.state['step'], command=command)
    self.model.set_logger(sb3_logger.Logger(folder=None, output_formats=[]))
    self.writer = tensorboard.SummaryWriter(
        os.path.join(self.logdir, 'tensorboard'), purge_step=purge_step)

  def _warm_start(self):
    """Clones the gait into the actor; the gait and what the cloning gave
    go to warm_start.json and to every checkpoint."""
    gait = warm_start_gait(self.config)
    result = warm_start.warm_start(self.model, self.config, gait,
                                   log=self.log)
    self.warm_start_record = dict(gait=gait, **result)
    with open(os.path.join(self.logdir, WARM_START_JSON), 'w') as file:
      json.dump(self.warm_start_record, file, indent=2)

  # --- Resume. ---

  def _resume(self, path):
    state = checkpoints.load_training_state(path)
    different = [f'{name}: checkpoint {saved!r}, flags {current!r}'
                 for name, saved, current in configs.differences(
                     state['config'], self.config)]
    if different:
      raise common.UsageError(
          f'--resume: the flags differ from the checkpoint {path}: '
          + '; '.join(different) + '.')
    self.model = checkpoints.load_ppo(
        path, env=self.env, device=self.config.device)
    if self.model.num_timesteps != state['step']:
      raise common.UsageError(
          f'{path}: SB3 step counter {self.model.num_timesteps} != '
          f'{state["step"]}.')
    self._restore_rng(state['rng'])
    normalization.restore(self.env, state.get('normalization'))
    self.state = state
    self.warm_start_record = state.get('warm_start')
    self.last_row_step = state['last_row_step']
    self.last_checkpoint_step = state['step']
    self.wall_seconds = state['wall_seconds']
    metrics.truncate_metrics(self.metrics_path, state['step'])
    self.log(f'Resuming {self.logdir} from step {state["step"]} ({path}).')

  def _start_from(self, path):
    """The model, RNG states, curriculum and normalization of another
    run's checkpoint, with this run's PPO update settings; its first
    metrics row evaluates the checkpoint at its step."""
    path = checkpoints.resolve_checkpoint(path)
    state = checkpoints.load_training_state(path)
    saved, config = state['config'], self.config
    different = [f'{name}: checkpoint {old!r}, flags {new!r}'
                 for name, old, new in configs.differences(saved, config)
                 if name not in (*configs.UPDATE_SETTINGS, 'start_from',
                                 'warm_start')]
    if different:
      raise common.UsageError(
          f'--start_from: only the PPO update settings may differ from the '
          f'checkpoint {path} ({", ".join(configs.UPDATE_SETTINGS)}); '
          + '; '.join(different) + '.')
    updates = {configs.PPO_KWARGS[name]: getattr(config, name)
               for name in configs.UPDATE_SETTINGS
               if name in configs.PPO_KWARGS}
    # A setting left at None is SB3's default (ours for the noise color).
    updates = {key: ppo.sb3_default(key) if value is None else value
               for key, value in updates.items()}
    self.model = checkpoints.load_ppo(path, env=self.env,
                                      device=config.device, **updates)
    self._restore_rng(state['rng'])
    if saved.ppo_noise_color != config.ppo_noise_color and (
        self.model.policy.noise is not None):
      # Another color: a new sequence, not the checkpoint's.
      self.model.policy.noise = self.model.colored_noise(config.n_envs,
                                                         config.seed)
    normalization.restore(self.env, state.get('normalization'))
    self.log(f'Starting from {path} at step {state["step"]}.')

  def _rng_state(self):
    return dict(
        python=random.getstate(), numpy=np.random.get_state(),
        torch=torch.get_rng_state(),
        action_space=self.model.action_space.np_random.bit_generator.state,
        envs=self.env.env_method('get_rng_state'),
        eval_env=self.eval_env.get_rng_state(),
        eval_env_seeded=self.eval_env_seeded,
        curricula=self.env.env_method('get_curriculum_state'),
        eval_curriculum=self.eval_env.get_curriculum_state(),
        noise=(None if self.model.policy.noise is None
               else self.model.policy.noise.state()))

  def _restore_rng(self, rng):
    random.setstate(rng['python'])
    np.random.set_state(rng['numpy'])
    torch.set_rng_state(rng['torch'])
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
    if rng.get('noise') is not None and self.model.policy.noise is not None:
      self.model.policy.noise.set_state(rng['noise'])

  # --- Logging, evaluation, checkpoints. ---

  def evaluate(self):
    """Deterministic episodes of the current policy; the eval env starts
    each evaluation at the training env 0's curriculum level."""
    self.eval_env.set_curriculum_state(
        self.env.env_method('get_curriculum_state', indices=[0])[0])
    normalize = normalization.normalizer(normalization.state(self.env))
    predict = lambda o: self.model.predict(normalize(o),
                                           deterministic=True)[0]
    results = episodes.run_episodes(
        self.eval_env, predict, self.config.eval_episodes,
        seed=None if self.eval_env_seeded else self.eval_seed)
    self.eval_env_seeded = True
    return episodes.summarize_episodes(results)

  def log_row(self, step, ended, timing):
    """Evaluates, then writes the metrics row of `step` (CSV, TensorBoard,
    a line, `on_row`); `ended`: the training episodes since the last row."""
    start = time.time()
    summary = (self.evaluate() if self.config.eval_episodes > 0
               else episodes.summarize_episodes([]))
    timing['eval'] += time.time() - start
    nan = float('nan')
    busy = timing['rollout'] + timing['update']
    per_update = lambda key: (timing[key] / timing['updates']
                              if timing['updates'] else nan)
    row = dict(
        step=step,
        train_episodes=len(ended),
        train_mean_reward=(np.mean([e['r'] for e in ended])
                           if ended else nan),
        train_success_rate=(np.mean([e['success'] for e in ended])
                            if ended else nan),
        train_mean_length=(np.mean([e['l'] for e in ended])
                           if ended else nan),
        train_controlled_share=(timing['controlled'] / timing['steps']
                                if timing['steps'] else nan),
        train_disabled_share=(timing['disabled'] / timing['steps']
                              if timing['steps'] else nan),
        train_mean_distance_moved_m=(
            np.mean([e['moved'] for e in ended]) if ended else nan),
        ppo_approx_kl=per_update('approx_kl'),
        ppo_clip_fraction=per_update('clip_fraction'),
        ppo_epochs=per_update('epochs'),
        eval_episodes=summary['episodes'],
        eval_success_rate=summary['success_rate'],
        eval_mean_reward=summary['mean_reward'],
        eval_mean_length=summary['mean_length'],
        eval_mean_time_to_success_s=summary['mean_time_to_success_s'],
        curriculum_successes=self.curriculum_successes(),
        steps_per_second=(timing['steps'] / busy if busy > 0 else nan),
        rollout_seconds=timing['rollout'],
        update_seconds=timing['update'],
        eval_seconds=timing['eval'],
        wall_seconds=self.wall_seconds)
    metrics.append_metrics(self.metrics_path, row)
    for key, value in row.items():
      if key != 'step' and np.isfinite(value):
        self.writer.add_scalar(f'dexdlo/{key}', value, step)
    self.writer.flush()
    self.last_row_step = step
    self.log(f'step {step}: eval success {row["eval_success_rate"]:.2f}, '
             f'eval reward {row["eval_mean_reward"]:.1f}, train reward '
             f'{row["train_mean_reward"]:.1f} over {len(ended)} episodes, '
             f'{row["steps_per_second"]:.0f} steps/s')
    if self.on_row is not None:
      self.on_row(row)
    return row

  def curriculum_successes(self):
    """The training envs' mean curriculum success count (NaN for a task
    without one)."""
    counts = [c for c in self.env.env_method('get_curriculum_success_count')
              if c is not None]
    return float(np.mean(counts)) if counts else float('nan')

  def bound_updates(self):
    """Sets the model's target KL and learning rate before an update:
    --ppo_target_kl once the curriculum has --ppo_target_kl_after_successes
    successes (none before), and --ppo_learning_rate once it has
    --ppo_learning_rate_after_successes (SB3's before)."""
    config = self.config
    if not (config.ppo_target_kl_after_successes
            or config.ppo_learning_rate_after_successes):
      return  # Nothing switches: no need to ask the envs.
    successes = self.curriculum_successes()
    if config.ppo_target_kl_after_successes:
      self.model.target_kl = (
          config.ppo_target_kl
          if successes >= config.ppo_target_kl_after_successes else None)
    if config.ppo_learning_rate_after_successes:
      self.model.learning_rate = (
          config.ppo_learning_rate
          if successes >= config.ppo_learning_rate_after_successes
          else ppo.sb3_default('learning_rate'))
      self.model.lr_schedule = sb3_utils.FloatSchedule(
          self.model.learning_rate)

  def checkpoint(self, step, window=None):
    """Writes the checkpoint of `step`; `window`: what the callback has
    counted toward the next metrics row (the training episodes ended since
    the last row and the `_new_timing` counts)."""
    state = dict(format=checkpoints.CHECKPOINT_FORMAT, step=step,
                 config=self.config.to_dict(),
                 last_row_step=self.last_row_step,
                 wall_seconds=self.wall_seconds, rng=self._rng_state(),
                 normalization=normalization.state(self.env),
                 warm_start=self.warm_start_record, window=window)
    path = checkpoints.save_checkpoint(
        self.model, state, self.logdir, step,
        keep=self.config.keep_checkpoints)
    self.last_checkpoint_step = step
    return path

  def train(self):
    remaining = self.config.total_steps - self.model.num_timesteps
    if remaining <= 0:
      self.log(f'{self.logdir} is already at step {self.model.num_timesteps}'
               f' >= --total_steps={self.config.total_steps}.')
    else:
      self.model.learn(
          total_timesteps=remaining, reset_num_timesteps=False,
          callback=TrainingCallback(self),
          progress_bar=self.config.progress_bar)
    self.writer.close()
    self.env.close()
    self.eval_env.close()
    if self.config.plot:
      output = os.path.join(self.logdir, metrics.CURVES_PNG)
      curves.plot_runs([self.logdir], output,
                       title=f'{self.config.task} (seed {self.config.seed})')
      self.log(f'Curves: {output}')


def _new_timing():
  """What the callback counts between two metrics rows: seconds by phase,
  training steps, steps in the controlled and disabled states, and the PPO
  updates with the sums of their approximate KL, clip fraction and epochs."""
  return dict(rollout=0.0, update=0.0, eval=0.0, steps=0, controlled=0,
              disabled=0, updates=0, approx_kl=0.0, clip_fraction=0.0,
              epochs=0)


class TrainingCallback(callbacks.BaseCallback):
  """The SB3 callback that times, logs, evaluates and checkpoints a
  `Trainer`'s run, between PPO iterations, when the policy has just been
  updated."""

  def __init__(self, trainer):
    super().__init__()
    self._trainer = trainer

  def _on_training_start(self):
    # A resumed run goes on with the row its checkpoint was gathering, so
    # that the row covers the steps since the previous row, not since the
    # resume.
    window = (self._trainer.state or {}).get('window') or {}
    self._episodes = list(window.get('episodes', ()))
    self._timing = dict(window.get('timing') or _new_timing())
    self._first_distance = [None] * self._trainer.config.n_envs
    self._rollout_end = None
    self._rollout_start = None
    self._steps_at_rollout_start = self.num_timesteps
    self._updates_before = self.model._n_updates  # pylint: disable=protected-access

  def _set_threads(self, phase):
    """Rollouts run batch-1 inference beside the environment; updates run
    alone: each phase gets its own torch thread count."""
    config = self._trainer.config
    torch.set_num_threads(
        ppo.rollout_threads(config.torch_threads, config.n_envs)
        if phase == 'rollout' else ppo.update_threads(config.update_threads))

  def _on_rollout_start(self):
    self._set_threads('rollout')
    now = time.time()
    if self._rollout_end is not None:
      self._timing['update'] += now - self._rollout_end
      self._trainer.wall_seconds += now - self._rollout_end
      for key, value in self.model.logger.name_to_value.items():
        if key.startswith('train/'):
          self._trainer.writer.add_scalar(key, value, self.num_timesteps)
      self._count_update()
    self._between_iterations(final=False)
    self._rollout_start = time.time()
    self._steps_at_rollout_start = self.num_timesteps

  def _count_update(self):
    """Adds the PPO update that just ended to the row's sums: SB3's
    approximate KL and clip fraction of its last epoch, and its epochs
    (fewer than n_epochs when --ppo_target_kl stopped it)."""
    logged = self.model.logger.name_to_value
    if 'train/approx_kl' not in logged:
      return
    timing = self._timing
    timing['updates'] += 1
    timing['approx_kl'] += logged['train/approx_kl']
    timing['clip_fraction'] += logged['train/clip_fraction']
    updates = self.model._n_updates  # pylint: disable=protected-access
    timing['epochs'] += updates - self._updates_before
    self._updates_before = updates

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
    config = self._trainer.config
    if config.warm_start:
      warm_start.freeze_actor(
          self.model.policy,
          self.num_timesteps <= config.warm_start_critic_steps)
    self._trainer.bound_updates()
    self._rollout_end = time.time()
    self._timing['rollout'] += self._rollout_end - self._rollout_start
    self._trainer.wall_seconds += self._rollout_end - self._rollout_start
    self._timing['steps'] += self.num_timesteps - self._steps_at_rollout_start

  def _on_training_end(self):
    now = time.time()
    if self._rollout_end is not None:
      self._timing['update'] += now - self._rollout_end
      self._trainer.wall_seconds += now - self._rollout_end
      self._count_update()
    self._between_iterations(final=True)

  def _between_iterations(self, final):
    trainer, step = self._trainer, self.num_timesteps
    every = trainer.config.eval_every
    last = trainer.last_row_step
    if last is None or (step // every > last // every) or (
        final and step > last):
      trainer.log_row(step, self._episodes, self._timing)
      self._episodes = []
      self._timing = _new_timing()
    every = trainer.config.checkpoint_every
    last = trainer.last_checkpoint_step
    if step > last and (step // every > last // every or final):
      trainer.checkpoint(step, dict(episodes=self._episodes,
                                    timing=self._timing))
