"""The warm start (`agents.train --warm_start`): demonstrations of a shipped
gait, the actor cloned from them, the critic trained alone first."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from agents import checkpoints
from agents import gaits
from agents import ppo
from agents import vec_envs
from agents import warm_start

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TASK = 'grab_left'
STEPS = 60  # control steps per demonstration episode (max_episode_steps).


def _env():
  return vec_envs.make_env(TASK, {'randomize': False}, STEPS)


def test_a_task_without_a_shipped_gait_is_named_with_those_that_have_one():
  assert sorted(gaits.load()) == ['grab_left', 'grab_right', 'pull']
  with pytest.raises(ValueError, match=r"no gait for 'end_tip_control'; it "
                     r'has: grab_left, grab_right, pull'):
    gaits.check_gait('end_tip_control', None)


def test_demonstrations_are_the_gait_from_each_episode_start():
  gait = gaits.load()[TASK]
  env = _env()
  observations, actions, _ = warm_start.demonstrations(env, gait, 2, seed=3)
  env.close()
  assert observations.shape == (2 * STEPS, env.observation_space.shape[0])
  control_timestep = env.unwrapped.dm_env.control_timestep()
  for step in (0, 7, STEPS - 1):
    expected = gaits.normalized_gait_action(gait, step, control_timestep)
    np.testing.assert_allclose(actions[step], expected, atol=1e-6)
    np.testing.assert_allclose(actions[STEPS + step], expected, atol=1e-6)


def test_demonstrations_repeat_with_their_seed():
  gait = gaits.load()[TASK]
  def run(seed):
    env = vec_envs.make_env(TASK, {'initial_successes': 1000}, STEPS)
    try:
      return warm_start.demonstrations(env, gait, 2, seed=seed)[0]
    finally:
      env.close()
  first = run(3)
  np.testing.assert_array_equal(first, run(3))
  assert first.shape != run(4).shape or not np.array_equal(first, run(4))


def _model(n_steps=64):
  env = vec_envs.make_vec_env(
      vec_envs.env_factory(TASK, {'randomize': False}, STEPS), 1, seed=0)
  return ppo.make_ppo(env, seed=0, n_steps=n_steps, batch_size=32,
                      n_epochs=1)


def _actor(policy):
  return [p.detach().clone() for p in
          list(policy.mlp_extractor.policy_net.parameters())
          + list(policy.action_net.parameters()) + [policy.log_std]]


def _critic(policy):
  return [p.detach().clone() for p in
          list(policy.mlp_extractor.value_net.parameters())
          + list(policy.value_net.parameters())]


def _same(a, b):
  return all(torch.equal(x, y) for x, y in zip(a, b))


def test_the_cloned_actor_predicts_the_gait():
  gait = gaits.load()[TASK]
  env = _env()
  observations, actions, _ = warm_start.demonstrations(env, gait, 1, seed=0)
  env.close()
  model = _model()
  before, _ = model.predict(observations, deterministic=True)
  error = warm_start.clone(model.policy, observations, actions, epochs=60,
                           log_std=-2.0, seed=0)
  after, _ = model.predict(observations, deterministic=True)
  assert np.mean((before - actions) ** 2) > 0.1
  assert error < 5e-3
  assert np.mean((after - actions) ** 2) < 5e-3
  assert torch.all(model.policy.log_std == -2.0)


def test_a_frozen_actor_is_left_alone_by_ppo_and_its_critic_learns():
  model = _model()
  actor, critic = _actor(model.policy), _critic(model.policy)
  warm_start.freeze_actor(model.policy, True)
  model.learn(64)
  assert _same(actor, _actor(model.policy))
  assert not _same(critic, _critic(model.policy))
  warm_start.freeze_actor(model.policy, False)
  model.learn(64, reset_num_timesteps=False)
  assert not _same(actor, _actor(model.policy))


def _train(*args):
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  return subprocess.run(
      [sys.executable, '-m', 'agents.train', f'--task={TASK}',
       '--warm_start', '--warm_start_episodes=1', '--warm_start_epochs=2',
       '--ppo_n_steps=64', '--ppo_batch_size=32', '--ppo_n_epochs=1',
       '--eval_episodes=0', '--eval_every=64', f'--max_episode_steps={STEPS}',
       '--checkpoint_every=64', '--keep_checkpoints=3',
       '--progress_bar=false', *args],
      cwd=REPO, env=env, capture_output=True, text=True, timeout=300,
      check=False)


def test_a_warm_started_run_trains_the_critic_first_and_resumes(tmp_path):
  logdir = str(tmp_path / 'run')
  result = _train('--warm_start_critic_steps=64', '--total_steps=128',
                  f'--logdir={logdir}')
  assert result.returncode == 0, result.stderr[-3000:]
  assert 'Warm start: 1 gait episodes' in result.stdout
  with open(os.path.join(logdir, 'warm_start.json')) as file:
    assert json.load(file)['steps'] == STEPS
  log_stds = {}
  for step, path in checkpoints.list_checkpoints(logdir):
    state = checkpoints.load_training_state(path)
    assert state['warm_start']['gait'] == gaits.load()[TASK]
    log_stds[step] = checkpoints.load_ppo(path, device='cpu').policy.log_std
  # The update at step 64 trained the critic alone; the one at 128, both.
  assert torch.all(log_stds[64] == -2.0)
  assert not torch.all(log_stds[128] == -2.0)
  changed = _train('--warm_start_critic_steps=128', '--total_steps=192',
                   f'--logdir={logdir}', '--resume')
  assert changed.returncode != 0
  assert 'warm_start' in changed.stderr and 'Traceback' not in changed.stderr
  resumed = _train('--warm_start_critic_steps=64', '--total_steps=192',
                   f'--logdir={logdir}', '--resume')
  assert resumed.returncode == 0, resumed.stderr[-3000:]
  assert 'Warm start' not in resumed.stdout
  assert checkpoints.list_checkpoints(logdir)[-1][0] == 192


def test_a_searched_gait_is_written_where_a_warm_start_reads_it(tmp_path):
  output = str(tmp_path / 'gaits.json')
  with open(output, 'w') as file:
    json.dump({'grab_right': gaits.load()['grab_right']}, file)
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  result = subprocess.run(
      [sys.executable, '-m', 'agents.gait_search', f'--task={TASK}',
       '--iterations=1', '--population=2', '--elite=1', '--episode_steps=5',
       '--evaluate_episodes=0', f'--output={output}'],
      cwd=REPO, env=env, capture_output=True, text=True, timeout=300,
      check=False)
  assert result.returncode == 0, result.stderr[-3000:]
  found = gaits.load(output)
  assert found['grab_right'] == gaits.load()['grab_right']
  gait = gaits.check_gait(TASK, output)
  assert 1.0 <= gait['frequency_hz'] <= 5.0
  assert sorted(gait['mean']) == sorted(gaits.load()[TASK]['mean'])
