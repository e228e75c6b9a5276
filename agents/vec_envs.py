"""The training and evaluation environments, and vector environments of
them: `make_vec_env`, with SubprocVecEnv workers pinned one per core.
"""

import functools
import os

from stable_baselines3.common import env_util
from stable_baselines3.common import vec_env

from dexdlo_suite import gym_env


def make_env(task, task_kwargs=None, max_episode_steps=None):
  """The training/evaluation environment (module-level: picklable)."""
  return gym_env.make_env(task, task_kwargs=task_kwargs,
                          max_episode_steps=max_episode_steps)


def env_factory(task, task_kwargs=None, max_episode_steps=None):
  return functools.partial(make_env, task, task_kwargs, max_episode_steps)


def _pinned(env_fn, cpu):
  """In a SubprocVecEnv worker: pins the process to `cpu`, then builds."""
  os.sched_setaffinity(0, {cpu})
  return env_fn()


def worker_cpus(n_envs):
  """The core each of `n_envs` workers runs on: worker i on the i-th core
  (mod their number) of those this process may use (`sched_getaffinity`)."""
  cpus = sorted(os.sched_getaffinity(0))
  return [cpus[i % len(cpus)] for i in range(n_envs)]


class PinnedSubprocVecEnv(vec_env.SubprocVecEnv):
  """SB3's SubprocVecEnv with worker i pinned to core `worker_cpus(n)[i]`
  (nothing else differs). Unpinned, the scheduler moves the workers between
  cores, each move leaving the physics' data in the other core's cache: on
  the 2-core build machine, 2 pinned workers gave 1.64-1.85x the throughput
  of 1 where unpinned ones gave 1.50-1.65x (BUILD_NOTES.md,
  "SubprocVecEnv")."""

  def __init__(self, env_fns, start_method=None):
    cpus = worker_cpus(len(env_fns))
    super().__init__([functools.partial(_pinned, fn, cpu)
                      for fn, cpu in zip(env_fns, cpus)], start_method)


def make_vec_env(factory, n_envs, seed, pin_workers=True):
  """`n_envs` Monitor-wrapped environments from `factory`, seeded from
  `seed` as SB3's `make_vec_env` seeds them: a DummyVecEnv for one, else a
  SubprocVecEnv, its workers pinned one per core (`PinnedSubprocVecEnv`)
  unless `pin_workers` is False."""
  if n_envs == 1:
    cls = vec_env.DummyVecEnv
  else:
    cls = PinnedSubprocVecEnv if pin_workers else vec_env.SubprocVecEnv
  return env_util.make_vec_env(factory, n_envs=n_envs, seed=seed,
                               vec_env_cls=cls)
