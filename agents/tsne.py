r"""Fig. 7: the hand's joint positions and velocities under trained policies,
projected with t-SNE.

  python -m agents.tsne --policies=pretrained:grab_right,pretrained:grab_left,pretrained:pull \
      --output=runs/tsne/tsne.png

Each policy (a checkpoint zip, a training log directory or
`pretrained:<task>`) runs --episodes deterministic episodes on its task as
agents.evaluate runs them; the hand's true joint positions and velocities at
every control step, at most --max_points / (number of policies) steps of
each, are embedded in 2-D by scikit-learn's t-SNE (agents/embedding.py has
the details). Writes --output, a PNG with (a) the positions and (b) the
velocities, coloured by task, and beside it the same name with .csv: one
row per point. The same flags give the same figure and CSV.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import embedding

_POLICIES = flags.DEFINE_list(
    'policies', list(embedding.DEFAULT_POLICIES), 'Comma-separated policies: '
    'checkpoint zips, training log directories (their newest checkpoint) or '
    'pretrained:<task>.')
_EPISODES = binaries.define_episodes(5, 'per policy (deterministic)')
_PERPLEXITY = flags.DEFINE_float(
    'perplexity', 30.0, 't-SNE perplexity (scikit-learn\'s default); must be '
    'below the number of points.', lower_bound=1.0)
_SEED = binaries.define_seed(
    'the first reset of each policy\'s episodes, of the subsample and of '
    't-SNE')
_MAX_POINTS = flags.DEFINE_integer(
    'max_points', 6000, 'Embed at most this many steps in all, the same '
    'number from each policy.', lower_bound=2)
_OUTPUT = binaries.define_output('runs/tsne/tsne.png',
                                'The PNG; the CSV goes beside it (.csv).')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  png, table = embedding.run(_POLICIES.value, _EPISODES.value,
                             _PERPLEXITY.value, _SEED.value,
                             _MAX_POINTS.value, _OUTPUT.value)
  print(f'Figure: {png}\nPoints: {table}')


def run():
  """The `dexdlo-tsne` console script (setup.py) and `python -m
  agents.tsne`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
