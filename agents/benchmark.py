r"""Speed benchmark of the DexDLO tasks: where a control step's time goes.

  MENAGERIE_ROOT=/work/shared/menagerie MUJOCO_GL=egl PYTHONPATH=. \
    python -m agents.benchmark --tasks=grab_right --steps=2000 \
    --output=/tmp/benchmark.json

For each task, under uniformly random valid actions: control steps per
second of the composer environment and of the Gymnasium adapter, the
physics ceiling (`mujoco.mj_step` replayed on the states the environment
visited) and the overhead over it, reset and recompile times, memory, and
SubprocVecEnv throughput and scaling (with a 95 % interval); `--profile`
adds cProfile's top functions, `--ppo` one PPO iteration's rollout and
update times projected to 1e6 steps. agents/benchmarks.py defines each
measurement. Prints a table and writes JSON.

Timings are wall-clock (`time.perf_counter`); on a shared machine they are
noisy: compare figures from one run, and rerun on a quiet machine for
absolute numbers.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from dexdlo_suite import suite

from . import benchmarks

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
_RESETS = flags.DEFINE_integer('resets', 5, 'Resets timed per kind.',
                               lower_bound=1)
_SEED = binaries.define_seed('the environments and the actions')
_MEMORY = flags.DEFINE_boolean('memory', True,
                               'Measure peak memory in a fresh process.')
_PROFILE = flags.DEFINE_boolean('profile', False,
                                'Also print cProfile\'s top functions.')
_PPO = flags.DEFINE_boolean(
    'ppo', False, 'Also time one SB3 PPO iteration (2048 steps, paper '
    'network) on the first task and project 1e6 steps.')
_OUTPUT = binaries.define_output(None, 'Where to write the JSON.')
# As agents.train runs them: --pin_workers for the SubprocVecEnv sizes,
# the thread counts for --ppo.
_TRAINING = binaries.define_train_flags(
    names=('pin_workers', 'torch_threads', 'update_threads'))


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  benchmarks.Benchmark(
      tasks=_TASKS.value, steps=_STEPS.value, block=_BLOCK.value,
      n_envs=_N_ENVS.value, vec_steps=_VEC_STEPS.value,
      vec_rounds=_VEC_ROUNDS.value, resets=_RESETS.value, seed=_SEED.value,
      memory=_MEMORY.value, profile=_PROFILE.value, ppo=_PPO.value,
      output=_OUTPUT.value, **binaries.values(_TRAINING)).run()


def run():
  """The `dexdlo-benchmark` console script (setup.py) and `python -m
  agents.benchmark`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
