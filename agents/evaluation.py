"""Evaluating trained DexDLO policies: success rate, reward, time to success
(the library part of `agents.evaluate`).

A policy is a checkpoint zip, a training log directory (its newest
checkpoint) or a shipped policy, `pretrained:<task>` (`agents.policies`).
Each runs `episodes` deterministic episodes (the policy's mean action) on
its task, with its training task kwargs; the environment's first reset is
seeded with `seed`, so the same arguments give the same table. A checkpoint
can instead be run `sampled`, drawing its actions as training does (torch's
generator seeded with `seed`): the training curve's successes are those of
the sampled policy.

Time to success = control steps until the success flag * 0.01 s, averaged
over the successful episodes (the paper reports 1.9 s for grab right, 0.8 s
for grab left, 13.5 s for pulling 0.4 kg). Distance moved = X's true
distance to G at reset minus at the episode's end, m, averaged over all
episodes (the JSON also has it over the successful ones; the paper reports
0.6 m, 0.35 m and 0.3 m). Outcomes = how many episodes succeeded, dropped
the DLO, stayed disabled too long, diverged or ran to the step limit.
"""

import functools
import json
import os

import numpy as np
import torch

from dexdlo_suite import gym_env
from dexdlo_suite import rendering
from dexdlo_suite import suite

from . import checkpoints
from . import common
from . import episodes as episodes_lib
from . import policies
from . import progress


def _evaluate(policy, episodes, seed, initial_successes, max_episode_steps,
              progress_bar=False):
  """Runs `policy` (an `episodes.Policy`); returns the summary dict
  (JSON-ready) and the task kwargs used. `progress_bar`: count the episodes
  on a bar (`progress.bar`)."""
  env, task_kwargs, used_successes, limit = episodes_lib.policy_env(
      policy, initial_successes, max_episode_steps)
  with progress.bar(f'{policy.task} episodes', total=episodes,
                    enabled=progress_bar) as bar:
    results = episodes_lib.run_episodes(
        env, policy.predict, episodes, seed=seed,
        on_episode=lambda result: bar.advance())
  env.close()
  summary = episodes_lib.summarize_episodes(results)
  summary.update(task=policy.task, seed=seed,
                 initial_successes=used_successes, task_kwargs=task_kwargs,
                 max_episode_steps=limit, per_episode=results,
                 checkpoint=policy.source, step=policy.step)
  return summary, task_kwargs


def evaluate_checkpoint(path, episodes, seed, initial_successes=None,
                        max_episode_steps=None, progress_bar=False,
                        torch_threads=None, sampled=False):
  """Runs one checkpoint, its mean action or with `sampled` its draws (torch
  seeded with `seed`); returns its summary dict (JSON-ready), the policy
  and the task kwargs the episodes ran with."""
  policy = episodes_lib.load_checkpoint_policy(path, torch_threads, sampled,
                                               seed)
  if sampled:
    torch.manual_seed(seed)
  summary, task_kwargs = _evaluate(policy, episodes, seed, initial_successes,
                                   max_episode_steps, progress_bar)
  summary['actions'] = 'sampled' if sampled else 'mean'
  return summary, policy, task_kwargs


def evaluate_pretrained(name, episodes, seed, initial_successes=None,
                        max_episode_steps=None, progress_bar=False):
  """Runs a shipped policy (`pretrained:<task>`); as `evaluate_checkpoint`.
  Without `initial_successes` it runs at the curriculum level its run
  reached."""
  policy = episodes_lib.load_pretrained_policy(name)
  summary, task_kwargs = _evaluate(policy, episodes, seed, initial_successes,
                                   max_episode_steps, progress_bar)
  summary['actions'] = 'mean'
  return summary, policy, task_kwargs


def save_video(path, policy, task_kwargs, seed, max_steps=None,
               progress_bar=False):
  """The first evaluation episode of `policy` (same seed) as an MP4."""
  dm_env = suite.load('dexdlo', policy.task, task_kwargs=task_kwargs,
                      environment_kwargs={'random_state': seed})
  # Same first episode as the evaluation's (its first reset used `seed`).
  dm_env.random_state.set_state(np.random.RandomState(seed).get_state())
  with progress.bar('video frames', total=None, enabled=progress_bar) as bar:
    info = rendering.render_episode_video(
        dm_env, gym_env.DmEnvPolicy(dm_env, policy.predict), path,
        camera='front', width=480, height=480, fps=30, shadows=False,
        max_steps=max_steps, progress=bar.update)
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


def evaluate(checkpoint_paths=(), shipped=(), episodes=10, seed=0,
             output=None, initial_successes=None, max_episode_steps=None,
             progress_bar=False, torch_threads=None, video=None,
             sampled=False):
  """agents.evaluate: runs the checkpoints (zips or log directories), then
  the shipped policies (`pretrained:<task>`), prints the table and writes
  `output` (JSON); `video`: the first one's first episode as an MP4;
  `sampled`: the checkpoints draw their actions (`evaluate_checkpoint`).
  Every path and name is checked before the first episode. Returns the
  summaries."""
  if not checkpoint_paths and not shipped:
    raise common.UsageError('give --checkpoint (a checkpoint or training log '
                            'directory) or --policy=pretrained:<task>.')
  if sampled and shipped:
    raise common.UsageError('--sampled: a shipped policy keeps only its mean '
                            'action; sample a --checkpoint instead.')
  if output:  # Before the episodes, which can take hours.
    common.make_output_dir(os.path.dirname(os.path.abspath(output)),
                           '--output')
  runs = []
  for path in checkpoint_paths:
    path = checkpoints.resolve_checkpoint(path)
    checkpoints.load_training_state(path)
    runs.append((functools.partial(evaluate_checkpoint,
                                   torch_threads=torch_threads,
                                   sampled=sampled), path))
  for name in shipped:
    if not name.startswith(policies.PREFIX):
      raise policies.UnknownPolicyError(
          f'--policy={name!r}: give pretrained:<task>; a checkpoint goes '
          'in --checkpoint.')
    policies.load(name)
    runs.append((evaluate_pretrained, name))
  summaries = []
  for index, (run, path) in enumerate(runs):
    summary, policy, task_kwargs = run(path, episodes, seed,
                                       initial_successes, max_episode_steps,
                                       progress_bar)
    summaries.append(summary)
    if index == 0 and video:
      summary['video'] = save_video(video, policy, task_kwargs, seed,
                                    summary['max_episode_steps'],
                                    progress_bar)
  print(format_table(summaries))
  if output:
    with open(output, 'w') as file:
      json.dump({'results': _without_nan(summaries)}, file, indent=2,
                default=_json_default)
    print(f'Results: {output}')
  return summaries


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
