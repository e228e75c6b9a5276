"""agents.ppo computes what stock SB3 PPO computes.

Both are run side by side from the same seed on a small continuous-control
problem (so the test is quick): the actions, log-probabilities and rewards
of a rollout must be identical, the deferred (batched) values must equal the
per-step ones to float rounding, and so must the parameters after an update.
"""

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3
from stable_baselines3.common import env_util
import torch

from agents import ppo

N_STEPS = 256


class _Reach(gym.Env):
  """A point driven toward the origin; a truncation every 50 steps, so the
  rollout contains timeout bootstraps as well as terminations."""

  observation_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
  action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

  def reset(self, seed=None, options=None):
    super().reset(seed=seed)
    self._x = self.np_random.uniform(-1, 1, 3)
    self._t = 0
    return self._obs(), {}

  def _obs(self):
    return np.concatenate([self._x, self._x ** 2]).astype(np.float32)

  def step(self, action):
    self._x = self._x + 0.1 * np.asarray(action)
    self._t += 1
    distance = float(np.linalg.norm(self._x))
    return (self._obs(), -distance, distance < 0.1, self._t >= 50, {})


def _run(model_class, policy_kwargs, train):
  """Builds a model from seed 3 and collects one rollout (then updates);
  one model at a time, since both draw from torch's global RNG."""
  env = env_util.make_vec_env(_Reach, n_envs=2, seed=3)
  if model_class is ppo.PPO:
    model = ppo.PPO(env=env, seed=3, device='cpu', n_steps=N_STEPS,
                    policy_kwargs=policy_kwargs)
  else:
    model = stable_baselines3.PPO('MlpPolicy', env, seed=3, device='cpu',
                                  n_steps=N_STEPS, policy_kwargs=policy_kwargs)
  model.set_logger(stable_baselines3.common.logger.Logger(None, []))
  model._setup_learn(N_STEPS, None)  # pylint: disable=protected-access
  callback = model._init_callback(None)  # pylint: disable=protected-access
  assert model.collect_rollouts(model.env, callback, model.rollout_buffer,
                                N_STEPS)
  if train:
    model.train()
  return model


def test_rollout_equals_stock_sb3():
  kwargs = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))
  a = _run(stable_baselines3.PPO, kwargs, train=False).rollout_buffer
  b = _run(ppo.PPO, kwargs, train=False).rollout_buffer
  np.testing.assert_array_equal(a.actions, b.actions)
  np.testing.assert_array_equal(a.log_probs, b.log_probs)
  np.testing.assert_array_equal(a.observations, b.observations)
  np.testing.assert_array_equal(a.episode_starts, b.episode_starts)
  # Timeout bootstraps add gamma * V(terminal obs) to rewards: SB3's own call.
  np.testing.assert_allclose(a.rewards, b.rewards, rtol=1e-6, atol=1e-6)
  assert a.episode_starts.sum() >= 2  # terminations or truncations happened.
  assert not np.array_equal(a.values, np.zeros_like(a.values))
  np.testing.assert_allclose(a.values, b.values, rtol=1e-5, atol=1e-6)
  np.testing.assert_allclose(a.advantages, b.advantages, rtol=1e-4,
                             atol=1e-5)


def test_update_equals_stock_sb3():
  kwargs = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]),
                optimizer_kwargs=dict(eps=1e-5))
  stock = _run(stable_baselines3.PPO, kwargs, train=True)
  ours = _run(ppo.PPO, kwargs, train=True)
  for p, q in zip(stock.policy.parameters(), ours.policy.parameters()):
    np.testing.assert_allclose(p.detach().numpy(), q.detach().numpy(),
                               rtol=1e-4, atol=1e-6)


def test_fused_adam_step_matches_default_adam():
  torch.manual_seed(0)
  params = [torch.randn(300, 40), torch.randn(40)]
  grads = [[torch.randn_like(p) for p in params] for _ in range(5)]
  results = []
  for fused in (False, True):
    copies = [p.clone().requires_grad_() for p in params]
    optimizer = torch.optim.Adam(copies, lr=3e-4, eps=ppo.SB3_ADAM_EPS,
                                 fused=fused)
    for step_grads in grads:
      for p, g in zip(copies, step_grads):
        p.grad = g.clone()
      optimizer.step()
    results.append([p.detach() for p in copies])
  for p, q, start in zip(*results, params):
    assert not torch.equal(p, start)
    torch.testing.assert_close(p, q, rtol=1e-6, atol=1e-7)


def test_paper_network_and_adam_settings():
  model = ppo.make_ppo(env_util.make_vec_env(_Reach, n_envs=1, seed=0),
                       seed=0)
  # Paper Sec. "DexDLO Framework": 1024-512-128 nodes with ReLU, for the
  # policy and the value function alike.
  for net in (model.policy.mlp_extractor.policy_net,
              model.policy.mlp_extractor.value_net):
    linear = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in linear] == [1024, 512, 128]
    assert all(isinstance(m, torch.nn.ReLU) for m in net[1::2])
  group = model.policy.optimizer.param_groups[0]
  assert (group['lr'], group['eps'], group['betas'], group['fused']) == (
      3e-4, 1e-5, (0.9, 0.999), True)
  assert (model.n_steps, model.batch_size, model.n_epochs) == (2048, 64, 10)


def test_saved_model_loads_and_collects(tmp_path):
  model = ppo.PPO(env=env_util.make_vec_env(_Reach, n_envs=1, seed=0),
                  seed=0, n_steps=64, batch_size=32, n_epochs=1,
                  policy_kwargs=dict(net_arch=dict(pi=[16], vf=[16])))
  model.learn(64)
  model.save(tmp_path / 'model.zip')
  loaded = ppo.PPO.load(tmp_path / 'model.zip',
                        env=env_util.make_vec_env(_Reach, n_envs=1, seed=1))
  loaded.learn(64, reset_num_timesteps=False)
  assert np.all(np.isfinite(loaded.rollout_buffer.values))
  stock = stable_baselines3.PPO.load(
      tmp_path / 'model.zip',
      env=env_util.make_vec_env(_Reach, n_envs=1, seed=1))
  with pytest.raises(RuntimeError, match='agents.ppo.PPO.load'):
    stock.learn(64, reset_num_timesteps=False)


@pytest.mark.parametrize('beta', [0.0, 0.5, 1.0, 2.0])
def test_colored_noise_has_unit_variance_and_its_spectral_slope(beta):
  """Every step N(0, 1); the mean periodogram's log-log slope is -beta."""
  length = 512
  noise = ppo.colored_noise(beta, (400,), length, np.random.default_rng(0))
  assert noise.shape == (400, length)
  np.testing.assert_allclose(noise.var(axis=0).mean(), 1.0, atol=0.05)
  power = np.mean(np.abs(np.fft.rfft(noise, axis=-1)) ** 2, axis=0)
  frequencies = np.fft.rfftfreq(length)
  band = slice(2, length // 2)
  slope = np.polyfit(np.log(frequencies[band]), np.log(power[band]), 1)[0]
  assert slope == pytest.approx(-beta, abs=0.1)
  lag_1 = np.mean(noise[:, 1:] * noise[:, :-1])
  assert (lag_1 < 0.05) if beta == 0 else (lag_1 > 0.3)


def test_colored_noise_rollout_draws_the_policys_gaussian():
  """With noise_color the rollout's actions are mean + std * the noise's
  draws, their log-probabilities the Gaussian's, successive draws
  correlated; resuming the noise from its state continues its sequence."""
  kwargs = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))
  env = env_util.make_vec_env(_Reach, n_envs=2, seed=3)
  model = ppo.PPO(env=env, seed=3, device='cpu', n_steps=N_STEPS,
                  noise_color=1.0, policy_kwargs=kwargs)
  noise = model.policy.noise
  assert noise.shape == (2, 3) and noise.length == N_STEPS
  expected = ppo.colored_noise(1.0, (2, 3), N_STEPS,
                               np.random.default_rng(3))
  observation = torch.zeros((2, 6))
  distribution = model.policy.get_distribution(observation)
  mean = distribution.distribution.mean.detach().numpy()
  std = distribution.distribution.stddev.detach().numpy()
  actions, _, log_prob = model.policy(observation)
  np.testing.assert_allclose(actions.detach().numpy(),
                             mean + std * expected[..., 0], rtol=1e-5)
  np.testing.assert_allclose(
      log_prob.detach().numpy(),
      distribution.log_prob(actions).detach().numpy(), rtol=1e-6)
  saved = noise.state()
  following = np.stack([noise() for _ in range(N_STEPS + 5)])
  np.testing.assert_allclose(following[:N_STEPS - 1],
                             np.moveaxis(expected[..., 1:], -1, 0))
  noise.set_state(saved)
  np.testing.assert_array_equal(
      np.stack([noise() for _ in range(N_STEPS + 5)]), following)
  # Deterministic actions stay the mean, and SB3's noise is untouched
  # without a color.
  np.testing.assert_allclose(
      model.policy._predict(observation, deterministic=True).detach().numpy(),
      mean,
      rtol=1e-6)
  assert ppo.PPO(env=env, seed=3, n_steps=N_STEPS,
                 policy_kwargs=kwargs).policy.noise is None


def test_colored_noise_survives_save_and_load(tmp_path):
  model = ppo.PPO(env=env_util.make_vec_env(_Reach, n_envs=1, seed=0),
                  seed=0, n_steps=64, batch_size=32, n_epochs=1,
                  noise_color=0.5,
                  policy_kwargs=dict(net_arch=dict(pi=[16], vf=[16])))
  model.learn(64)
  model.save(tmp_path / 'model.zip')
  loaded = ppo.PPO.load(tmp_path / 'model.zip',
                        env=env_util.make_vec_env(_Reach, n_envs=1, seed=1))
  assert loaded.noise_color == 0.5
  assert loaded.policy.noise.beta == 0.5
  with pytest.raises(ValueError, match='choose one'):
    ppo.PPO(env=env_util.make_vec_env(_Reach, n_envs=1, seed=0), seed=0,
            use_sde=True, noise_color=1.0)
