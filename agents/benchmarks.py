r"""Speed benchmark of the DexDLO tasks: where a control step's time goes
(the library part of `agents.benchmark`).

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

Timings are wall-clock (`time.perf_counter`).
"""

import cProfile
import dataclasses
import functools
import json
import math
import os
import platform
import pstats
import subprocess
import sys
import time
import typing

import mujoco
import numpy as np
from stable_baselines3.common import callbacks
from stable_baselines3.common import vec_env
import torch

from dexdlo_suite import gym_env
from dexdlo_suite import suite

from . import common
from . import configs
from . import ppo
from . import vec_envs

PHYSICS_SUBSTEPS = 5  # 10 ms control step / 2 ms physics step.
PPO_TOTAL_STEPS = configs.TOTAL_STEPS  # the paper's training length.
PPO_N_STEPS = ppo.SB3_N_STEPS  # SB3's default rollout length.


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
  cls = (vec_envs.PinnedSubprocVecEnv if pin_workers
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


class _IterationMarks(callbacks.BaseCallback):
  """Marks the time at each PPO rollout's start and end and at the end of
  training, and sets the torch threads of each phase as agents.train
  does."""

  def __init__(self, rollout_threads, update_threads):
    super().__init__()
    self.rollout_threads, self.update_threads = (rollout_threads,
                                                 update_threads)
    self.marks = []

  def _on_rollout_start(self):
    torch.set_num_threads(self.rollout_threads)
    self.marks.append(time.perf_counter())

  def _on_rollout_end(self):
    torch.set_num_threads(self.update_threads)
    self.marks.append(time.perf_counter())

  def _on_step(self):
    return True

  def _on_training_end(self):
    self.marks.append(time.perf_counter())


def measure_ppo(task_name, seed, env_steps_per_s, torch_threads=None,
                update_threads=0):
  """Times PPO iterations (rollout, then update) as agents.train runs them
  (agents.ppo, the same thread settings: agents.train's `torch_threads` and
  `update_threads`) and projects 1e6 steps from the second one (the first
  includes warm-up)."""
  iteration = _IterationMarks(ppo.rollout_threads(torch_threads, n_envs=1),
                              ppo.update_threads(update_threads))
  env = vec_env.DummyVecEnv([functools.partial(make_gym_env, task_name, seed)])
  model = ppo.make_ppo(env, seed=seed, n_steps=PPO_N_STEPS)
  model.learn(total_timesteps=2 * PPO_N_STEPS, callback=iteration)
  env.close()
  # marks: start, end of rollout 1, start, end of rollout 2, end.
  marks = iteration.marks
  rollout = marks[3] - marks[2]
  update = marks[4] - marks[3]
  iterations = PPO_TOTAL_STEPS / PPO_N_STEPS
  return {
      'rollout_s_per_2048': rollout,
      'update_s_per_2048': update,
      'rollout_steps_per_s': PPO_N_STEPS / rollout,
      'projected_1e6_minutes_1env': iterations * (rollout + update) / 60,
      'projected_1e6_minutes_env_only': PPO_TOTAL_STEPS / env_steps_per_s / 60,
      'rollout_threads': iteration.rollout_threads,
      'update_threads': iteration.update_threads,
  }


@dataclasses.dataclass(frozen=True)
class Benchmark:
  """What agents.benchmark measures (its flags of the same names say what
  each field is; `n_envs`: the SubprocVecEnv sizes, as given)."""
  tasks: typing.Sequence[str]
  steps: int
  block: int
  n_envs: typing.Sequence[str]
  vec_steps: int
  vec_rounds: int
  pin_workers: bool
  resets: int
  seed: int
  memory: bool
  profile: bool
  ppo: bool
  torch_threads: typing.Optional[int]
  update_threads: int
  output: typing.Optional[str]

  def task(self, task_name):
    """Every measurement of one task."""
    seed = self.seed
    # At the default 0 successes the DLO's dimensions do not change (the
    # ranges widen from 10 successes on), so each replay snapshot's model
    # is the one it was taken on (`_replay`).
    env = suite.load('dexdlo', task_name,
                     environment_kwargs={'random_state': seed})
    actions = random_actions(env.action_spec(), np.random.RandomState(seed),
                             self.steps)
    result = {'task': task_name}
    result.update(measure_steps(env, actions, self.block))
    if self.profile:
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
                                            max(10, self.steps // 2))
    result.update(measure_resets(task_name, seed, self.resets))
    if self.memory:
      result.update(measure_memory(task_name))
    sizes = sorted({int(x) for x in self.n_envs})
    if sizes:
      result.update(measure_vec(task_name, seed, sizes, self.vec_steps,
                                self.vec_rounds, self.pin_workers))
    else:
      result['vec_steps_per_s'] = {}
    return result

  def run(self):
    """Measures every task (and PPO on the first with `ppo`), prints the
    table and writes `output` (JSON); returns the report."""
    unknown = [t for t in self.tasks if t not in suite.TASK_NAMES]
    if unknown:
      raise common.UsageError(f'Unknown tasks {unknown}; valid tasks are '
                              f'{", ".join(suite.TASK_NAMES)}.')
    results = []
    for task_name in self.tasks:
      print(f'Benchmarking {task_name} ...', flush=True)
      results.append(self.task(task_name))
    report = {
        'machine': {'processor': platform.processor(),
                    'cpu_count': os.cpu_count(),
                    'load_average': os.getloadavg(),
                    'mujoco': mujoco.__version__},
        'flags': {'steps': self.steps, 'block': self.block,
                  'n_envs': list(self.n_envs),
                  'pin_workers': self.pin_workers,
                  'vec_steps': self.vec_steps,
                  'vec_rounds': self.vec_rounds, 'seed': self.seed},
        'tasks': results,
    }
    if self.ppo:
      report['ppo'] = measure_ppo(self.tasks[0], self.seed,
                                  results[0]['gym_steps_per_s'],
                                  self.torch_threads, self.update_threads)
    print(format_table(results))
    if 'ppo' in report:
      print('PPO:', json.dumps(report['ppo'], indent=1))
    if self.output:
      with open(self.output, 'w') as file:
        json.dump(report, file, indent=1)
      print(f'Wrote {self.output}')
    return report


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
