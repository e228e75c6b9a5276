"""Observation and reward normalization (agents/normalization.py): what a
checkpoint keeps, what its policies see, and that a resumed run goes on
with the statistics it had."""

import os
import subprocess
import sys

import numpy as np
import pytest
from stable_baselines3.common import vec_env

from agents import checkpoints
from agents import configs
from agents import episodes
from agents import normalization
from agents import policies
from agents import training
from agents import vec_envs

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROLLOUT = 128
FAST = ('--task=grab_right', f'--ppo_n_steps={ROLLOUT}', '--ppo_batch_size=64',
        '--ppo_n_epochs=1', f'--eval_every={ROLLOUT}', '--eval_episodes=1',
        '--max_episode_steps=40', f'--checkpoint_every={ROLLOUT}',
        '--progress_bar=false', '--normalize=observation_and_reward')


def _train(*args):
  env = dict(os.environ, PYTHONPATH=REPO + os.pathsep
             + os.environ.get('PYTHONPATH', ''))
  result = subprocess.run([sys.executable, '-m', 'agents.train', *FAST, *args],
                          cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300, check=False)
  assert result.returncode == 0, result.stderr[-3000:]


def _wrapped(mode):
  return normalization.wrap(vec_env.DummyVecEnv(
      [lambda: vec_envs.make_env('grab_right', max_episode_steps=40)]),
                            mode, gamma=0.99)


def test_the_papers_setting_leaves_the_env_alone():
  env = _wrapped('none')
  assert not isinstance(env, vec_env.VecNormalize)
  assert normalization.state(env) is None
  observation = np.arange(5.0)
  assert normalization.normalizer(None)(observation) is observation
  env.close()


def test_the_frozen_normalizer_is_vecnormalizes_formula():
  env = _wrapped('observation_and_reward')
  env.reset()
  for _ in range(30):
    env.step(np.zeros((1, 20)))
  observation = env.get_original_obs()[0]
  normalize = normalization.normalizer(normalization.state(env))
  np.testing.assert_array_equal(normalize(observation),
                                env.normalize_obs(observation))
  # Each element has unit scale: the joint velocities no longer dominate.
  assert env.norm_reward and env.ret_rms.count > 1
  env.close()


def test_restore_puts_back_the_statistics_and_refuses_a_mismatch():
  trained, fresh = _wrapped('observation_and_reward'), _wrapped(
      'observation_and_reward')
  trained.reset()
  trained.step(np.zeros((1, 20)))
  saved = normalization.state(trained)
  normalization.restore(fresh, saved)
  for key, value in normalization.state(fresh).items():
    np.testing.assert_array_equal(value, saved[key])
  with pytest.raises(ValueError, match='disagree on normalization'):
    normalization.restore(_wrapped('none'), saved)
  with pytest.raises(ValueError, match='must be one of'):
    normalization.check('rewards_only')


@pytest.fixture(name='normalized_run', scope='module')
def fixture_normalized_run(tmp_path_factory):
  logdir = str(tmp_path_factory.mktemp('run') / 'grab_right')
  _train(f'--total_steps={2 * ROLLOUT}', f'--logdir={logdir}')
  return logdir


def test_a_checkpoint_keeps_the_statistics_and_its_policy_uses_them(
    normalized_run, tmp_path):
  path = checkpoints.resolve_checkpoint(normalized_run)
  state = checkpoints.load_training_state(path)
  saved = state['normalization']
  assert state['config'].normalize == 'observation_and_reward'
  assert saved['obs_count'] > 2 * ROLLOUT and saved['norm_reward']
  policy = episodes.load_checkpoint_policy(path)
  model = checkpoints.load_ppo(path, device='cpu')
  env = vec_envs.make_env('grab_right', max_episode_steps=40)
  observation, _ = env.reset(seed=0)
  normalize = normalization.normalizer(saved)
  for _ in range(3):
    action = policy.predict(observation)
    np.testing.assert_array_equal(
        action, model.predict(normalize(observation), deterministic=True)[0])
    # Without the normalization the actor answers differently.
    assert not np.allclose(action, model.predict(observation,
                                                 deterministic=True)[0])
    observation, *_ = env.step(action)
  # The shipped form carries the statistics too.
  directory = str(tmp_path / 'policies')
  policies.export(normalized_run, directory)
  shipped = policies.load('grab_right', directory)
  observation, _ = env.reset(seed=0)
  np.testing.assert_allclose(shipped(observation),
                             policy.predict(observation), atol=0.02)
  env.close()


def test_resume_continues_the_statistics_and_refuses_another_setting(
    normalized_run):
  before = checkpoints.load_training_state(
      checkpoints.resolve_checkpoint(normalized_run))['normalization']
  _train(f'--total_steps={3 * ROLLOUT}', f'--logdir={normalized_run}',
         '--resume')
  after = checkpoints.load_training_state(
      checkpoints.resolve_checkpoint(normalized_run))['normalization']
  # One more rollout on top of the restored counts, not a fresh start, and
  # the first observation of the episode a resumed run starts with.
  assert after['obs_count'] == pytest.approx(before['obs_count'] + ROLLOUT
                                             + 1)
  env = dict(os.environ, PYTHONPATH=REPO)
  args = [a for a in FAST if not a.startswith('--normalize')]
  result = subprocess.run(
      [sys.executable, '-m', 'agents.train', *args, '--total_steps=512',
       f'--logdir={normalized_run}', '--resume'], cwd=REPO, env=env,
      capture_output=True, text=True, timeout=300, check=False)
  assert result.returncode != 0
  assert ("normalize: checkpoint 'observation_and_reward', flags 'none'"
          in result.stderr)


def test_the_reward_normalization_discounts_as_ppo_does(tmp_path):
  config = configs.TrainConfig(
      task='grab_right', normalize='observation_and_reward', ppo_gamma=0.995,
      max_episode_steps=40, progress_bar=False, logdir=str(tmp_path))
  trainer = training.Trainer(config, log=lambda line: None)
  try:
    # The running return that scales the reward discounts as PPO does.
    assert trainer.env.gamma == trainer.model.gamma == 0.995
  finally:
    trainer.writer.close()
    trainer.env.close()
    trainer.eval_env.close()
