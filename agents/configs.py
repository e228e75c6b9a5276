"""The settings of one training run: `TrainConfig`, typed and frozen.

Every setting of agents.train is a field of `TrainConfig`, and its default
is the paper's setting (Sec. "DexDLO Framework", "Experiment Setup"):
Stable-Baselines3 PPO at its defaults, 1e6 environment steps, one
environment, an evaluation every 1e4 steps. A field is all there is to a
setting:

- agents.train has a flag of the field's name, type and default, whose
  help is the field's `doc` (`binaries.define_train_flags`);
- a run's `config.json` and its checkpoints hold `to_dict`, and
  `from_dict` reads them back: a field the file lacks takes its default, a
  name that is no field is refused;
- `--resume` compares the fields one by one (`differences`), except the
  execution settings, which change how a run executes, not what it
  computes;
- a sweep's trials are TrainConfigs (agents.experiments), and a condition
  of an experiment may set any field.
"""

import dataclasses
import json
import os
import typing

from dexdlo_suite import suite

TOTAL_STEPS = 1_000_000  # environment steps per run (paper: 1e6).
EVAL_EVERY = 10_000  # steps between evaluations (paper: every 1e4).
EVAL_EPISODES = 10  # deterministic episodes per evaluation (ours).
CHECKPOINT_EVERY = 50_000  # steps between checkpoints (ours).
# agents.normalization's modes; 'none': the paper's raw observation and
# reward.
NORMALIZATIONS = ('none', 'observation', 'observation_and_reward')


def _setting(default=dataclasses.MISSING, *, doc, execution=False,
             lower_bound=None, upper_bound=None, choices=None):
  """A field of `TrainConfig`. `doc`: what it is (agents.train's help);
  `execution`: an execution setting, which a resumed run may change;
  `lower_bound`, `upper_bound` and `choices`: the values its flag
  accepts."""
  metadata = dict(doc=doc, execution=execution, lower_bound=lower_bound,
                  upper_bound=upper_bound, choices=choices)
  if isinstance(default, dict):
    return dataclasses.field(default_factory=lambda: dict(default),
                             metadata=metadata)
  return dataclasses.field(default=default, metadata=metadata)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  """One agents.train run. The fields' `doc` metadata documents them."""

  task: str = _setting(
      doc='The task: one of dexdlo_suite.suite.TASK_NAMES.',
      choices=suite.TASK_NAMES)
  task_kwargs: typing.Dict[str, typing.Any] = _setting(
      {}, doc='Task keyword arguments as a JSON object, e.g. '
      '\'{"reward_ablations": ["no_disabled"]}\' (ablations) or '
      '\'{"initial_successes": 100}\' (curriculum start).')
  total_steps: int = _setting(
      TOTAL_STEPS, doc='Environment steps (all envs together); the paper: '
      '1e6. Training stops at the first PPO iteration boundary at or after '
      'it.', execution=True, lower_bound=1)
  seed: int = _setting(
      0, doc='Seed of PPO (torch, numpy) and of the environments (env i gets '
      'seed + i).')
  n_envs: int = _setting(
      1, doc='Parallel training environments (SubprocVecEnv when > 1); the '
      'paper: 1. Note: PPO collects n_steps per env per iteration.',
      lower_bound=1)
  logdir: typing.Optional[str] = _setting(
      None, doc='Output directory; default runs/<task>/seed_<seed>.',
      execution=True)
  eval_every: int = _setting(
      EVAL_EVERY, doc='Evaluate (and log a CSV row) every this many steps; '
      'the paper: 1e4.', execution=True, lower_bound=1)
  eval_episodes: int = _setting(
      EVAL_EPISODES, doc='Deterministic evaluation episodes per evaluation '
      '(0: log training statistics only).', execution=True, lower_bound=0)
  checkpoint_every: int = _setting(
      CHECKPOINT_EVERY, doc='Write a checkpoint every this many steps (and '
      'at the end).', execution=True, lower_bound=1)
  keep_checkpoints: int = _setting(
      2, doc='Keep this many newest checkpoints (each is ~55 MB with the '
      'paper network).', execution=True, lower_bound=1)
  resume: bool = _setting(
      False, doc='Continue from the newest checkpoint in --logdir (starts '
      'fresh if there is none).', execution=True)
  max_episode_steps: typing.Optional[int] = _setting(
      None, doc='Deviation: truncate episodes after this many control '
      'steps, below the task\'s own limit (paper: 1500, pull 3000). For '
      'fast tests.', lower_bound=1)
  ppo_n_steps: typing.Optional[int] = _setting(
      None, doc='Deviation: PPO n_steps (steps per env per iteration); '
      'default: SB3\'s 2048. Must be > 1.', lower_bound=2)
  ppo_batch_size: typing.Optional[int] = _setting(
      None, doc='Deviation: PPO minibatch size; default: SB3\'s 64.',
      lower_bound=2)
  ppo_n_epochs: typing.Optional[int] = _setting(
      None, doc='Deviation: PPO epochs per iteration; default: SB3\'s 10.',
      lower_bound=1)
  ppo_learning_rate: typing.Optional[float] = _setting(
      None, doc='Deviation: PPO (Adam) learning rate; default: SB3\'s '
      '3e-4.', lower_bound=1e-12)
  ppo_target_kl: typing.Optional[float] = _setting(
      None, doc='Deviation: PPO target KL divergence (SB3 target_kl: an '
      'iteration\'s epochs stop once the approximate KL between the policy '
      'before and after exceeds 1.5 times it); default: SB3\'s None, no '
      'limit.', lower_bound=1e-12)
  ppo_target_kl_after_successes: int = _setting(
      0, doc='With --ppo_target_kl: bound the updates only once the '
      'curriculum has counted this many successes (metrics.csv\'s '
      'curriculum_successes, checked before each update), SB3\'s unbounded '
      'updates before; 0: from the start.', lower_bound=0)
  ppo_learning_rate_after_successes: int = _setting(
      0, doc='With --ppo_learning_rate: SB3\'s learning rate (3e-4) until '
      'the curriculum has counted this many successes, --ppo_learning_rate '
      'from then on (checked before each update); 0: from the start.',
      lower_bound=0)
  ppo_log_std_init: typing.Optional[float] = _setting(
      None, doc='Deviation: the initial log standard deviation of the '
      'policy\'s Gaussian (SB3 policy log_std_init; -1: std 0.37 of the '
      'action range\'s half-width); default: SB3\'s 0, std 1.')
  ppo_use_sde: bool = _setting(
      False, doc='Deviation: PPO with generalized state-dependent '
      'exploration (SB3 use_sde, noise resampled once per rollout) instead '
      'of independent Gaussian noise at every step; default: SB3\'s False.')
  ppo_noise_color: typing.Optional[float] = _setting(
      None, doc='Deviation: colored exploration noise, its power spectral '
      'density along the steps falling as 1/f^color (0: white, 1: pink, '
      '2: red; agents.ppo.colored_noise), each step\'s draw still the '
      'policy\'s Gaussian; default: SB3\'s independent noise at every step.',
      lower_bound=0.0, upper_bound=2.0)
  ppo_gamma: typing.Optional[float] = _setting(
      None, doc='Deviation: PPO\'s discount factor per control step '
      '(10 ms): a reward 0.7 s ahead counts half at SB3\'s default 0.99, '
      '1.4 s ahead at 0.995.', lower_bound=0.0, upper_bound=1.0)
  normalize: str = _setting(
      'none', doc='Deviation: normalize the observation, or the observation '
      'and the reward, with SB3\'s VecNormalize (running statistics, saved '
      'in the checkpoints and used by agents.evaluate, agents.render and '
      'the shipped policies); default: the paper\'s raw observation and '
      'reward.', choices=NORMALIZATIONS)
  start_from: typing.Optional[str] = _setting(
      None, doc='Deviation: start from a checkpoint of another run (a file, '
      'or a log directory for its newest) instead of from scratch: its '
      'policy, value function, optimizer state, normalization statistics, '
      'RNG states, curriculum and step count, trained on with this run\'s '
      'PPO update settings (UPDATE_SETTINGS: learning rate, target KL, '
      'epochs, minibatch, rollout length, discount, noise color), which may '
      'differ from the checkpoint\'s; every other setting must be its '
      'own. Default: the paper\'s start from scratch.')
  warm_start: bool = _setting(
      False, doc='Deviation: start PPO from a hand gait instead of from '
      'scratch: clone the gait into the actor, then train the critic alone '
      'for --warm_start_critic_steps (agents/warm_start.py); default: the '
      'paper\'s start from scratch.')
  warm_start_gaits: typing.Optional[str] = _setting(
      None, doc='With --warm_start: an agents.gait_search JSON file holding '
      'a gait for --task (default: the shipped assets/gaits.json).')
  warm_start_episodes: int = _setting(
      30, doc='With --warm_start: gait episodes at full randomization to '
      'clone.', lower_bound=1)
  warm_start_epochs: int = _setting(
      40, doc='With --warm_start: epochs of behaviour cloning over the '
      'demonstrations.', lower_bound=1)
  warm_start_log_std: float = _setting(
      -2.0, doc='With --warm_start: the cloned actor\'s log-std (SB3 starts '
      'at 0).')
  warm_start_critic_steps: int = _setting(
      10240, doc='With --warm_start: environment steps whose PPO updates '
      'train only the critic.', lower_bound=0)
  device: str = _setting(
      'auto', doc='torch device (SB3 default: auto).', execution=True)
  progress_bar: bool = _setting(
      True, doc='Show a progress bar (tqdm + rich).', execution=True)
  torch_threads: typing.Optional[int] = _setting(
      None, doc='torch CPU threads while collecting rollouts (0: one per '
      'core; default: one per core with --n_envs=1, where the other cores '
      'idle during batch-1 inference, else 1, so that SubprocVecEnv workers '
      'keep their cores). See --update_threads for the PPO update. An '
      'execution setting: the same PPO computation, summed in another '
      'order, so runs with different counts are not bit for bit the same '
      '(their actions differ at float rounding, then their episodes drift '
      'apart).', execution=True, lower_bound=0)
  update_threads: int = _setting(
      0, doc='torch CPU threads during the PPO update only (0: one per '
      'core). The environments are idle during the update, so it can use '
      'every core: on the 2-core build machine 2 threads made the update '
      '1.55x faster than 1 (but 6x slower while another job held a core; '
      'then pass 1). An execution setting, as --torch_threads: the same '
      'computation, not bit for bit.', execution=True, lower_bound=0)
  pin_workers: bool = _setting(
      True, doc='With --n_envs > 1: pin SubprocVecEnv worker i to the i-th '
      'core (mod the core count); unpinned workers move between cores and '
      'lose their caches. An execution setting: the environments are the '
      'same.', execution=True)
  plot: bool = _setting(True, doc='Write curves.png at the end.',
                        execution=True)

  def __post_init__(self):
    for field in dataclasses.fields(self):
      choices = field.metadata['choices']
      if choices and getattr(self, field.name) not in choices:
        raise ValueError(f'{field.name} must be one of {choices}, got '
                         f'{getattr(self, field.name)!r}.')
    # Frozen: the task kwargs are this config's own copy, and JSON.
    object.__setattr__(self, 'task_kwargs',
                       json.loads(json.dumps(self.task_kwargs)))
    if self.logdir is None:
      object.__setattr__(self, 'logdir', os.path.join(
          'runs', self.task, f'seed_{self.seed}'))

  @property
  def ppo_kwargs(self):
    """The PPO deviations asked for, as SB3's keyword arguments (only
    those; the others stay SB3's defaults)."""
    kwargs = {}
    for field, name in PPO_KWARGS.items():
      value = getattr(self, field)
      if value is not None and value is not False:
        kwargs[name] = value
    return kwargs

  def to_dict(self):
    """What `config.json` and a checkpoint hold: field -> value (JSON)."""
    return dataclasses.asdict(self)


# The fields of the PPO deviations -> SB3's keyword arguments.
PPO_KWARGS = {'ppo_n_steps': 'n_steps', 'ppo_batch_size': 'batch_size',
               'ppo_n_epochs': 'n_epochs',
               'ppo_learning_rate': 'learning_rate',
               'ppo_target_kl': 'target_kl',
               'ppo_log_std_init': 'log_std_init',
               'ppo_use_sde': 'use_sde', 'ppo_noise_color': 'noise_color',
               'ppo_gamma': 'gamma'}
# The warm start's fields -> their names in the nested `warm_start`.
_WARM_START_KEYS = {'warm_start_episodes': 'episodes',
                    'warm_start_epochs': 'epochs',
                    'warm_start_log_std': 'log_std',
                    'warm_start_critic_steps': 'critic_steps'}


def fields():
  return dataclasses.fields(TrainConfig)


def names():
  return tuple(field.name for field in fields())


def defaults():
  """field -> default, for the fields that have one (all but `task`)."""
  values = {}
  for field in fields():
    if field.default_factory is not dataclasses.MISSING:
      values[field.name] = field.default_factory()
    elif field.default is not dataclasses.MISSING:
      values[field.name] = field.default
  return values


def _flat(data):
  """`data` with the nested form of the PPO and warm-start settings that
  configurations written before those were fields of their own hold
  (`ppo_kwargs`: SB3's keyword arguments; `warm_start`: None, or the
  settings and the gait, whose file 'shipped' is the shipped one) as
  fields."""
  data = dict(data)
  ppo_fields = {name: field for field, name in PPO_KWARGS.items()}
  for key, value in dict(data.pop('ppo_kwargs', None) or {}).items():
    data[ppo_fields.get(key, f'ppo_kwargs.{key}')] = value
  warm_start = data.get('warm_start')
  if warm_start is None or isinstance(warm_start, dict):
    data['warm_start'] = warm_start is not None
    for field, key in _WARM_START_KEYS.items():
      if warm_start and key in warm_start:
        data[field] = warm_start[key]
    if warm_start and warm_start.get('gaits_file') != 'shipped':
      data['warm_start_gaits'] = warm_start.get('gaits_file')
  return data


def from_dict(data, source='the configuration'):
  """The TrainConfig that `to_dict` (or an older configuration) wrote;
  fields `data` lacks take their defaults. A ValueError naming `source`
  when `data` has a setting that is no field."""
  data = _flat(data)
  unknown = sorted(set(data) - set(names()))
  if unknown:
    raise ValueError(
        f'{source} has settings agents.train does not know: '
        f'{", ".join(unknown)} (its settings: {", ".join(names())}).')
  return TrainConfig(**data)


def save(config, path):
  with open(path, 'w') as file:
    json.dump(config.to_dict(), file, indent=2, sort_keys=True)


def load(path):
  """The TrainConfig of a `config.json` (as `from_dict` reads it)."""
  with open(path) as file:
    return from_dict(json.load(file), source=path)


# What a run started from another's checkpoint (`start_from`) may change.
UPDATE_SETTINGS = ('ppo_n_steps', 'ppo_batch_size', 'ppo_n_epochs',
                   'ppo_learning_rate', 'ppo_learning_rate_after_successes',
                   'ppo_target_kl', 'ppo_target_kl_after_successes',
                   'ppo_noise_color',
                   'ppo_gamma')


def differences(saved, current):
  """[(field, saved value, current value)] of the fields, execution
  settings aside, in which two configs differ: what a resumed run may not
  change."""
  return [(field.name, getattr(saved, field.name),
           getattr(current, field.name))
          for field in fields() if not field.metadata['execution']
          and getattr(saved, field.name) != getattr(current, field.name)]


def flag_arguments(config):
  """agents.train's flags that train `config`: `--<field>=<value>` for the
  task and each field that differs from its default."""
  arguments = [f'--task={config.task}']
  default = defaults()
  for field in fields():
    value = getattr(config, field.name)
    if field.name == 'task' or value == default[field.name]:
      continue
    if isinstance(value, bool):
      arguments.append(f'--{"" if value else "no"}{field.name}')
    elif isinstance(value, dict):
      arguments.append(f'--{field.name}={json.dumps(value)}')
    elif value is not None:
      arguments.append(f'--{field.name}={value}')
  return arguments
