r"""Trains a DexDLO policy with PPO as the paper did.

  python -m agents.train --task=grab_right --logdir=runs/grab_right/seed_0

Paper settings (Sec. "DexDLO Framework", "Experiment Setup"): Stable-Baselines3
PPO with its default hyperparameters except the MLP, 1024-512-128 ReLU units
for both the policy and the value function; 1e6 environment steps; one
environment; evaluation every 1e4 steps. The flags are the fields of
`agents.configs.TrainConfig`, each with the paper's setting as its default;
every deviation is one of them (`--ppo_*`, `--n_envs`, `--max_episode_steps`,
`--normalize`, `--warm_start`), or a from_scratch condition that sets several
(`--condition`). The PPO is `agents.ppo.PPO`: SB3's, with
the same settings and formulas, computed faster (agents/ppo.py).

Evaluations and checkpoints happen between PPO iterations (every
`n_steps * n_envs` = 2048 steps by default), at the first iteration boundary
at or after each multiple of `--eval_every` / `--checkpoint_every`, so the
logged steps are 0, 10240, 20480, ... with the defaults.

Writes to --logdir: `metrics.csv` (one row per evaluation, columns in
agents/metrics.py), `tensorboard/` (the same scalars plus SB3's `train/*`
losses), `checkpoints/ckpt_<step>.zip` (atomic; `--resume` continues from the
newest, if the flags other than the execution settings are the same),
`config.json` (the flags' TrainConfig) and `curves.png`.
"""

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

import sys

from absl import flags

from . import configs
from . import experiments
from . import training

_SETTINGS = binaries.define_train_flags()
_CONDITION = flags.DEFINE_string(
    'condition', None, 'A condition of the from_scratch experiment '
    '(agents/experiments.py, docs/experiments.md), e.g. '
    'vertical+joint_limit+lr3e-5_after10: trains with its task kwargs and '
    'training settings, as its sweep trials do. A flag it sets may not be '
    'given too. config.json records the settings, so --resume needs it '
    'again.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  settings = binaries.values(_SETTINGS)
  if _CONDITION.value:
    settings = experiments.with_condition(
        settings, _CONDITION.value,
        given=[name for name in _SETTINGS if flags.FLAGS[name].present])
  config = configs.TrainConfig(**settings)
  training.check_task(config)
  training.check(config)
  try:
    training.train(config)
  except KeyboardInterrupt:
    sys.exit(training.interrupted_message(config))


def run():
  """The `dexdlo-train` console script (setup.py) and `python -m
  agents.train`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
