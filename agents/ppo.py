"""Stable-Baselines3 PPO with the paper's settings, computed faster on a CPU.

The paper trains with SB3's PPO at its default hyperparameters and a
1024-512-128 ReLU MLP for both the policy and the value function (Sec.
"DexDLO Framework"). `make_ppo` builds exactly that. Every hyperparameter
and every formula is SB3's; two things are computed differently, because on
the 2-core build machine they were a third of a training run's time:

1. The critic during rollouts. SB3 evaluates V(o_t) at every environment
   step, batch 1, next to the actor, although nothing in the rollout uses it:
   actions come from the actor alone, and the values are needed only by GAE
   after the last step. `DeferredValuePolicy.forward` -- which SB3 calls only
   in `collect_rollouts` -- skips the critic, and `DeferredValueRolloutBuffer`
   evaluates it on every stored observation in one batched pass right before
   GAE. The parameters do not change during a rollout, so these are the same
   values; only the order of float summation differs (one matrix product
   instead of 2048 matrix-vector products: relative differences ~1e-7). The
   actions, their log-probabilities and the torch RNG stream are exactly
   SB3's. The value of a truncated episode's last observation (timeout
   bootstrap) and of the rollout's last observation still come from SB3's own
   `predict_values` calls.
2. Adam uses torch's fused CPU kernel (`fused=True`): the same algorithm with
   SB3's lr 3e-4, betas (0.9, 0.999) and eps 1e-5, one pass over memory
   instead of a dozen.

BUILD_NOTES.md "Training time" has what each of these buys.

With `noise_color` (a deviation; default None, SB3's independent noise) the
rollout's exploration noise is colored: each action component's standard
normal draw comes from a sequence whose power spectral density falls as
1/f^noise_color along the steps (`colored_noise`), still N(0, 1) at every
step, so that the action's marginal distribution and its log-probability
are SB3's; only successive draws are correlated.

Load checkpoints written by this module with `PPO.load` from here (plain
`stable_baselines3.PPO.load` restores a model that predicts correctly but
cannot collect a rollout, and says so).
"""

import inspect
import os

import numpy as np
import stable_baselines3
from stable_baselines3.common import buffers
from stable_baselines3.common import policies
import torch

NET_ARCH = (1024, 512, 128)  # hidden units, paper Sec. "DexDLO Framework".
SB3_GAMMA = 0.99  # SB3 PPO's default discount.
SB3_N_STEPS = 2048  # SB3 PPO's default rollout length per environment.
SB3_BATCH_SIZE = 64  # SB3 PPO's default minibatch size.
SB3_ADAM_EPS = 1e-5  # what SB3's ActorCriticPolicy passes to Adam by default.
# Observations per batched critic pass: 2048 x 1024 activations, ~8 MB.
_VALUE_CHUNK = 2048


def policy_kwargs():
  """The paper's MLP (1024-512-128, ReLU, separate policy and value nets)
  and SB3's Adam settings with the fused kernel."""
  return dict(net_arch=dict(pi=list(NET_ARCH), vf=list(NET_ARCH)),
              activation_fn=torch.nn.ReLU,
              optimizer_kwargs=dict(eps=SB3_ADAM_EPS, fused=True))


def colored_noise(beta, shape, length, rng):
  """Gaussian noise of `shape` x `length` steps whose power spectral density
  along the steps is proportional to 1/f^beta (0: white, 1: pink, 2: red),
  every element N(0, 1) exactly; `rng` a numpy Generator.

  Timmer and Koenig's construction: each frequency's complex amplitude is
  Gaussian with standard deviation f^(-beta/2) (the zero frequency takes
  the lowest one's, 1/length), the inverse real FFT gives a stationary
  sequence, and dividing by its exact standard deviation gives unit
  variance. beta=0 gives independent N(0, 1) draws.
  """
  frequencies = np.fft.rfftfreq(length)
  frequencies[0] = 1.0 / length
  scale = frequencies ** (-beta / 2.0)
  size = (*shape, len(frequencies))
  real = rng.standard_normal(size) * scale
  imaginary = rng.standard_normal(size) * scale
  # The zero frequency, and the Nyquist one of an even length, are real:
  # a real part of twice the variance gives them a complex one's power.
  real_only = [0] + ([length // 2] if length % 2 == 0 else [])
  imaginary[..., real_only] = 0.0
  real[..., real_only] *= np.sqrt(2.0)
  noise = np.fft.irfft(real + 1j * imaginary, n=length)
  # Each step is a linear combination of the amplitudes: its variance is
  # the sum of their contributions, (2 s_k)^2 per complex frequency and
  # 2 s_k^2 per real one, over length^2.
  weights = np.full(len(frequencies), 4.0)
  weights[real_only] = 2.0
  return noise * length / np.sqrt(np.sum(weights * scale ** 2))


class ColoredNoise:
  """Draws of `colored_noise(beta, shape, length)` one step at a time: a
  new sequence every `length` steps, from a numpy Generator seeded with
  `seed`. `state`/`set_state` save and restore where it is."""

  def __init__(self, beta, shape, length, seed):
    self.beta, self.shape, self.length = beta, tuple(shape), length
    self.rng = np.random.default_rng(seed)
    self.sequence = None
    self.index = length

  def __call__(self):
    if self.index >= self.length:
      self.sequence = colored_noise(self.beta, self.shape, self.length,
                                    self.rng)
      self.index = 0
    self.index += 1
    return self.sequence[..., self.index - 1]

  def state(self):
    return dict(rng=self.rng.bit_generator.state, sequence=self.sequence,
                index=self.index)

  def set_state(self, state):
    self.rng.bit_generator.state = state['rng']
    self.sequence, self.index = state['sequence'], state['index']


class DeferredValuePolicy(policies.ActorCriticPolicy):
  """SB3's MlpPolicy whose rollout `forward` leaves the values to the buffer.

  `forward` returns NaN values (so that a value nobody filled in cannot go
  unnoticed); training (`evaluate_actions`) and `predict_values` are SB3's
  own. `noise`: None (SB3's draws) or a `ColoredNoise` of one row per
  environment, which `forward` and a non-deterministic `predict` draw from.
  """

  noise = None

  def _actions(self, distribution, deterministic):
    if deterministic or self.noise is None:
      return distribution.get_actions(deterministic=deterministic)
    gaussian = distribution.distribution
    draw = torch.as_tensor(self.noise(), dtype=gaussian.mean.dtype,
                           device=gaussian.mean.device)
    if draw.shape != gaussian.mean.shape:
      raise ValueError(f'Colored noise of shape {tuple(draw.shape)} for '
                       f'actions of shape {tuple(gaussian.mean.shape)}.')
    return gaussian.mean + gaussian.stddev * draw

  def forward(self, obs, deterministic=False):
    distribution = self.get_distribution(obs)
    actions = self._actions(distribution, deterministic)
    log_prob = distribution.log_prob(actions)
    actions = actions.reshape((-1, *self.action_space.shape))
    values = torch.full((actions.shape[0], 1), float('nan'),
                        device=actions.device)
    return actions, values, log_prob

  def _predict(self, observation, deterministic=False):
    return self._actions(self.get_distribution(observation), deterministic)


class DeferredValueRolloutBuffer(buffers.RolloutBuffer):
  """A RolloutBuffer that computes V of every stored observation, batched,
  before GAE. `value_function` is set by `PPO` (the model's critic)."""

  value_function = None

  def compute_returns_and_advantage(self, last_values, dones):
    if self.value_function is None:
      raise RuntimeError(
          'DeferredValueRolloutBuffer has no value_function: load this '
          'checkpoint with agents.ppo.PPO.load, not stable_baselines3.PPO.load.')
    observations = torch.as_tensor(
        self.observations.reshape((-1, *self.obs_shape)), device=self.device)
    with torch.no_grad():
      values = torch.cat([self.value_function(chunk)
                          for chunk in observations.split(_VALUE_CHUNK)])
    self.values[:] = values.cpu().numpy().reshape(self.values.shape)
    if not np.all(np.isfinite(self.values)):
      raise FloatingPointError('The critic returned a non-finite value.')
    super().compute_returns_and_advantage(last_values, dones)


class PPO(stable_baselines3.PPO):
  """`stable_baselines3.PPO` with the deferred critic (see module doc)."""

  def __init__(self, policy=DeferredValuePolicy, env=None, noise_color=None,
               **kwargs):
    kwargs.setdefault('rollout_buffer_class', DeferredValueRolloutBuffer)
    self.noise_color = noise_color
    super().__init__(policy, env, **kwargs)

  def _setup_model(self):
    super()._setup_model()
    if isinstance(self.rollout_buffer, DeferredValueRolloutBuffer):
      self.rollout_buffer.value_function = self.policy.predict_values
    if self.noise_color is not None:
      if self.use_sde:
        raise ValueError('noise_color and use_sde are two kinds of '
                         'exploration noise; choose one.')
      self.policy.noise = self.colored_noise(self.n_envs, self.seed)

  def colored_noise(self, rows, seed):
    """A `ColoredNoise` of this model's color for `rows` environments, a
    sequence per rollout."""
    return ColoredNoise(self.noise_color, (rows, *self.action_space.shape),
                        self.n_steps, seed)


def _cores():
  return len(os.sched_getaffinity(0))


def rollout_threads(requested, n_envs):
  """torch threads while collecting rollouts (an execution setting only).

  `requested`: a count, 0 for one per core, or None for automatic: one per
  core when the environment steps in this process (`n_envs == 1`: the other
  cores are idle during batch-1 inference, which more threads speed up),
  else 1 (SubprocVecEnv workers need the cores, and OpenMP threads
  spin-wait on them after each inference).
  """
  if requested is None:
    return _cores() if n_envs == 1 else 1
  return requested or _cores()


def update_threads(requested):
  """torch threads during the PPO update (0 or None: one per core)."""
  return requested or _cores()


def sb3_default(name):
  """The default of PPO's keyword argument `name` (SB3's; None for the
  noise color, SB3's independent noise)."""
  if name == 'noise_color':
    return None
  return inspect.signature(stable_baselines3.PPO).parameters[name].default


def make_ppo(env, seed, device='cpu', log_std_init=None, **ppo_kwargs):
  """The paper's PPO on `env`: SB3 defaults but for the MLP, plus whatever
  deviations `ppo_kwargs` asks for (n_steps, batch_size, n_epochs, ...) and
  the policy's initial log-std `log_std_init` (None: SB3's 0)."""
  kwargs = policy_kwargs()
  if log_std_init is not None:
    kwargs['log_std_init'] = log_std_init
  return PPO(env=env, seed=seed, device=device, policy_kwargs=kwargs,
             **ppo_kwargs)
