"""Training checkpoints.

One zip per checkpoint, `checkpoints/ckpt_<step>.zip`, that
`agents.ppo.PPO.load` reads as it is (policy, value function and optimizer
state; `stable_baselines3.PPO.load` reads it too, for prediction), plus one
extra entry, `dexdlo_training_state.pkl`, with what SB3 does not save: the
step counter, the training configuration (`configs.TrainConfig.to_dict`),
RNG states (python, numpy, torch, action space, every environment's
composer random state), the tasks' curriculum states, the observation
normalization's statistics, what a warm start cloned and what the metrics
row being gathered has counted since the last row. A checkpoint is
written to `<name>.tmp`, flushed to disk and renamed (`os.replace`, atomic
on POSIX), so a kill at any moment leaves every earlier checkpoint intact.
"""

import glob
import io
import os
import pickle
import re
import zipfile

from . import common
from . import configs
from . import ppo

CHECKPOINT_DIR = 'checkpoints'
TRAINING_STATE_ENTRY = 'dexdlo_training_state.pkl'
CHECKPOINT_FORMAT = 1
_CHECKPOINT_RE = re.compile(r'^ckpt_(\d+)\.zip$')


def checkpoint_dir(logdir):
  return os.path.join(logdir, CHECKPOINT_DIR)


def checkpoint_path(logdir, step):
  return os.path.join(checkpoint_dir(logdir), f'ckpt_{step:010d}.zip')


def list_checkpoints(logdir):
  """[(step, path)] of complete checkpoints, oldest first."""
  found = []
  for path in glob.glob(os.path.join(checkpoint_dir(logdir), 'ckpt_*.zip')):
    match = _CHECKPOINT_RE.match(os.path.basename(path))
    if match:
      found.append((int(match.group(1)), path))
  return sorted(found)


def resolve_checkpoint(path):
  """A checkpoint file, or the newest checkpoint of a log directory."""
  if os.path.isfile(path):
    return path
  if os.path.isdir(path):
    found = list_checkpoints(path) or (
        list_checkpoints(os.path.dirname(path.rstrip('/')))
        if os.path.basename(path.rstrip('/')) == CHECKPOINT_DIR else [])
    if found:
      return found[-1][1]
    raise common.UsageError(
        f'No checkpoint in {path!r} (looked for '
        f'{os.path.join(path, CHECKPOINT_DIR, "ckpt_*.zip")}).')
  raise common.UsageError(f'--checkpoint {path!r} is neither a checkpoint '
                          f'file nor a log directory.')


def save_checkpoint(model, training_state, logdir, step, keep=None):
  """Writes `ckpt_<step>.zip` atomically; keeps the newest `keep`."""
  os.makedirs(checkpoint_dir(logdir), exist_ok=True)
  buffer = io.BytesIO()
  model.save(buffer)
  with zipfile.ZipFile(buffer, 'a') as archive:
    archive.writestr(TRAINING_STATE_ENTRY, pickle.dumps(training_state))
  final = checkpoint_path(logdir, step)
  temporary = final + '.tmp'
  with open(temporary, 'wb') as file:
    file.write(buffer.getvalue())
    file.flush()
    os.fsync(file.fileno())
  os.replace(temporary, final)
  _fsync_dir(checkpoint_dir(logdir))
  if keep is not None:
    for _, old in list_checkpoints(logdir)[:-keep]:
      os.remove(old)
  return final


def load_training_state(path):
  """The training state stored in a checkpoint zip, its `config` a
  `configs.TrainConfig`; a UsageError naming `path` if it is not one (not a
  zip, no state entry, corrupt, settings agents.train does not know)."""
  try:
    with zipfile.ZipFile(path) as archive:
      payload = archive.read(TRAINING_STATE_ENTRY)
    # Corrupt bytes can make unpickling raise almost any exception.
    state = pickle.loads(payload)
  except OSError:
    raise  # Unreadable: the binaries report the path and the reason.
  except Exception as error:  # pylint: disable=broad-except
    raise common.UsageError(f'{path!r} is not a dexdlo training checkpoint '
                            f'({type(error).__name__}: {error}).') from error
  if not isinstance(state, dict) or state.get('format') != CHECKPOINT_FORMAT:
    found = state.get('format') if isinstance(state, dict) else None
    raise common.UsageError(f'{path!r} has checkpoint format {found}; this '
                            f'code reads {CHECKPOINT_FORMAT}.')
  if 'config' not in state:
    return state
  try:
    config = configs.from_dict(state['config'], source=repr(path))
  except ValueError as error:
    raise common.UsageError(str(error)) from None
  return dict(state, config=config)


def finished_step(config):
  """The step of the newest checkpoint in the logdir of `config` (a
  `configs.TrainConfig`) when that run has the same settings
  (`configs.differences`) and is at or past its total_steps, so that
  resuming it would train nothing; else None."""
  checkpoints = list_checkpoints(config.logdir)
  if not checkpoints or checkpoints[-1][0] < config.total_steps:
    return None
  saved = load_training_state(checkpoints[-1][1])['config']
  if configs.differences(saved, config):
    return None
  return checkpoints[-1][0]


def load_ppo(path, **kwargs):
  """`agents.ppo.PPO.load(path, **kwargs)`; a UsageError naming `path` if
  the file is not a PPO model that SB3 can read (its errors for a corrupt
  file range from ValueError and KeyError to torch's RuntimeError)."""
  try:
    return ppo.PPO.load(path, **kwargs)
  except OSError:
    raise
  except (ValueError, KeyError, RuntimeError, EOFError,
          pickle.UnpicklingError, zipfile.BadZipFile) as error:
    raise common.UsageError(f'{path!r} is not a PPO checkpoint that '
                            f'Stable-Baselines3 can read '
                            f'({type(error).__name__}: {error}).') from error


def remove_temporary_checkpoints(logdir):
  for path in glob.glob(os.path.join(checkpoint_dir(logdir), '*.tmp')):
    os.remove(path)


def _fsync_dir(path):
  try:
    descriptor = os.open(path, os.O_RDONLY)
  except OSError:
    return
  try:
    os.fsync(descriptor)
  finally:
    os.close(descriptor)
