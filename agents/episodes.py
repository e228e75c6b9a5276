"""Episodes and the policies that run them.

- `run_episodes` runs a policy on a `DexDLOEnv`; `summarize_episodes`
  reduces the episodes to rates and means.
- Policies to run (agents.evaluate, agents.tsne): `load_policy` (a
  checkpoint or `pretrained:<task>`) and `policy_env`, the environment its
  evaluation runs on; agents.render runs a checkpoint on a composer
  environment (`policy_from_checkpoint`).
"""

import collections
import typing

import numpy as np
import torch

from dexdlo_suite import gym_env
from dexdlo_suite.tasks import base as tasks_base

from . import checkpoints
from . import normalization
from . import policies
from . import ppo
from . import vec_envs

CONTROL_TIMESTEP = tasks_base.CONTROL_TIMESTEP  # s per control step.


def run_episodes(env, predict, episodes, seed=None, on_episode=None):
  """Runs `episodes` episodes of `predict` on a `DexDLOEnv`.

  Args:
    env: a `gym_env.DexDLOEnv`.
    predict: maps a (stacked) observation to a normalized action.
    episodes: number of episodes.
    seed: seeds the first reset (None: continue the env's random state).
    on_episode: if given, called with each episode's dict when it ends.

  Returns:
    A list of dicts, one per episode: reward, length (control steps),
    success, failure, failure_reason, truncated, time_to_success_s (None
    unless success), and the true distance of X to G at the start and the
    end, with their difference, distance_moved_m (m; positive: toward G).
  """
  results = []
  for index in range(episodes):
    observation, info = env.reset(seed=seed if index == 0 else None)
    start_distance = info['goal_distance']
    total, length = 0.0, 0
    while True:
      observation, reward, terminated, truncated, info = env.step(
          predict(observation))
      total += reward
      length += 1
      if terminated or truncated:
        break
    success = bool(info['is_success'])
    results.append(dict(
        reward=total, length=length, success=success,
        failure=bool(info['is_failure']),
        failure_reason=info['failure_reason'], truncated=bool(truncated),
        time_to_success_s=length * CONTROL_TIMESTEP if success else None,
        start_distance_m=start_distance, end_distance_m=info['goal_distance'],
        distance_moved_m=start_distance - info['goal_distance']))
    if on_episode is not None:
      on_episode(results[-1])
  return results


# How an episode can end, in the order summaries list them: success, a
# failure reason (`rewards.StepStatus.failure_reason`), or the step limit.
OUTCOMES = ('success', 'dropped', 'disabled_too_long', 'physics_divergence',
            'step_limit')


def episode_outcome(result):
  """How an episode ended, one of `OUTCOMES`."""
  if result['success']:
    return 'success'
  if result['failure']:
    return result['failure_reason']
  return 'step_limit'


def summarize_episodes(results):
  """Success rate, mean/std reward, mean length, mean time to success,
  mean distance X moved toward G (all episodes, and the successful ones),
  and `outcomes`: how many episodes ended each way (`episode_outcome`)."""
  nan = float('nan')
  if not results:
    return dict(episodes=0, success_rate=nan, mean_reward=nan,
                std_reward=nan, mean_length=nan, mean_time_to_success_s=nan,
                mean_distance_moved_m=nan,
                mean_distance_moved_in_success_m=nan, outcomes={})
  outcomes = collections.Counter(episode_outcome(r) for r in results)
  rewards = np.array([r['reward'] for r in results])
  times = [r['time_to_success_s'] for r in results if r['success']]
  return dict(
      episodes=len(results),
      success_rate=float(np.mean([r['success'] for r in results])),
      mean_reward=float(rewards.mean()),
      std_reward=float(rewards.std()),
      mean_length=float(np.mean([r['length'] for r in results])),
      mean_time_to_success_s=float(np.mean(times)) if times else nan,
      mean_distance_moved_m=float(np.mean(
          [r['distance_moved_m'] for r in results])),
      mean_distance_moved_in_success_m=float(np.mean(
          [r['distance_moved_m'] for r in results if r['success']]))
      if times else nan,
      outcomes={o: outcomes[o] for o in sorted(
          outcomes, key=lambda o: OUTCOMES.index(o) if o in OUTCOMES
          else len(OUTCOMES))})


def policy_from_checkpoint(path, dm_env):
  """A `TimeStep -> joint targets` callable running a PPO checkpoint on a
  DexDLO composer environment (deterministic actions, the adapter's frame
  stack and action scaling). `path`: a checkpoint file or a log directory."""
  path = checkpoints.resolve_checkpoint(path)
  return gym_env.DmEnvPolicy(dm_env, checkpoint_predict(
      checkpoints.load_ppo(path, device='cpu'),
      checkpoints.load_training_state(path)))


def checkpoint_predict(model, state, sampled=False, seed=None):
  """A checkpoint's policy: its observation normalization
  (`agents.normalization`), then the actor's mean action, or with `sampled`
  an action drawn as in training (from torch's global generator, or from
  colored noise seeded with `seed` where the run's noise was colored)."""
  normalize = normalization.normalizer(state.get('normalization'))
  if sampled and model.noise_color is not None:
    model.policy.noise = model.colored_noise(1, seed)
  return lambda o: model.predict(normalize(o), deterministic=not sampled)[0]


class Policy(typing.NamedTuple):
  """A policy to run (`load_policy`): `predict` maps a stacked observation
  to a normalized action; `task`, `task_kwargs` and `max_episode_steps`
  are those it was trained with; `curriculum_state` the level its run
  reached; `source` the checkpoint path or `pretrained:<task>`; `step` its
  training step."""
  predict: typing.Callable
  task: str
  task_kwargs: dict
  max_episode_steps: typing.Optional[int]
  curriculum_state: typing.Any
  source: str
  step: int


def load_checkpoint_policy(path, torch_threads=None, sampled=False,
                           seed=None):
  """A checkpoint zip's deterministic policy (its mean action; with
  `sampled`, its training distribution's draws, colored noise seeded with
  `seed`), run with `torch_threads`
  CPU threads (None or 0: one per core, the fastest for one process alone;
  1 when several share the cores)."""
  torch.set_num_threads(ppo.rollout_threads(torch_threads, n_envs=1))
  state = checkpoints.load_training_state(path)
  model = checkpoints.load_ppo(path, device='cpu')
  config = state['config']
  return Policy(checkpoint_predict(model, state, sampled, seed), config.task,
                config.task_kwargs, config.max_episode_steps,
                state['rng']['curricula'][0], path, state['step'])


def load_pretrained_policy(name):
  """A shipped policy, `pretrained:<task>` (agents.policies)."""
  policy = policies.load(name)
  metadata = policy.metadata
  return Policy(policy, policy.task, metadata['task_kwargs'],
                metadata['max_episode_steps'], metadata['curriculum_state'],
                policies.PREFIX + policy.task, metadata['step'])


def load_policy(name):
  """`pretrained:<task>`, a checkpoint zip or a training log directory (its
  newest checkpoint), as `Policy`."""
  if name.startswith(policies.PREFIX):
    return load_pretrained_policy(name)
  return load_checkpoint_policy(checkpoints.resolve_checkpoint(name))


def policy_env(policy, initial_successes=None, max_episode_steps=None):
  """The environment `policy` (a `Policy`) is evaluated on: its task with
  its training kwargs, at `initial_successes` when given, else at the
  curriculum level its run reached; its episode limit unless
  `max_episode_steps` overrides it. Returns (env, task_kwargs,
  initial_successes used, episode limit)."""
  task_kwargs = dict(policy.task_kwargs)
  if initial_successes is not None:
    task_kwargs['initial_successes'] = initial_successes
  limit = max_episode_steps or policy.max_episode_steps
  env = vec_envs.make_env(policy.task, task_kwargs, limit)
  if initial_successes is None:
    env.set_curriculum_state(policy.curriculum_state)
  return env, task_kwargs, initial_successes, limit
