r"""Fig. 7: the hand's joint positions and velocities under trained policies,
projected with t-SNE.

  python -m agents.tsne --policies=pretrained:grab_right,pretrained:grab_left,pretrained:pull \
      --output=runs/tsne/tsne.png

Each policy (a checkpoint zip, a training log directory or
`pretrained:<task>`, loaded as agents.evaluate loads it,
`agents.episodes.load_policy`) runs --episodes deterministic episodes on
its task as agents.evaluate runs them: its training task kwargs, the
curriculum level its run reached, its episode limit, the first reset seeded
with --seed.
At every control step, before the policy acts, the hand's true joint
positions (24, rad) and velocities (24, rad/s) are recorded (what the
policy observes has the curriculum's noise, if any). Each policy
contributes at most --max_points / (number of policies) steps, drawn at
random with --seed when it has more, so every task weighs the same.
scikit-learn's t-SNE (Barnes-Hut, PCA initialization, --seed as its random
state) embeds the positions and the velocities separately, unscaled, in
2-D.

Writes --output, a PNG with (a) the positions and (b) the velocities,
coloured by task, and beside it the same name with .csv: one row per point
(policy, task, episode, step, and its two coordinates in each panel). The
same flags give the same figure and CSV.
"""

import csv
import os

from absl import app
from absl import flags

_DEFAULT_POLICIES = ('pretrained:grab_right', 'pretrained:grab_left',
                     'pretrained:pull')  # the paper's three.

_POLICIES = flags.DEFINE_list(
    'policies', list(_DEFAULT_POLICIES), 'Comma-separated policies: '
    'checkpoint zips, training log directories (their newest checkpoint) or '
    'pretrained:<task>.')
_EPISODES = flags.DEFINE_integer('episodes', 5, 'Deterministic episodes per '
                                 'policy.', lower_bound=1)
_PERPLEXITY = flags.DEFINE_float(
    'perplexity', 30.0, 't-SNE perplexity (scikit-learn\'s default); must be '
    'below the number of points.', lower_bound=1.0)
_SEED = flags.DEFINE_integer(
    'seed', 0, 'Seed of the first reset of each policy\'s episodes, of the '
    'subsample and of t-SNE.')
_MAX_POINTS = flags.DEFINE_integer(
    'max_points', 6000, 'Embed at most this many steps in all, the same '
    'number from each policy.', lower_bound=2)
_OUTPUT = flags.DEFINE_string(
    'output', 'runs/tsne/tsne.png', 'The PNG; the CSV goes beside it '
    '(.csv).')

CSV_COLUMNS = ('policy', 'task', 'episode', 'step', 'position_x',
               'position_y', 'velocity_x', 'velocity_y')


def rollouts(policy, episodes, seed):
  """The hand's joint positions and velocities at every control step of
  `episodes` deterministic episodes of `policy` (an
  `agents.episodes.Policy`).
  Returns (positions[n, 24], velocities[n, 24], episode[n], step[n])."""
  import numpy as np  # pylint: disable=g-import-not-at-top
  from . import episodes as episodes_lib  # pylint: disable=g-import-not-at-top
  env, *_ = episodes_lib.policy_env(policy.config, policy.curriculum_state)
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
  from sklearn import manifold  # pylint: disable=g-import-not-at-top
  return manifold.TSNE(n_components=2, perplexity=perplexity, init='pca',
                       learning_rate='auto', random_state=seed).fit_transform(
                           values)


def _labels(policies):
  """Each policy's legend: its task, with its source when two policies
  share a task."""
  tasks = [p.config['task'] for p in policies]
  return [task if tasks.count(task) == 1 else f'{task} ({p.source})'
          for task, p in zip(tasks, policies)]


def project(policies, episodes, perplexity, seed, max_points, output):
  """Runs, subsamples, embeds and draws; writes `output` (PNG) and its CSV.
  Returns (png path, csv path)."""
  # pylint: disable=g-import-not-at-top
  import matplotlib
  matplotlib.use('Agg')
  from matplotlib import pyplot as plt
  import numpy as np
  from . import common
  # pylint: enable=g-import-not-at-top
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

  figure, axes = plt.subplots(1, 2, figsize=(11, 5))
  colors = plt.get_cmap('tab10').colors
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
          policy=policy.source, task=policy.config['task'],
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
  plt.close(figure)
  table = os.path.splitext(output)[0] + '.csv'
  with open(table, 'w', newline='') as file:
    writer = csv.DictWriter(file, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
  return output, table


def _load(name):
  # pylint: disable=g-import-not-at-top
  from . import common
  from . import episodes
  from . import pretrained
  # pylint: enable=g-import-not-at-top
  if not name.startswith(pretrained.PREFIX) and not os.path.exists(name):
    raise common.UsageError(
        f'--policies: {name!r} is neither a checkpoint, a training log '
        f'directory nor {pretrained.PREFIX}<task>.')
  return episodes.load_policy(name)


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  from . import common  # pylint: disable=g-import-not-at-top
  try:
    import sklearn  # pylint: disable=g-import-not-at-top,unused-import
  except ImportError:
    raise common.UsageError(
        'agents.tsne needs scikit-learn: pip install -e \'.[tsne]\'') from None
  if not _POLICIES.value:
    raise common.UsageError('--policies: give at least one policy.')
  output = _OUTPUT.value
  if not output.endswith('.png'):
    raise common.UsageError(f'--output={output!r} must end in .png.')
  common.make_output_dir(os.path.dirname(os.path.abspath(output)),
                         '--output')
  if _PERPLEXITY.value >= _MAX_POINTS.value // len(_POLICIES.value) * len(
      _POLICIES.value):
    raise common.UsageError(
        f'--perplexity={_PERPLEXITY.value:g} must be below the number of '
        f'points, at most {_MAX_POINTS.value // len(_POLICIES.value)} per '
        f'policy with --max_points={_MAX_POINTS.value}; lower it or raise '
        '--max_points.')
  policies = [_load(name) for name in _POLICIES.value]
  png, table = project(policies, _EPISODES.value, _PERPLEXITY.value,
                       _SEED.value, _MAX_POINTS.value, output)
  print(f'Figure: {png}\nPoints: {table}')


def run():
  """The `dexdlo-tsne` console script (setup.py) and `python -m
  agents.tsne`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  run_main(main)


if __name__ == '__main__':
  run()
