r"""Speed benchmark of the DexDLO tasks: where a control step's time goes.

For each task, under uniformly random valid actions (joint targets drawn in
the actuators' control ranges; the task then applies its 0.4 rad limit):

- `env_steps_per_s`: control steps per second of `composer.Environment.step`
  (resets excluded; they are timed on their own);
- `physics_steps_per_s`: the physics ceiling, `mujoco.mj_step` x 5 substeps on
  the very model the environment compiled, replayed from the states the
  environment visited (qpos, qvel, act, ctrl, warm start), interleaved block
  by block with the environment run so that both see the same machine load;
- `overhead`: (env time - physics time) / physics time, everything that is not
  physics (composer, observables, reward, contact-state tests, distances);
- `gym_steps_per_s`: the Gymnasium adapter with the 4-frame stack
  (`dexdlo_suite.gym_env.make_env`);
- `reset_ms` and `reset_recompile_ms`: `env.reset()` without and with a model
  recompile (`recompile_mjcf_every_episode=True`); `reset_new_dlo_ms` and
  `reset_new_dlo_recompile_ms`: with a new DLO every episode, the model
  updated in place or recompiled (`recompile_mjcf_every_episode=True`);
- `peak_rss_mb` (one environment in a fresh process, VmHWM) and
  `env_rss_mb` (that minus the same process right after its imports);
- `vec_steps_per_s[n]` for `--n_envs` in SB3's SubprocVecEnv, its workers
  pinned one per core as `agents.train` runs them (`--pin_workers`; median of
  `--vec_rounds` blocks, the sizes interleaved), and the scaling: the median
  over rounds of the largest size's throughput over one environment's, with
  a distribution-free 95 % interval of that median (`median_interval`);
- `--profile`: cProfile's top functions of a separate run;
- `ppo` (`--ppo`, on the first task): one SB3 PPO iteration's rollout and
  update times as `agents.train` runs them, projected to 1e6 steps.

  MENAGERIE_ROOT=/work/shared/menagerie MUJOCO_GL=egl PYTHONPATH=. \
    python -m agents.benchmark --tasks=grab_right --steps=2000 \
    --output=/tmp/benchmark.json

Timings are wall-clock (`time.perf_counter`); on a shared machine they are
noisy: compare figures from one run, and rerun on a quiet machine for
absolute numbers.
"""

import cProfile
import functools
import json
import math
import os
import platform
import pstats
import subprocess
import sys
import time

from absl import app
from absl import flags
import numpy as np

from dexdlo_suite import suite

from . import defaults

# mujoco is imported where it is used, not here: with a MUJOCO_GL it
# refuses, its import raises, and run_main reports that as one line only
# once main runs.

_TASKS = flags.DEFINE_list('tasks', list(suite.TASK_NAMES),
                           f'Tasks to benchmark, from {suite.TASK_NAMES}.')
_STEPS = flags.DEFINE_integer('steps', 1000, 'Control steps timed per task.',
                              lower_bound=10)
_BLOCK = flags.DEFINE_integer(
    'block', 100, 'Control steps per interleaved environment/physics block.',
    lower_bound=1)
_N_ENVS = flags.DEFINE_list('n_envs', ['1', '2'],
                            'SubprocVecEnv sizes to measure (empty: skip).')
_VEC_STEPS = flags.DEFINE_integer(
    'vec_steps', 300, 'Vector-env steps per SubprocVecEnv size, split into '
    '--vec_rounds interleaved blocks (the README figures use 4000).',
    lower_bound=10)
_VEC_ROUNDS = flags.DEFINE_integer(
    'vec_rounds', 5, 'Interleaved rounds that --vec_steps is split into.',
    lower_bound=1)
_PIN_WORKERS = flags.DEFINE_boolean(
    'pin_workers', True, 'Pin SubprocVecEnv worker i to the i-th core, as '
    'agents.train does (False: SB3\'s plain SubprocVecEnv).')
_RESETS = flags.DEFINE_integer('resets', 5, 'Resets timed per kind.',
                               lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Environment and action seed.')
_MEMORY = flags.DEFINE_boolean('memory', True,
                               'Measure peak memory in a fresh process.')
_PROFILE = flags.DEFINE_boolean('profile', False,
                                'Also print cProfile\'s top functions.')
_PPO = flags.DEFINE_boolean(
    'ppo', False, 'Also time one SB3 PPO iteration (2048 steps, paper '
    'network) on the first task and project 1e6 steps.')
_TORCH_THREADS = flags.DEFINE_integer(
    'torch_threads', None, 'torch threads of --ppo\'s rollout, as '
    'agents.train\'s flag of the same name (default: automatic).',
    lower_bound=0)
_UPDATE_THREADS = flags.DEFINE_integer(
    'update_threads', 0, 'torch threads of --ppo\'s update, as '
    'agents.train\'s flag (0: one per core).', lower_bound=0)
_OUTPUT = flags.DEFINE_string('output', None, 'Where to write the JSON.')

PHYSICS_SUBSTEPS = 5  # 10 ms control step / 2 ms physics step.
PPO_TOTAL_STEPS = defaults.TOTAL_STEPS  # the paper's training length.
PPO_N_STEPS = 2048  # SB3's default rollout length.


def random_actions(action_spec, random_state, num):
  return random_state.uniform(action_spec.minimum, action_spec.maximum,
                              size=(num,) + action_spec.shape)


def _snapshot(data):
  return (data.qpos.copy(), data.qvel.copy(), data.act.copy(),
          data.qacc_warmstart.copy())


def _replay(snapshots):
  """Seconds that mj_step x 5 takes from each (model, state, ctrl) snapshot.

  Each snapshot carries the model it was taken on: a reset may recompile
  (a new `env.physics`), and a state replays only on its own model."""
  import mujoco  # pylint: disable=g-import-not-at-top
  replay_data = {}
  for model, _, _ in snapshots:
    if id(model) not in replay_data:
      replay_data[id(model)] = mujoco.MjData(model)
  start = time.perf_counter()
  for model, (qpos, qvel, act, warmstart), ctrl in snapshots:
    data = replay_data[id(model)]
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    data.act[:] = act
    data.qacc_warmstart[:] = warmstart
    data.ctrl[:] = ctrl
    for _ in range(PHYSICS_SUBSTEPS):
      mujoco.mj_step(model, data)
  return time.perf_counter() - start


def measure_steps(env, actions, block):
  """Times env.step and the physics ceiling on the same states."""
  env.reset()
  env_seconds = physics_seconds = reset_seconds = 0.0
  episodes = 0
  block_ratios, block_env_rates, block_physics_rates = [], [], []
  for begin in range(0, len(actions), block):
    snapshots = []
    model, data = env.physics.model.ptr, env.physics.data.ptr
    block_env_seconds = 0.0
    for action in actions[begin:begin + block]:
      state = _snapshot(data)
      start = time.perf_counter()
      timestep = env.step(action)
      block_env_seconds += time.perf_counter() - start
      snapshots.append((model, state, data.ctrl.copy()))
      if timestep.last():
        start = time.perf_counter()
        env.reset()
        reset_seconds += time.perf_counter() - start
        episodes += 1
        model, data = env.physics.model.ptr, env.physics.data.ptr
    block_physics_seconds = _replay(snapshots)
    env_seconds += block_env_seconds
    physics_seconds += block_physics_seconds
    block_ratios.append(block_env_seconds / block_physics_seconds - 1)
    block_env_rates.append(len(snapshots) / block_env_seconds)
    block_physics_rates.append(len(snapshots) / block_physics_seconds)
  steps = len(actions)
  return {
      'steps': steps,
      'episodes_ended': episodes,
      'env_steps_per_s': steps / env_seconds,
      'physics_steps_per_s': steps / physics_seconds,
      'overhead': (env_seconds - physics_seconds) / physics_seconds,
      # Robust to a load that changes during the run: each block's env and
      # physics times are seconds apart.
      'overhead_median_block': float(np.median(block_ratios)),
      'env_steps_per_s_best_block': max(block_env_rates),
      'physics_steps_per_s_best_block': max(block_physics_rates),
      'reset_ms_in_run': (reset_seconds / episodes * 1e3 if episodes
                          else None),
  }


def measure_resets(task_name, seed, count):
  """Mean `env.reset()` time, ms: the model unchanged (`reset_ms`),
  recompiled every episode (`reset_recompile_ms`), and with a new DLO every
  episode (the curriculum at full ranges) updated in place
  (`reset_new_dlo_ms`) or recompiled (`reset_new_dlo_recompile_ms`)."""
  kinds = {
      'reset_ms': ({}, {}),
      'reset_recompile_ms': ({}, {'recompile_mjcf_every_episode': True}),
      'reset_new_dlo_ms': ({'initial_successes': 1000}, {}),
      'reset_new_dlo_recompile_ms': ({'initial_successes': 1000},
                                     {'recompile_mjcf_every_episode': True}),
  }
  result = {}
  for key, (task_kwargs, environment_kwargs) in kinds.items():
    env = suite.load('dexdlo', task_name, task_kwargs=task_kwargs,
                     environment_kwargs=dict(environment_kwargs,
                                             random_state=seed))
    env.reset()
    start = time.perf_counter()
    for _ in range(count):
      env.reset()
    result[key] = (time.perf_counter() - start) / count * 1e3
  return result


# ru_maxrss survives execve on Linux (a child reports its parent's peak if
# that was higher), so the child reads its own high-water mark, VmHWM.
_MEMORY_SCRIPT = """
import json, sys
import numpy as np
from dexdlo_suite import suite
# suite.load imports these (and MuJoCo) at the first load; they count as
# imports here, not as the environment's memory.
from dexdlo_suite import environment
from dexdlo_suite.tasks import bend, end_tip_control, grab, pull
def high_water_kb():
  with open('/proc/self/status') as status:
    for line in status:
      if line.startswith('VmHWM:'):
        return int(line.split()[1])
imported = high_water_kb()
if sys.argv[1] != '-':
  env = suite.load('dexdlo', sys.argv[1], environment_kwargs={'random_state': 0})
  env.reset()
  spec = env.action_spec()
  rng = np.random.RandomState(0)
  for _ in range(200):
    if env.step(rng.uniform(spec.minimum, spec.maximum)).last():
      env.reset()
print(json.dumps([imported, high_water_kb()]))
"""


def measure_memory(task_name):
  """Peak resident memory (MB, VmHWM) of a fresh process with one
  environment, and that minus the same process after its imports."""
  output = subprocess.run([sys.executable, '-c', _MEMORY_SCRIPT, task_name],
                          check=True, capture_output=True, text=True,
                          env=dict(os.environ)).stdout
  imported, peak = json.loads(output.strip().splitlines()[-1])
  return {'peak_rss_mb': peak / 1024, 'env_rss_mb': (peak - imported) / 1024}


def make_gym_env(task_name, seed):
  """The task's Gymnasium environment (picklable for SubprocVecEnv)."""
  from dexdlo_suite import gym_env  # pylint: disable=g-import-not-at-top
  return gym_env.make_env(task_name, environment_kwargs={'random_state': seed})


def median_interval(values, level=0.95):
  """A distribution-free confidence interval of the median of `values`:
  the order statistics (x_(k), x_(n+1-k)), 1-based, with k the largest
  index such that P(Binomial(n, 1/2) < k) <= (1 - level) / 2. The interval
  holds the true median with probability at least `level` for any continuous
  distribution of independent samples. None if `n` is too small."""
  x = np.sort(np.asarray(values, dtype=float))
  n = len(x)
  tail = (1.0 - level) / 2.0
  k, cdf = 0, 0.0
  while True:  # Stops at the first k with P(B <= k) > tail.
    cdf += math.comb(n, k) / 2 ** n  # exact integers: no overflow at n > 1023
    if cdf > tail:
      break
    k += 1
  if k == 0:
    return None
  return float(x[k - 1]), float(x[n - k])


def measure_gym(task_name, seed, steps):
  env = make_gym_env(task_name, seed)
  env.reset(seed=seed)
  rng = np.random.RandomState(seed)
  actions = rng.uniform(-1, 1, size=(steps,) + env.action_space.shape)
  elapsed = 0.0
  for action in actions:
    start = time.perf_counter()
    _, _, terminated, truncated, _ = env.step(action.astype(np.float32))
    elapsed += time.perf_counter() - start
    if terminated or truncated:
      env.reset()
  env.close()
  return steps / elapsed


def measure_vec(task_name, seed, sizes, steps, rounds, pin_workers=True):
  """SubprocVecEnv throughput (env steps/s, all envs together) per size.

  All vector envs are built first; then each round times a block of
  `steps // rounds` vector steps of every size in turn, so that each size
  sees the same machine load. Returns the median block per size, the median
  over rounds of the round's largest-to-1 ratio (paired within a round:
  drifts in the machine's speed cancel) and its 95 % interval
  (`median_interval`).
  """
  # pylint: disable=g-import-not-at-top
  from stable_baselines3.common import vec_env
  from . import vec_envs
  # pylint: enable=g-import-not-at-top
  cls = (vec_envs.pinned_subproc_vec_env() if pin_workers
         else vec_env.SubprocVecEnv)
  envs = {n: cls([functools.partial(make_gym_env, task_name, seed + i)
                  for i in range(n)]) for n in sizes}
  rng = np.random.RandomState(seed)
  block = max(1, steps // rounds)
  samples = {n: [] for n in sizes}
  try:
    for n, env in envs.items():
      env.reset()
      for _ in range(10):  # warm-up
        env.step(rng.uniform(-1, 1, size=(n,) + env.action_space.shape)
                 .astype(np.float32))
    for _ in range(rounds):
      for n, env in envs.items():
        actions = rng.uniform(-1, 1, size=(block, n) + env.action_space.shape)
        actions = actions.astype(np.float32)
        start = time.perf_counter()
        for action in actions:
          env.step(action)
        samples[n].append(n * block / (time.perf_counter() - start))
  finally:
    for env in envs.values():
      env.close()
  result = {'vec_steps_per_s': {n: float(np.median(samples[n])) for n in sizes},
            'vec_samples': samples}
  if 1 in sizes and len(sizes) > 1:
    ratios = np.array(samples[max(sizes)]) / np.array(samples[1])
    result['vec_scaling'] = float(np.median(ratios))
    result['vec_scaling_interval'] = median_interval(ratios)
  return result


def measure_ppo(task_name, seed, env_steps_per_s):
  """Times PPO iterations (rollout, then update) as agents.train runs them
  (agents.ppo, the same thread settings) and projects 1e6 steps from the
  second one (the first includes warm-up)."""
  # pylint: disable=g-import-not-at-top
  from stable_baselines3.common import callbacks
  from stable_baselines3.common import vec_env
  import torch
  from . import ppo
  # pylint: enable=g-import-not-at-top
  rollout_threads = ppo.rollout_threads(_TORCH_THREADS.value, n_envs=1)
  update_threads = ppo.update_threads(_UPDATE_THREADS.value)
  marks = []

  class Marks(callbacks.BaseCallback):

    def _on_rollout_start(self):
      torch.set_num_threads(rollout_threads)
      marks.append(time.perf_counter())

    def _on_rollout_end(self):
      torch.set_num_threads(update_threads)
      marks.append(time.perf_counter())

    def _on_step(self):
      return True

    def _on_training_end(self):
      marks.append(time.perf_counter())

  env = vec_env.DummyVecEnv([functools.partial(make_gym_env, task_name, seed)])
  model = ppo.make_ppo(env, seed=seed, n_steps=PPO_N_STEPS)
  model.learn(total_timesteps=2 * PPO_N_STEPS, callback=Marks())
  env.close()
  # marks: start, end of rollout 1, start, end of rollout 2, end.
  rollout = marks[3] - marks[2]
  update = marks[4] - marks[3]
  iterations = PPO_TOTAL_STEPS / PPO_N_STEPS
  return {
      'rollout_s_per_2048': rollout,
      'update_s_per_2048': update,
      'rollout_steps_per_s': PPO_N_STEPS / rollout,
      'projected_1e6_minutes_1env': iterations * (rollout + update) / 60,
      'projected_1e6_minutes_env_only': PPO_TOTAL_STEPS / env_steps_per_s / 60,
      'rollout_threads': rollout_threads,
      'update_threads': update_threads,
  }


def benchmark_task(task_name):
  seed = _SEED.value
  # At the default 0 successes the DLO's dimensions do not change (the
  # ranges widen from 10 successes on), so each replay snapshot's model is
  # the one it was taken on (`_replay`).
  env = suite.load('dexdlo', task_name,
                   environment_kwargs={'random_state': seed})
  actions = random_actions(env.action_spec(), np.random.RandomState(seed),
                           _STEPS.value)
  result = {'task': task_name}
  result.update(measure_steps(env, actions, _BLOCK.value))
  if _PROFILE.value:
    profiler = cProfile.Profile()
    env.reset()
    profiler.enable()
    for action in actions[:max(10, len(actions) // 2)]:
      if env.step(action).last():
        env.reset()
    profiler.disable()
    print(f'--- cProfile of {task_name} (tottime) ---')
    pstats.Stats(profiler).sort_stats('tottime').print_stats(20)
  result['gym_steps_per_s'] = measure_gym(task_name, seed,
                                          max(10, _STEPS.value // 2))
  result.update(measure_resets(task_name, seed, _RESETS.value))
  if _MEMORY.value:
    result.update(measure_memory(task_name))
  sizes = sorted({int(x) for x in _N_ENVS.value})
  if sizes:
    result.update(measure_vec(task_name, seed, sizes, _VEC_STEPS.value,
                              _VEC_ROUNDS.value, _PIN_WORKERS.value))
  else:
    result['vec_steps_per_s'] = {}
  return result


def format_table(results):
  columns = [
      ('task', 'task', '{}'),
      ('env steps/s', 'env_steps_per_s', '{:.0f}'),
      ('physics steps/s', 'physics_steps_per_s', '{:.0f}'),
      ('overhead', 'overhead', '{:.0%}'),
      ('overhead (median block)', 'overhead_median_block', '{:.0%}'),
      ('best-block env/physics steps/s', 'best_blocks', '{}'),
      ('gym steps/s', 'gym_steps_per_s', '{:.0f}'),
      ('reset ms', 'reset_ms', '{:.1f}'),
      ('recompile ms', 'reset_recompile_ms', '{:.0f}'),
      ('new-DLO reset ms', 'reset_new_dlo_ms', '{:.1f}'),
      ('new-DLO recompile ms', 'reset_new_dlo_recompile_ms', '{:.0f}'),
      ('env MB', 'env_rss_mb', '{:.0f}'),
      ('vec scaling (95 % interval)', 'vec_scaling_text', '{}'),
  ]
  rows = [[title for title, _, _ in columns]]
  for result in results:
    result = dict(result, best_blocks='{:.0f} / {:.0f}'.format(
        result['env_steps_per_s_best_block'],
        result['physics_steps_per_s_best_block']))
    if 'vec_scaling' in result:
      interval = result['vec_scaling_interval']
      result['vec_scaling_text'] = '{:.2f} ({})'.format(
          result['vec_scaling'],
          '{:.2f}-{:.2f}'.format(*interval) if interval else 'few rounds')
    rows.append([fmt.format(result[key]) if key in result else '-'
                 for _, key, fmt in columns])
  widths = [max(len(row[i]) for row in rows) for i in range(len(columns))]
  lines = ['| ' + ' | '.join(c.ljust(w) for c, w in zip(row, widths)) + ' |'
           for row in rows]
  lines.insert(1, '|' + '|'.join('-' * (w + 2) for w in widths) + '|')
  for result in results:
    vec = ', '.join(f'{n} envs: {v:.0f}/s'
                    for n, v in result['vec_steps_per_s'].items())
    lines.append(f'{result["task"]}: SubprocVecEnv {vec or "skipped"}')
  return '\n'.join(lines)


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  del argv
  import mujoco  # pylint: disable=g-import-not-at-top
  unknown = [t for t in _TASKS.value if t not in suite.TASK_NAMES]
  if unknown:
    raise app.UsageError(f'Unknown tasks {unknown}; valid tasks are '
                         f'{", ".join(suite.TASK_NAMES)}.')
  results = []
  for task_name in _TASKS.value:
    print(f'Benchmarking {task_name} ...', flush=True)
    results.append(benchmark_task(task_name))
  report = {
      'machine': {'processor': platform.processor(),
                  'cpu_count': os.cpu_count(),
                  'load_average': os.getloadavg(),
                  'mujoco': mujoco.__version__},
      'flags': {'steps': _STEPS.value, 'block': _BLOCK.value,
                'n_envs': _N_ENVS.value, 'pin_workers': _PIN_WORKERS.value,
                'vec_steps': _VEC_STEPS.value,
                'vec_rounds': _VEC_ROUNDS.value,
                'seed': _SEED.value},
      'tasks': results,
  }
  if _PPO.value:
    report['ppo'] = measure_ppo(_TASKS.value[0], _SEED.value,
                                results[0]['gym_steps_per_s'])
  print(format_table(results))
  if 'ppo' in report:
    print('PPO:', json.dumps(report['ppo'], indent=1))
  if _OUTPUT.value:
    with open(_OUTPUT.value, 'w') as file:
      json.dump(report, file, indent=1)
    print(f'Wrote {_OUTPUT.value}')


def run():
  """The `dexdlo-benchmark` console script (setup.py) and `python -m
  agents.benchmark`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  run_main(main)


if __name__ == '__main__':
  run()
