"""What a task reading does before any training: the shares of steps in the
controlled and disabled states, how often and how early the DLO is first
controlled, and how far X moves, under fixed kinds of action (the library
part of `agents.probe`).

Action sources (`SOURCES`):
- 'random': joint targets drawn uniformly from the actuators' ranges at
  every step;
- 'mid': every target at the middle of its range (SB3's initial
  deterministic policy: its mean action is about 0, the middle of the range);
- 'gait': the task's shipped hand gait (assets/gaits.json);
- 'initial_policy': a new SB3 PPO actor of the paper's network, seeded,
  sampling its actions as it does in the first rollout.
"""

import dataclasses
import math

import numpy as np

from . import experiments
from . import gaits
from . import ppo
from . import vec_envs

SOURCES = ('random', 'mid', 'gait', 'initial_policy')
# The readings a probe compares: the task's defaults, each reading alone
# (experiments.TASK_READINGS) and all of them.
PAPER = 'paper'
ALL_READINGS = 'readings'


def reading_names():
  return (PAPER, *experiments.TASK_READINGS, ALL_READINGS)


def reading_overrides(name):
  """The `config_overrides` of reading `name` (`reading_names`)."""
  if name not in reading_names():
    raise ValueError(f'Unknown reading {name!r}; valid: '
                     f'{", ".join(reading_names())}.')
  names = (() if name == PAPER else tuple(experiments.TASK_READINGS)
           if name == ALL_READINGS else (name,))
  condition = experiments.combination(*names) if names else None
  return (dict(condition.task_kwargs.get('config_overrides', {}))
          if condition else {})


@dataclasses.dataclass
class ProbeResult:
  reading: str
  source: str
  episodes: int
  steps: int  # control steps, all episodes.
  controlled_share: float  # of the steps.
  disabled_share: float
  capture_rate: float  # episodes with at least one controlled step.
  median_first_controlled_step: float  # over the captured episodes.
  mean_distance_moved_m: float  # toward G, first step to last.
  failures: dict  # failure reason -> episodes.


def _actor(env, seed, source, task):
  """`observation, step -> normalized action` of `source`."""
  random_state = np.random.RandomState(seed)
  size = env.action_space.shape
  if source == 'random':
    return lambda observation, step: random_state.uniform(-1.0, 1.0, size)
  if source == 'mid':
    return lambda observation, step: np.zeros(size)
  if source == 'gait':
    gait = gaits.check_gait(task, None)
    timestep = env.dm_env.control_timestep()
    return lambda observation, step: gaits.normalized_gait_action(
        gait, step, timestep)
  if source == 'initial_policy':
    model = ppo.make_ppo(env, seed=seed)
    return lambda observation, step: model.predict(observation)[0]
  raise ValueError(f'Unknown source {source!r}; valid: {", ".join(SOURCES)}.')


def probe(task, reading, source, episodes, max_steps, seed=0):
  """`episodes` episodes of at most `max_steps` control steps of `source`
  on `task` with reading `reading` (no randomization: the curriculum's
  start); returns a `ProbeResult`."""
  env = vec_envs.make_env(
      task, dict(config_overrides=reading_overrides(reading)), max_steps)
  act = _actor(env, seed, source, task)
  steps = controlled = disabled = captured = 0
  first_steps, moved, failures = [], [], {}
  for episode in range(episodes):
    observation, info = env.reset(seed=seed + episode)
    start, first = info['goal_distance'], None
    for step in range(max_steps):
      observation, _, terminated, truncated, info = env.step(
          act(observation, step))
      steps += 1
      controlled += info['controlled']
      disabled += info['disabled']
      if info['controlled'] and first is None:
        first = step
      if terminated or truncated:
        break
    if first is not None:
      captured += 1
      first_steps.append(first)
    moved.append(start - info['goal_distance'])
    if info['failure_reason']:
      failures[info['failure_reason']] = failures.get(
          info['failure_reason'], 0) + 1
  env.close()
  return ProbeResult(
      reading=reading, source=source, episodes=episodes, steps=steps,
      controlled_share=controlled / steps, disabled_share=disabled / steps,
      capture_rate=captured / episodes,
      median_first_controlled_step=(float(np.median(first_steps))
                                    if first_steps else math.nan),
      mean_distance_moved_m=float(np.mean(moved)), failures=failures)
