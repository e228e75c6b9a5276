r"""Evaluates trained DexDLO policies: success rate, reward, time to success.

  python -m agents.evaluate --checkpoint=runs/grab_right/seed_0 \
      --episodes=100 --output=runs/grab_right/eval.json

`--checkpoint` is a checkpoint zip or a training log directory (its newest
checkpoint), `--policy=pretrained:<task>` a shipped policy
(`agents.pretrained`); repeat either for a table with one row each. Each
checkpoint is run for `--episodes` deterministic episodes (the policy's mean
action) on its task, with its training task kwargs; the environment's first
reset is seeded with `--seed`, so the same flags give the same table.

Time to success = control steps until the success flag * 0.01 s, averaged
over the successful episodes (the paper reports 1.9 s for grab right, 0.8 s
for grab left, 13.5 s for pulling 0.4 kg). Distance moved = X's true
distance to G at reset minus at the episode's end, m, averaged over all
episodes (the JSON also has it over the successful ones; the paper reports
0.6 m, 0.35 m and 0.3 m). Outcomes = how many episodes succeeded, dropped
the DLO, stayed disabled too long, diverged or ran to the step limit.

Progress: a bar counts each checkpoint's episodes (and the video's frames)
when stdout and stderr are terminals (agents.progress); piped or redirected
output has none.

Randomization level: `--initial_successes=N` passes `initial_successes=N` to
the task (N=1000: the full ranges), where the task supports it; without it
the task starts from the curriculum state saved in the checkpoint, if any.
"""

import functools
import json
import os

from absl import app
from absl import flags

_CHECKPOINT = flags.DEFINE_multi_string(
    'checkpoint', None, 'Checkpoint zip or training log directory; '
    'repeatable.')
_POLICY = flags.DEFINE_multi_string(
    'policy', None, 'A shipped policy, pretrained:<task> (agents.pretrained); '
    'repeatable, after the --checkpoint rows.')
_EPISODES = flags.DEFINE_integer('episodes', 10, 'Episodes per checkpoint.',
                                 lower_bound=1)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the first reset.')
_OUTPUT = flags.DEFINE_string('output', None, 'Write the results as JSON '
                              'here.')
_INITIAL_SUCCESSES = flags.DEFINE_integer(
    'initial_successes', None, 'Curriculum success count of the evaluation '
    '(randomization level), if the task supports it.', lower_bound=0)
_MAX_EPISODE_STEPS = flags.DEFINE_integer(
    'max_episode_steps', None, 'Override the checkpoint\'s extra episode '
    'limit (default: the one it was trained with, normally none).',
    lower_bound=1)
_PROGRESS_BAR = flags.DEFINE_bool(
    'progress_bar', True, 'Show a progress bar of the episodes (rich, as '
    'training\'s); never drawn unless stdout and stderr are terminals.')
_TORCH_THREADS = flags.DEFINE_integer(
    'torch_threads', 0, 'torch CPU threads of a checkpoint\'s policy (0: one '
    'per core, the fastest alone; 1 when several evaluations share the '
    'cores, whose threads otherwise wait on each other).',
    lower_bound=0)
_VIDEO = flags.DEFINE_string(
    'video', None, 'Save a video of the first episode of the first '
    'checkpoint here (MP4), via dexdlo_suite.rendering.')


def _evaluate(config, curriculum_state, predict, episodes, seed,
              initial_successes, max_episode_steps, progress_bar=False):
  """Runs `predict` on the task of a training `config`; returns the
  summary dict (JSON-ready) and the task kwargs used. `progress_bar`:
  count the episodes on a bar (`progress.bar`)."""
  # pylint: disable=g-import-not-at-top
  from . import episodes as episodes_lib
  from . import progress
  # pylint: enable=g-import-not-at-top
  env, task_kwargs, used_successes, limit = episodes_lib.policy_env(
      config, curriculum_state, initial_successes, max_episode_steps)
  with progress.bar(f'{config["task"]} episodes', total=episodes,
                    enabled=progress_bar) as bar:
    results = episodes_lib.run_episodes(
        env, predict, episodes, seed=seed,
        on_episode=lambda result: bar.advance())
  env.close()
  summary = episodes_lib.summarize_episodes(results)
  summary.update(task=config['task'], seed=seed,
                 initial_successes=used_successes, task_kwargs=task_kwargs,
                 max_episode_steps=limit, per_episode=results)
  return summary, task_kwargs


def evaluate_checkpoint(path, episodes, seed, initial_successes=None,
                        max_episode_steps=None, progress_bar=False,
                        torch_threads=None):
  """Runs one checkpoint; returns its summary dict (JSON-ready)."""
  from . import episodes as episodes_lib  # pylint: disable=g-import-not-at-top
  policy = episodes_lib.load_checkpoint_policy(path, torch_threads)
  summary, task_kwargs = _evaluate(
      policy.config, policy.curriculum_state, policy.predict, episodes, seed,
      initial_successes, max_episode_steps, progress_bar)
  summary.update(checkpoint=path, step=policy.step)
  return summary, policy.predict, policy.config, task_kwargs


def evaluate_pretrained(name, episodes, seed, initial_successes=None,
                        max_episode_steps=None, progress_bar=False):
  """Runs a shipped policy (`pretrained:<task>`); as `evaluate_checkpoint`.
  Without `initial_successes` it runs at the curriculum level its run
  reached."""
  from . import episodes as episodes_lib  # pylint: disable=g-import-not-at-top
  policy = episodes_lib.load_pretrained_policy(name)
  summary, task_kwargs = _evaluate(
      policy.config, policy.curriculum_state, policy.predict, episodes, seed,
      initial_successes, max_episode_steps, progress_bar)
  summary.update(checkpoint=policy.source, step=policy.step)
  return summary, policy.predict, policy.config, task_kwargs


def save_video(path, predict, config, task_kwargs, seed, max_steps=None,
               progress_bar=False):
  """The first evaluation episode (same seed) as an MP4."""
  # pylint: disable=g-import-not-at-top
  import numpy as np
  from . import progress
  from dexdlo_suite import gym_env
  from dexdlo_suite import rendering
  from dexdlo_suite import suite
  # pylint: enable=g-import-not-at-top
  dm_env = suite.load('dexdlo', config['task'], task_kwargs=task_kwargs,
                      environment_kwargs={'random_state': seed})
  # Same first episode as the evaluation's (its first reset used `seed`).
  dm_env.random_state.set_state(np.random.RandomState(seed).get_state())
  policy = gym_env.DmEnvPolicy(dm_env, predict)
  with progress.bar('video frames', total=None, enabled=progress_bar) as bar:
    info = rendering.render_episode_video(
        dm_env, policy, path, camera='front', width=480, height=480, fps=30,
        shadows=False, max_steps=max_steps, progress=bar.update)
  dm_env.close()
  print(f'Video: {path} ({info})')
  return info


def format_table(summaries):
  header = ('task', 'step', 'episodes', 'success rate', 'mean reward',
            'time to success (s)', 'distance moved (m)', 'outcomes')
  rows = [header]
  number = lambda value, digits: ('n/a' if value != value
                                  else f'{value:.{digits}f}')
  for s in summaries:
    rows.append((s['task'], str(s['step']), str(s['episodes']),
                 f'{s["success_rate"]:.2f}',
                 f'{s["mean_reward"]:.1f} +- {s["std_reward"]:.1f}',
                 number(s['mean_time_to_success_s'], 2),
                 number(s['mean_distance_moved_m'], 3),
                 ', '.join(f'{n} {outcome}'
                           for outcome, n in s['outcomes'].items())))
  widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
  lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
  lines.insert(1, '  '.join('-' * w for w in widths))
  return '\n'.join(lines)


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  if _VIDEO.value:
    # MUJOCO_GL must be chosen before anything imports mujoco.
    from dexdlo_suite import rendering  # pylint: disable=g-import-not-at-top
    try:
      rendering.select_backend()
      rendering.check_environment()
    except rendering.RenderBackendError as error:
      raise rendering.RenderBackendError(
          f'--video needs offscreen rendering: {error}') from error
  # pylint: disable=g-import-not-at-top
  from . import checkpoints
  from . import common
  from . import pretrained
  # pylint: enable=g-import-not-at-top
  if not _CHECKPOINT.value and not _POLICY.value:
    raise common.UsageError('give --checkpoint (a checkpoint or training log '
                            'directory) or --policy=pretrained:<task>.')
  if _OUTPUT.value:  # Before the episodes, which can take hours.
    common.make_output_dir(os.path.dirname(os.path.abspath(_OUTPUT.value)),
                           '--output')
  runs = []
  for path in _CHECKPOINT.value or ():
    path = checkpoints.resolve_checkpoint(path)
    checkpoints.load_training_state(path)
    runs.append((functools.partial(evaluate_checkpoint,
                                   torch_threads=_TORCH_THREADS.value), path))
  for name in _POLICY.value or ():
    if not name.startswith(pretrained.PREFIX):
      raise pretrained.UnknownPolicyError(
          f'--policy={name!r}: give pretrained:<task>; a checkpoint goes '
          'in --checkpoint.')
    pretrained.load(name)
    runs.append((evaluate_pretrained, name))
  summaries = []
  for index, (evaluate, path) in enumerate(runs):
    summary, predict, config, task_kwargs = evaluate(
        path, _EPISODES.value, _SEED.value, _INITIAL_SUCCESSES.value,
        _MAX_EPISODE_STEPS.value, _PROGRESS_BAR.value)
    summaries.append(summary)
    if index == 0 and _VIDEO.value:
      summary['video'] = save_video(_VIDEO.value, predict, config,
                                    task_kwargs, _SEED.value,
                                    summary['max_episode_steps'],
                                    _PROGRESS_BAR.value)
  print(format_table(summaries))
  if _OUTPUT.value:
    with open(_OUTPUT.value, 'w') as file:
      json.dump({'results': _without_nan(summaries)}, file, indent=2,
                default=_json_default)
    print(f'Results: {_OUTPUT.value}')


def _without_nan(value):
  """NaN (e.g. no success: no time to success) -> null, for strict JSON."""
  if isinstance(value, float) and value != value:
    return None
  if isinstance(value, dict):
    return {k: _without_nan(v) for k, v in value.items()}
  if isinstance(value, (list, tuple)):
    return [_without_nan(v) for v in value]
  return value


def _json_default(value):
  try:
    return value.item()  # numpy scalars.
  except AttributeError:
    return str(value)


def run():
  """The `dexdlo-evaluate` console script (setup.py) and `python -m
  agents.evaluate`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  run_main(main)


if __name__ == '__main__':
  run()
