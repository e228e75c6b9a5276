"""The training settings (agents/configs.py `TrainConfig`): one field is one
setting, which a flag, a sweep condition, config.json and `--resume` all
know by its name."""

import dataclasses
import json
import os
import re
import types
import typing

from absl import flags
import pytest

from agents import binaries
from agents import configs
from agents import experiments

def _other_value(field):
  """A value of `field`'s type, in its flag's range, other than its
  default (made from the type, so that a new field is tested too)."""
  kind = typing.get_type_hints(configs.TrainConfig)[field.name]
  if typing.get_origin(kind) is typing.Union:
    (kind,) = [k for k in typing.get_args(kind) if k is not type(None)]
  default = configs.defaults().get(field.name)
  if field.metadata['choices']:
    return next(c for c in field.metadata['choices'] if c != default)
  if kind is bool:
    return not default
  if kind is int:
    return max(default or 0, field.metadata['lower_bound'] or 0) + 1
  if kind is float:
    return (default or 1.0) / 2
  if kind is str:
    return f'/tmp/{field.name}'
  return {'initial_successes': 100}


_OTHER = {field.name: _other_value(field) for field in configs.fields()}


def _parse(arguments):
  """The TrainConfig of agents.train's flags given `arguments`."""
  values = flags.FlagValues()
  holders = binaries.define_train_flags(flag_values=values)
  values(['agents.train', *arguments])
  return configs.TrainConfig(**binaries.values(holders))


def test_the_defaults_are_the_papers_setting():
  config = configs.TrainConfig(task='grab_right')
  assert config.total_steps == 1_000_000  # paper, "Experiment Setup".
  assert config.eval_every == 10_000  # paper: evaluated every 1e4 steps.
  assert config.n_envs == 1  # paper: one environment.
  assert config.ppo_kwargs == {}  # paper: SB3's PPO at its defaults.
  assert (config.normalize, config.warm_start) == ('none', False)
  assert config.logdir == os.path.join('runs', 'grab_right', 'seed_0')


def test_every_field_has_a_doc_and_a_value_to_test():
  for field in configs.fields():
    assert field.metadata['doc'].strip(), field.name
  defaults = configs.defaults()
  assert all(_OTHER[name] != defaults.get(name) for name in configs.names())


@pytest.mark.parametrize('name', configs.names())
def test_every_field_is_set_by_its_flag(name):
  value = _OTHER[name]
  if isinstance(value, bool):
    argument = f'--{"" if value else "no"}{name}'
  elif isinstance(value, dict):
    argument = f'--{name}={json.dumps(value)}'
  else:
    argument = f'--{name}={value}'
  task = [] if name == 'task' else ['--task=grab_right']
  assert getattr(_parse([*task, argument]), name) == value


def test_the_flags_of_a_config_train_it():
  config = configs.TrainConfig(**_OTHER)
  assert _parse(configs.flag_arguments(config)) == config
  plain = configs.TrainConfig(task='bend')
  assert configs.flag_arguments(plain) == [
      '--task=bend', f'--logdir={os.path.join("runs", "bend", "seed_0")}']
  assert _parse(configs.flag_arguments(plain)) == plain


def test_a_flag_refuses_a_value_outside_its_setting():
  for arguments in (['--task=bend', '--n_envs=0'],
                    ['--task=bend', '--normalize=rewards'],
                    ['--task=bend', '--task_kwargs=[1]'],
                    ['--task=bend', '--ppo_gamma=1.01'], []):
    with pytest.raises(flags.Error):
      _parse(arguments)


@pytest.mark.parametrize('name', configs.names())
def test_every_field_is_set_by_a_sweep_condition(name, tmp_path):
  """A condition sets any field but a trial's own; those the trial sets:
  its task and seed from the grid, its task kwargs from its condition,
  its folder under the sweep's, `resume` always."""
  value = _OTHER[name]
  settings = experiments.Settings()
  if name in experiments.TRIAL_FIELDS:
    with pytest.raises(ValueError, match='cannot be set by a condition'):
      experiments.Condition('c', 'c', types.MappingProxyType({}),
                            types.MappingProxyType({name: value}))
    condition = experiments.Condition(
        'c', 'c', types.MappingProxyType(_OTHER['task_kwargs']))
    trial = experiments.Trial(_OTHER['task'], condition, _OTHER['seed'])
    config = experiments.train_config(trial, str(tmp_path), settings)
    expected = dict(_OTHER, logdir=trial.logdir(str(tmp_path)),
                    resume=True)[name]
  else:
    condition = experiments.Condition(
        'c', 'c', types.MappingProxyType({}),
        types.MappingProxyType({name: value}))
    trial = experiments.Trial('grab_right', condition, 0)
    config = experiments.train_config(trial, str(tmp_path), settings)
    expected = value
  assert getattr(config, name) == expected


def test_a_sweep_flag_reaches_every_trial_unless_its_condition_says_otherwise(
    tmp_path):
  settings = experiments.Settings(
      train=dict(ppo_learning_rate=3e-5, warm_start=True), cpus_per_trial=2)
  plain = experiments.Condition('plain', 'plain', types.MappingProxyType({}))
  scratch = experiments.Condition(
      'scratch', 'scratch', types.MappingProxyType({}),
      types.MappingProxyType(dict(warm_start=False)))
  for condition, warm_start in ((plain, True), (scratch, False)):
    config = experiments.train_config(
        experiments.Trial('grab_left', condition, 1), str(tmp_path), settings)
    assert config.ppo_learning_rate == 3e-5
    assert config.warm_start == warm_start
    assert (config.torch_threads, config.update_threads) == (2, 2)
    assert (config.device, config.progress_bar, config.resume) == (
        'cpu', False, True)
  assert set(experiments.SWEEP_SETTINGS) | set(experiments.TRIAL_FIELDS) < (
      set(configs.names()))
  assert {'ppo_use_sde', 'warm_start', 'normalize'} <= set(
      experiments.SWEEP_SETTINGS)


def test_config_json_is_the_config_and_an_older_one_reads_with_defaults(
    tmp_path):
  config = configs.TrainConfig(**_OTHER)
  path = str(tmp_path / 'config.json')
  configs.save(config, path)
  assert configs.load(path) == config
  # A config.json from before the PPO and warm-start settings were fields
  # of their own, and before `normalize` and `update_threads` existed.
  older = dict(
      checkpoint_every=20000, device='cpu', eval_episodes=5,
      eval_every=50000, keep_checkpoints=2, logdir='/runs/a',
      max_episode_steps=None, n_envs=1, pin_workers=True, plot=True,
      ppo_kwargs={'learning_rate': 3e-05, 'n_steps': 1024},
      progress_bar=False, resume=True, seed=0, task='grab_left',
      task_kwargs={'config_overrides': {'target_limit': 'joint_angle'}},
      torch_threads=1, total_steps=200000,
      warm_start=dict(gaits_file='shipped', gait={'frequency_hz': 2.0},
                      episodes=10, epochs=20, log_std=-2.0,
                      critic_steps=2048))
  with open(path, 'w') as file:
    json.dump(older, file)
  read = configs.load(path)
  assert (read.ppo_learning_rate, read.ppo_n_steps) == (3e-5, 1024)
  assert read.ppo_kwargs == {'learning_rate': 3e-5, 'n_steps': 1024}
  assert (read.warm_start, read.warm_start_gaits, read.warm_start_episodes,
          read.warm_start_critic_steps) == (True, None, 10, 2048)
  assert (read.normalize, read.update_threads) == ('none', 0)  # defaults.
  assert read.task_kwargs == older['task_kwargs']


def test_an_unknown_setting_is_refused_with_the_known_ones(tmp_path):
  path = str(tmp_path / 'config.json')
  with open(path, 'w') as file:
    json.dump(dict(task='bend', ppo_clip_range=0.1), file)
  with pytest.raises(ValueError, match=re.escape(
      f'{path} has settings agents.train does not know: ppo_clip_range (its '
      'settings: task, task_kwargs, total_steps, ')):
    configs.load(path)


def test_resume_compares_every_field_but_the_execution_settings():
  saved = configs.TrainConfig(task='grab_right')
  execution = [f.name for f in configs.fields() if f.metadata['execution']]
  assert sorted(execution) == sorted([
      'total_steps', 'logdir', 'eval_every', 'eval_episodes',
      'checkpoint_every', 'keep_checkpoints', 'resume', 'device',
      'progress_bar', 'torch_threads', 'update_threads', 'pin_workers',
      'plot'])
  for name in configs.names():
    if name == 'task':
      continue
    current = dataclasses.replace(saved, **{name: _OTHER[name]})
    expected = [] if name in execution else [
        (name, getattr(saved, name), _OTHER[name])]
    assert configs.differences(saved, current) == expected, name
