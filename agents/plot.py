r"""The paper's training-curve figure from one or more runs (seeds).

  python -m agents.plot --logdirs=runs/grab_right/seed_0,runs/grab_right/seed_1 \
      --output=runs/grab_right/curves.png

Success rate of the evaluations (blue, left axis) and mean training episode
reward (red, right axis) against environment steps: the mean over the runs,
shaded +- one standard deviation (paper Figs. "Training curves"). Runs are
aligned on the steps that all of them logged.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import curves

_LOGDIRS = flags.DEFINE_list('logdirs', None, 'Comma-separated run '
                             'directories (one per seed), each with '
                             'metrics.csv.', required=True)
_OUTPUT = binaries.define_output(None,
                                 'PNG path; default <first logdir>/curves.png.')
_TITLE = flags.DEFINE_string('title', None, 'Figure title.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  print(curves.plot(_LOGDIRS.value, _OUTPUT.value, _TITLE.value))


def run():
  """The `dexdlo-plot` console script (setup.py) and `python -m
  agents.plot`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
