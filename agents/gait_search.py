r"""Search for an open-loop periodic hand gait that solves a task.

  python -m agents.gait_search --task=grab_right --output=gaits.json

A gait drives every actuator with a sinusoid of one shared frequency: the
target, in the actuator's range normalised to [-1, 1], is
mean + amplitude * sin(2 pi f t + phase), clipped to [-1, 1], where t is the
control step count times the control timestep. The cross-entropy method
searches the 61 numbers (20 means, amplitudes and phases, and f in 1-5 Hz)
for the highest return under the task's own reward, on the task without
randomization; the best gait is then played on `--evaluate_episodes`
episodes at full randomization (1000 initial successes).

No learning and no feedback: what a gait achieves is a reference point for
what a policy must at least do, and proof that the hand alone -- without
external forces -- can solve the task. `tests/data/hand_gaits.json` holds
the grab gaits this search found with its defaults.
"""

import json
import os

from absl import app
from absl import flags
import numpy as np

from dexdlo_suite import suite
from dexdlo_suite.hands import shadow_hand_constants as hand_consts

_TASK = flags.DEFINE_enum('task', None, suite.TASK_NAMES,
                          'Task to search a gait for.')
_ITERATIONS = flags.DEFINE_integer('iterations', 15, 'Cross-entropy '
                                   'iterations.', lower_bound=1)
_POPULATION = flags.DEFINE_integer('population', 24, 'Gaits tried per '
                                   'iteration.', lower_bound=2)
_ELITE = flags.DEFINE_integer('elite', 5, 'Best gaits of an iteration that '
                              'the next one is drawn around.', lower_bound=1)
_EPISODE_STEPS = flags.DEFINE_integer(
    'episode_steps', 500, 'Control steps each gait is played for during '
    'the search (the episode may end sooner).', lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the search.')
_EVALUATE_EPISODES = flags.DEFINE_integer(
    'evaluate_episodes', 10, 'Full-length episodes at full randomization '
    'that the best gait is played on.', lower_bound=0)
_OUTPUT = flags.DEFINE_string('output', None, 'JSON file to write the best '
                              'gait to, under the task\'s name (merged into '
                              'the file if it exists).')

MIN_FREQUENCY_HZ = 1.0
MAX_FREQUENCY_HZ = 5.0
# The search distribution: N(0, 1) at the start, and the elite's std plus
# this much after each iteration, so that it never collapses.
_MIN_STD = 0.1


def gait_action(action_spec, gait, step, control_timestep):
  """The joint targets of `gait` at control step `step` (see module doc)."""
  names = hand_consts.ACTUATOR_NAMES
  mean, amplitude, phase = (np.array([gait[key][name] for name in names])
                            for key in ('mean', 'amplitude', 'phase_rad'))
  t = step * control_timestep
  unit = np.clip(
      mean + amplitude * np.sin(2 * np.pi * gait['frequency_hz'] * t + phase),
      -1.0, 1.0)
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


def play(env, gait, max_steps=None):
  """One episode of `gait`: its return, steps, success and failure."""
  timestep = env.reset()
  task = env.task
  episode_return, step = 0.0, 0
  while not timestep.last() and (max_steps is None or step < max_steps):
    timestep = env.step(gait_action(env.action_spec(), gait, step,
                                    env.control_timestep()))
    episode_return += timestep.reward
    step += 1
  return dict(episode_return=episode_return, steps=step,
              success=task.success, failure=task.failure_reason)


def search(env, random_state, iterations, population, elite, episode_steps,
           log=print):
  """The cross-entropy method over gait parameters; the best gait found
  and its search result."""
  dim = 3 * hand_consts.NUM_ACTUATORS + 1
  mean, std = np.zeros(dim), np.ones(dim)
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


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  if _ELITE.value > _POPULATION.value:
    raise app.UsageError(f'--elite ({_ELITE.value}) must be at most '
                         f'--population ({_POPULATION.value}).')
  env = suite.load('dexdlo', _TASK.value, task_kwargs={'randomize': False},
                   environment_kwargs={'random_state': _SEED.value})
  gait, result = search(env, np.random.default_rng(_SEED.value),
                        _ITERATIONS.value, _POPULATION.value, _ELITE.value,
                        _EPISODE_STEPS.value)
  print(f'best gait, {_EPISODE_STEPS.value} steps without randomization: '
        f'{result}')
  print(f'full episode: {play(env, gait)}')
  if _EVALUATE_EPISODES.value:
    randomized = suite.load(
        'dexdlo', _TASK.value, task_kwargs={'initial_successes': 1000},
        environment_kwargs={'random_state': _SEED.value})
    results = [play(randomized, gait)
               for _ in range(_EVALUATE_EPISODES.value)]
    successes = sum(r['success'] for r in results)
    print(f'full randomization: {successes} of {len(results)} episodes '
          f'succeed; {results}')
  if _OUTPUT.value:
    gaits = {}
    if os.path.exists(_OUTPUT.value):
      with open(_OUTPUT.value) as f:
        gaits = json.load(f)
    gaits[_TASK.value] = gait
    with open(_OUTPUT.value, 'w') as f:
      json.dump(gaits, f, indent=1)
    print(f'Wrote {_OUTPUT.value}')


def run():
  """`python -m agents.gait_search`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('task')
  run_main(main)


if __name__ == '__main__':
  run()
