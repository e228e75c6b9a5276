"""Open-loop periodic hand gaits: what one is, how to play one, and the
cross-entropy search that finds one (`find`: the library part of
`agents.gait_search`).

A gait drives every actuator with a sinusoid of one shared frequency: the
target, in the actuator's range normalised to [-1, 1], is
mean + amplitude * sin(2 pi f t + phase), clipped to [-1, 1], where t is the
control step count times the control timestep.

`assets/gaits.json` holds the grab gaits that `agents.gait_search` found
with its defaults and the pull gait of `make pull-gait` (`load`);
`agents.train --warm_start` clones one into PPO's actor
(`agents.warm_start`).
"""

import json
import os

import numpy as np

from dexdlo_suite import suite
from dexdlo_suite.hands import shadow_hand_constants as hand_consts
from dexdlo_suite.tasks import actions as task_actions

from . import common

MIN_FREQUENCY_HZ = 1.0
MAX_FREQUENCY_HZ = 5.0
# The search distribution's std: the elite's plus this much after each
# iteration, so that it never collapses.
_MIN_STD = 0.1


SHIPPED_GAITS = 'gaits.json'


def load(path=None):
  """Gaits by task name from a JSON file as `agents.gait_search --output`
  writes it (default: the shipped `assets/gaits.json`)."""
  with open(path or common.asset_path(SHIPPED_GAITS)) as file:
    return json.load(file)


def check_gait(task, path):
  """The gait for `task` in the gaits file `path` (None: the shipped one),
  or a ValueError that says which tasks the file has."""
  available = load(path)
  if task not in available:
    raise ValueError(
        f'{path or "the shipped gaits file"} has no gait for {task!r}; it '
        f'has: {", ".join(sorted(available)) or "none"} (find one with '
        f'python -m agents.gait_search --task={task} --output=<file>).')
  return available[task]


def check_plays_on(task):
  """`task` (a composer task), or a ValueError when its action is not the
  joint targets a gait is made of."""
  action, targets = task.config.action, task_actions.ACTIONS[0]
  if action != targets:
    raise ValueError(
        f'A gait is a sequence of joint targets; this task\'s action is '
        f'{action!r} (config_overrides action): play gaits on tasks whose '
        f'action is {targets!r}.')
  return task


def normalized_gait_action(gait, step, control_timestep):
  """The joint targets of `gait` at control step `step`, in the actuators'
  ranges normalised to [-1, 1] (the Gymnasium adapter's actions)."""
  names = hand_consts.ACTUATOR_NAMES
  mean, amplitude, phase = (np.array([gait[key][name] for name in names])
                            for key in ('mean', 'amplitude', 'phase_rad'))
  t = step * control_timestep
  return np.clip(
      mean + amplitude * np.sin(2 * np.pi * gait['frequency_hz'] * t + phase),
      -1.0, 1.0)


def gait_action(action_spec, gait, step, control_timestep):
  """The joint targets of `gait` at control step `step`, in the actuators'
  units (see module doc)."""
  unit = normalized_gait_action(gait, step, control_timestep)
  low, high = action_spec.minimum, action_spec.maximum
  return (high + low) / 2 + unit * (high - low) / 2


def gait_from_parameters(theta):
  """A gait from the search's unconstrained 61 numbers."""
  names = hand_consts.ACTUATOR_NAMES
  n = len(names)
  frequency = MIN_FREQUENCY_HZ + (MAX_FREQUENCY_HZ - MIN_FREQUENCY_HZ) / (
      1.0 + np.exp(-theta[-1]))
  return {
      'mean': dict(zip(names, np.tanh(theta[:n]).tolist())),
      'amplitude': dict(zip(names, np.abs(np.tanh(theta[n:2 * n])).tolist())),
      'phase_rad': dict(zip(names, theta[2 * n:3 * n].tolist())),
      'frequency_hz': float(frequency),
  }


def parameters_from_gait(gait):
  """The search's 61 numbers of `gait` (the inverse of
  `gait_from_parameters`; means and amplitudes at +-1 map to +-3)."""
  names = hand_consts.ACTUATOR_NAMES
  unit = lambda key: np.arctanh(np.clip(
      [gait[key][name] for name in names], -0.995, 0.995))
  fraction = np.clip((gait['frequency_hz'] - MIN_FREQUENCY_HZ)
                     / (MAX_FREQUENCY_HZ - MIN_FREQUENCY_HZ), 1e-3, 1 - 1e-3)
  return np.concatenate([
      unit('mean'), unit('amplitude'),
      [gait['phase_rad'][name] for name in names],
      [np.log(fraction / (1.0 - fraction))]])


def play(env, gait, max_steps=None):
  """One episode of `gait`: its return, steps, success and failure."""
  task = check_plays_on(env.task)
  timestep = env.reset()
  episode_return, step = 0.0, 0
  while not timestep.last() and (max_steps is None or step < max_steps):
    timestep = env.step(gait_action(env.action_spec(), gait, step,
                                    env.control_timestep()))
    episode_return += timestep.reward
    step += 1
  return dict(episode_return=episode_return, steps=step,
              success=task.success, failure=task.failure_reason)


def search(env, random_state, iterations, population, elite, episode_steps,
           log=print, start=None, start_std=1.0):
  """The cross-entropy method over gait parameters; the best gait found
  and its search result. The search distribution starts at N(0, 1), or
  around the gait `start` with std `start_std`."""
  dim = 3 * hand_consts.NUM_ACTUATORS + 1
  mean = np.zeros(dim) if start is None else parameters_from_gait(start)
  std = np.full(dim, 1.0 if start is None else start_std)
  best = None
  for iteration in range(iterations):
    thetas = mean + std * random_state.standard_normal((population, dim))
    results = [play(env, gait_from_parameters(theta), episode_steps)
               for theta in thetas]
    returns = np.array([r['episode_return'] for r in results])
    order = np.argsort(-returns)
    if best is None or returns[order[0]] > best[1]['episode_return']:
      best = (gait_from_parameters(thetas[order[0]]), results[order[0]])
    elites = thetas[order[:elite]]
    mean, std = elites.mean(axis=0), elites.std(axis=0) + _MIN_STD
    log(f'iteration {iteration}: best return {returns[order[0]]:.1f}, '
        f'elite mean {returns[order[:elite]].mean():.1f}, best so far '
        f'{best[1]}')
  return best



def find(task, task_kwargs, seed, iterations, population, elite,
         episode_steps, evaluate_episodes, start=None, start_gaits=None,
         start_std=0.3, output=None, log=print):
  """agents.gait_search: `search`es a gait for `task` with `task_kwargs`
  and without randomization, plays it on a full episode and on
  `evaluate_episodes` episodes at full randomization (1000 initial
  successes), and merges it into the gaits file `output` under the task's
  name. `start`: a task whose gait in `start_gaits` (None: the shipped
  file) the search starts around. Returns the gait."""
  if elite > population:
    raise common.UsageError(f'--elite ({elite}) must be at most '
                            f'--population ({population}).')
  for key in ('randomize', 'initial_successes'):
    if key in task_kwargs:
      raise common.UsageError(
          f'--task_kwargs may not set {key!r}: the search runs without '
          'randomization and the evaluation at 1000 initial successes.')
  common.check_task(task, task_kwargs)
  env = suite.load('dexdlo', task,
                   task_kwargs=dict(task_kwargs, randomize=False),
                   environment_kwargs={'random_state': seed})
  start_gait = None
  if start:
    try:
      start_gait = check_gait(start, start_gaits)
    except ValueError as error:
      raise common.UsageError(f'--start: {error}') from None
  gait, result = search(env, np.random.default_rng(seed), iterations,
                        population, elite, episode_steps, log=log,
                        start=start_gait, start_std=start_std)
  log(f'best gait, {episode_steps} steps without randomization: {result}')
  log(f'full episode: {play(env, gait)}')
  if evaluate_episodes:
    randomized = suite.load(
        'dexdlo', task, task_kwargs=dict(task_kwargs, initial_successes=1000),
        environment_kwargs={'random_state': seed})
    results = [play(randomized, gait) for _ in range(evaluate_episodes)]
    successes = sum(r['success'] for r in results)
    log(f'full randomization: {successes} of {len(results)} episodes '
        f'succeed; {results}')
  if output:
    found = load(output) if os.path.exists(output) else {}
    found[task] = gait
    with open(output, 'w') as file:
      json.dump(found, file, indent=1)
    log(f'Wrote {output}')
  return gait
