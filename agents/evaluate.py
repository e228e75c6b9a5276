r"""Evaluates trained DexDLO policies: success rate, reward, time to success.

  python -m agents.evaluate --checkpoint=runs/grab_right/seed_0 \
      --episodes=100 --output=runs/grab_right/eval.json

`--checkpoint` is a checkpoint zip or a training log directory (its newest
checkpoint), `--policy=pretrained:<task>` a shipped policy
(`agents.policies`); repeat either for a table with one row each. Each
checkpoint is run for `--episodes` deterministic episodes (the policy's mean
action; `--sampled`: its actions drawn as in training) on its task, with its
training task kwargs; the environment's first reset is seeded with
`--seed`, so the same flags give the same table.
agents/evaluation.py says what the columns measure.

Progress: a bar counts each checkpoint's episodes (and the video's frames)
when stdout and stderr are terminals (agents.progress); piped or redirected
output has none.

Randomization level: `--initial_successes=N` passes `initial_successes=N` to
the task (N=1000: the full ranges), where the task supports it; without it
the task starts from the curriculum state saved in the checkpoint, if any.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import evaluation

_CHECKPOINT = flags.DEFINE_multi_string(
    'checkpoint', None, 'Checkpoint zip or training log directory; '
    'repeatable.')
_POLICY = flags.DEFINE_multi_string(
    'policy', None, 'A shipped policy, pretrained:<task> (agents.policies); '
    'repeatable, after the --checkpoint rows.')
_EPISODES = binaries.define_episodes(10, 'per checkpoint')
_SEED = binaries.define_seed('the first reset')
_OUTPUT = binaries.define_output(None, 'Write the results as JSON here.')
_INITIAL_SUCCESSES = binaries.define_initial_successes(
    'the level the run of the checkpoint reached')
_MAX_EPISODE_STEPS = flags.DEFINE_integer(
    'max_episode_steps', None, 'Override the checkpoint\'s extra episode '
    'limit (default: the one it was trained with, normally none).',
    lower_bound=1)
_PROGRESS_BAR = binaries.define_progress_bar('the episodes')
_TORCH_THREADS = flags.DEFINE_integer(
    'torch_threads', 0, 'torch CPU threads of a checkpoint\'s policy (0: one '
    'per core, the fastest alone; 1 when several evaluations share the '
    'cores, whose threads otherwise wait on each other).',
    lower_bound=0)
_SAMPLED = flags.DEFINE_bool(
    'sampled', False, 'Draw each checkpoint\'s actions from its action '
    'distribution, as training does (seeded with --seed), instead of '
    'taking its mean: what the training curve\'s successes measure.')
_VIDEO = flags.DEFINE_string(
    'video', None, 'Save a video of the first episode of the first '
    'checkpoint here (MP4), via dexdlo_suite.rendering.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  if _VIDEO.value:
    binaries.offscreen_backend(needed_by='--video')
  evaluation.evaluate(
      _CHECKPOINT.value or (), _POLICY.value or (), _EPISODES.value,
      _SEED.value, _OUTPUT.value, _INITIAL_SUCCESSES.value,
      _MAX_EPISODE_STEPS.value, _PROGRESS_BAR.value, _TORCH_THREADS.value,
      _VIDEO.value, _SAMPLED.value)


def run():
  """The `dexdlo-evaluate` console script (setup.py) and `python -m
  agents.evaluate`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
