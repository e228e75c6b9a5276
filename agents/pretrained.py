r"""Ships a trained run's actor as a policy that runs without torch.

  python -m agents.pretrained --checkpoint=runs/grab_right/seed_0 \
      --eval_json=docs/results/grab_right/eval.json

writes `assets/policies/grab_right.npz` and `assets/policies/grab_right.json`
(agents/policies.py says what they hold), which `agents.evaluate
--policy=pretrained:grab_right` and `agents.render
--policy=pretrained:grab_right` run.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from . import policies

_CHECKPOINT = flags.DEFINE_string(
    'checkpoint', None, 'Checkpoint zip or training log directory (its '
    'newest).', required=True)
_OUTPUT_DIR = flags.DEFINE_string('output_dir', None, 'Where to write '
                                  '<task>.npz and <task>.json (default: '
                                  'assets/policies).')
_EVAL_JSON = flags.DEFINE_string('eval_json', None, 'agents.evaluate JSON '
                                 'whose success rate the policy records.')
_SOURCE = flags.DEFINE_string('source', None, 'The command and commit the '
                              'run came from, recorded as given.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  directory = _OUTPUT_DIR.value or policies.policy_dir()
  task = policies.export(_CHECKPOINT.value, directory, _EVAL_JSON.value,
                         _SOURCE.value)
  print(f'Shipped {policies.PREFIX}{task} in {directory}')


def run():
  """`python -m agents.pretrained`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
