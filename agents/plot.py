r"""The paper's training-curve figure from one or more runs (seeds).

  python -m agents.plot --logdirs=runs/grab_right/seed_0,runs/grab_right/seed_1 \
      --output=runs/grab_right/curves.png

Success rate of the evaluations (blue, left axis) and mean training episode
reward (red, right axis) against environment steps: the mean over the runs,
shaded +- one standard deviation (paper Figs. "Training curves"). Runs are
aligned on the steps that all of them logged.
"""

import os

from absl import app
from absl import flags

_LOGDIRS = flags.DEFINE_list('logdirs', None, 'Comma-separated run '
                             'directories (one per seed), each with '
                             'metrics.csv.')
_OUTPUT = flags.DEFINE_string('output', None, 'PNG path; default '
                              '<first logdir>/curves.png.')
_TITLE = flags.DEFINE_string('title', None, 'Figure title.')


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    raise app.UsageError(f'Unexpected arguments {argv[1:]}.')
  from . import common  # pylint: disable=g-import-not-at-top
  from . import curves  # pylint: disable=g-import-not-at-top
  from . import metrics  # pylint: disable=g-import-not-at-top
  if _OUTPUT.value:
    common.make_output_dir(os.path.dirname(os.path.abspath(_OUTPUT.value)),
                           '--output')
  output = _OUTPUT.value or os.path.join(_LOGDIRS.value[0], metrics.CURVES_PNG)
  print(curves.plot_runs(_LOGDIRS.value, output, _TITLE.value))


def run():
  """The `dexdlo-plot` console script (setup.py) and `python -m
  agents.plot`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  flags.mark_flag_as_required('logdirs')
  run_main(main)


if __name__ == '__main__':
  run()
