"""Fig. 7: the hand's joint positions and velocities under trained
policies, projected with t-SNE (the library part of `agents.tsne`).

Each policy (a checkpoint zip, a training log directory or
`pretrained:<task>`, loaded as agents.evaluate loads it,
`agents.episodes.load_policy`) runs `episodes` deterministic episodes on
its task as agents.evaluate runs them: its training task kwargs, the
curriculum level its run reached, its episode limit, the first reset seeded
with `seed`. At every control step, before the policy acts, the hand's true
joint positions (24, rad) and velocities (24, rad/s) are recorded (what the
policy observes has the curriculum's noise, if any). Each policy
contributes at most `max_points` / (number of policies) steps, drawn at
random with `seed` when it has more, so every task weighs the same.
scikit-learn's t-SNE (Barnes-Hut, PCA initialization, `seed` as its random
state) embeds the positions and the velocities separately, unscaled, in
2-D.

`project` writes a PNG with (a) the positions and (b) the velocities,
coloured by task, and beside it the same name with .csv: one row per point
(policy, task, episode, step, and its two coordinates in each panel). The
same arguments give the same figure and CSV.
"""

import csv
import os

import matplotlib
from matplotlib import figure as figure_lib
import numpy as np

from . import common
from . import episodes as episodes_lib
from . import policies

try:  # scikit-learn is optional (the `tsne` extra): `run` asks for it.
  from sklearn import manifold
except ImportError:
  manifold = None

DEFAULT_POLICIES = ('pretrained:grab_right', 'pretrained:grab_left',
                    'pretrained:pull')  # the paper's three.
CSV_COLUMNS = ('policy', 'task', 'episode', 'step', 'position_x',
               'position_y', 'velocity_x', 'velocity_y')


def rollouts(policy, episodes, seed):
  """The hand's joint positions and velocities at every control step of
  `episodes` deterministic episodes of `policy` (an
  `agents.episodes.Policy`).
  Returns (positions[n, 24], velocities[n, 24], episode[n], step[n])."""
  env, *_ = episodes_lib.policy_env(policy)
  joints = env.task.hand.joints
  positions, velocities, episode_index, step_index = [], [], [], []
  state = dict(episode=-1, step=0)

  def recording_predict(observation):
    bound = env.dm_env.physics.bind(joints)
    positions.append(np.array(bound.qpos))
    velocities.append(np.array(bound.qvel))
    episode_index.append(state['episode'])
    step_index.append(state['step'])
    state['step'] += 1
    return policy.predict(observation)

  def next_episode(result=None):
    del result
    state['episode'] += 1
    state['step'] = 0

  next_episode()
  episodes_lib.run_episodes(env, recording_predict, episodes, seed=seed,
                            on_episode=next_episode)
  env.close()
  return (np.array(positions), np.array(velocities), np.array(episode_index),
          np.array(step_index))


def embed(values, perplexity, seed):
  """t-SNE of `values[n, d]` in 2-D."""
  return manifold.TSNE(n_components=2, perplexity=perplexity, init='pca',
                       learning_rate='auto', random_state=seed).fit_transform(
                           values)


def _labels(policies):
  """Each policy's legend: its task, with its source when two policies
  share a task."""
  tasks = [p.task for p in policies]
  return [task if tasks.count(task) == 1 else f'{task} ({p.source})'
          for task, p in zip(tasks, policies)]


def project(policies, episodes, perplexity, seed, max_points, output):
  """Runs, subsamples, embeds and draws; writes `output` (PNG) and its CSV.
  Returns (png path, csv path)."""
  per_policy = max_points // len(policies)
  rng = np.random.default_rng(seed)
  labels = _labels(policies)
  parts = []
  for policy, label in zip(policies, labels):
    positions, velocities, episode, step = rollouts(policy, episodes, seed)
    if len(step) > per_policy:
      keep = np.sort(rng.choice(len(step), size=per_policy, replace=False))
      positions, velocities = positions[keep], velocities[keep]
      episode, step = episode[keep], step[keep]
    parts.append((policy, label, positions, velocities, episode, step))
  count = sum(len(part[5]) for part in parts)
  if perplexity >= count:
    raise common.UsageError(
        f'--perplexity={perplexity:g} must be below the number of points, '
        f'{count}; lower it or run more --episodes.')
  embedded = {
      name: embed(np.concatenate([part[index] for part in parts]),
                  perplexity, seed)
      for name, index in (('position', 2), ('velocity', 3))}

  figure = figure_lib.Figure(figsize=(11, 5))
  axes = figure.subplots(1, 2)
  colors = matplotlib.colormaps['tab10'].colors
  start = 0
  rows = []
  for number, (policy, label, _, _, episode, step) in enumerate(parts):
    end = start + len(step)
    for axis, name in zip(axes, ('position', 'velocity')):
      points = embedded[name][start:end]
      axis.scatter(points[:, 0], points[:, 1], s=4, alpha=0.6,
                   color=colors[number % len(colors)], label=label)
    for offset in range(len(step)):
      rows.append(dict(
          policy=policy.source, task=policy.task,
          episode=int(episode[offset]), step=int(step[offset]),
          **{f'{name}_{axis}': float(embedded[name][start + offset, column])
             for name in ('position', 'velocity')
             for column, axis in enumerate('xy')}))
    start = end
  for axis, title in zip(axes, ('(a) hand joint positions',
                                '(b) hand joint velocities')):
    axis.set_title(title)
    axis.set_xticks([])
    axis.set_yticks([])
    axis.legend(markerscale=3, fontsize='small')
  figure.suptitle(f't-SNE, perplexity {perplexity:g}: {count} steps in all, '
                  f'from {episodes} episode{"s" if episodes > 1 else ""} of '
                  'each policy', fontsize='small')
  figure.tight_layout()
  figure.savefig(output, dpi=120)
  table = os.path.splitext(output)[0] + '.csv'
  with open(table, 'w', newline='') as file:
    writer = csv.DictWriter(file, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
  return output, table


def load(name):
  """The policy `name` names (`episodes.load_policy`), or a UsageError."""
  if not name.startswith(policies.PREFIX) and not os.path.exists(name):
    raise common.UsageError(
        f'--policies: {name!r} is neither a checkpoint, a training log '
        f'directory nor {policies.PREFIX}<task>.')
  return episodes_lib.load_policy(name)


def run(names, episodes, perplexity, seed, max_points, output):
  """agents.tsne: checks the arguments (and that scikit-learn is there)
  before any episode, loads the policies `names` and `project`s them.
  Returns (png path, csv path)."""
  if manifold is None:
    raise common.UsageError(
        'agents.tsne needs scikit-learn: pip install -e \'.[tsne]\'')
  if not names:
    raise common.UsageError('--policies: give at least one policy.')
  if not output.endswith('.png'):
    raise common.UsageError(f'--output={output!r} must end in .png.')
  common.make_output_dir(os.path.dirname(os.path.abspath(output)),
                         '--output')
  per_policy = max_points // len(names)
  if perplexity >= per_policy * len(names):
    raise common.UsageError(
        f'--perplexity={perplexity:g} must be below the number of points, '
        f'at most {per_policy} per policy with --max_points={max_points}; '
        'lower it or raise --max_points.')
  return project([load(name) for name in names], episodes, perplexity, seed,
                 max_points, output)
