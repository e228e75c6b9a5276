"""Observation and reward normalization: SB3's `VecNormalize`, as an SB3
user applies it, and what a checkpoint keeps of it.

The paper feeds PPO the raw observation and reward (`NORMALIZATIONS[0]`).
Raw, the 24 joint velocities (|3.6| rad/s on average under random actions,
up to 20) carry 99 % of the observation's variance and the DLO's positions
(within about 1 m) almost none, and two -100 steps carry most of a rollout's
reward variance. `VecNormalize` scales each observation element by its
running mean and standard deviation, and the reward by the running standard
deviation of the discounted return.

A checkpoint stores the running statistics (`state`); the policies read from
it (agents.evaluate, agents.render, `--resume`, the shipped policies)
normalize their observations with them (`normalizer`), frozen.
"""

import numpy as np
from stable_baselines3.common import vec_env

from . import configs

NORMALIZATIONS = configs.NORMALIZATIONS  # 'none': the paper's setting.
CLIP = 10.0  # VecNormalize's default clip_obs and clip_reward.
EPSILON = 1e-8  # VecNormalize's default epsilon.


def check(mode):
  if mode not in NORMALIZATIONS:
    raise ValueError(f'The normalization must be one of {NORMALIZATIONS}, '
                     f'got {mode!r}.')
  return mode


def wrap(env, mode, gamma):
  """`env` (a VecEnv) wrapped in `VecNormalize` as `mode` asks (`env`
  itself for 'none'); `gamma`: the PPO discount, which the reward's
  running return uses."""
  if check(mode) == 'none':
    return env
  return vec_env.VecNormalize(
      env, norm_obs=True, norm_reward=mode == 'observation_and_reward',
      clip_obs=CLIP, clip_reward=CLIP, gamma=gamma, epsilon=EPSILON)


def inner(env):
  """The VecEnv inside a `VecNormalize` (else `env`)."""
  return env.venv if isinstance(env, vec_env.VecNormalize) else env


def state(env):
  """What a checkpoint keeps of `env`'s normalization: None without one,
  else its running statistics (plain arrays and floats)."""
  if not isinstance(env, vec_env.VecNormalize):
    return None
  return dict(obs_mean=np.array(env.obs_rms.mean),
              obs_var=np.array(env.obs_rms.var),
              obs_count=float(env.obs_rms.count),
              norm_reward=bool(env.norm_reward),
              ret_mean=np.array(env.ret_rms.mean),
              ret_var=np.array(env.ret_rms.var),
              ret_count=float(env.ret_rms.count),
              returns=np.array(env.returns))


def restore(env, saved):
  """Puts `saved` (`state`'s) back into `env`; a ValueError when one of
  the two has a normalization and the other not."""
  if (saved is None) != (not isinstance(env, vec_env.VecNormalize)):
    raise ValueError('The checkpoint and the run disagree on normalization.')
  if saved is None:
    return
  env.obs_rms.mean, env.obs_rms.var = saved['obs_mean'], saved['obs_var']
  env.obs_rms.count = saved['obs_count']
  env.ret_rms.mean, env.ret_rms.var = saved['ret_mean'], saved['ret_var']
  env.ret_rms.count = saved['ret_count']
  env.returns = saved['returns']


def normalizer(saved):
  """observation -> what the policy of a checkpoint with normalization
  `saved` (`state`'s, or None) sees: VecNormalize's `normalize_obs` with
  the statistics frozen; the identity without one."""
  if saved is None:
    return lambda observation: observation
  mean = saved['obs_mean']
  scale = np.sqrt(saved['obs_var'] + EPSILON)
  return lambda observation: np.clip((observation - mean) / scale, -CLIP,
                                     CLIP).astype(np.float32)
