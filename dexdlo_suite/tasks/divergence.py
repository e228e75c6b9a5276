"""When a step's physics cannot be trusted (the task's 'physics_divergence'
failure; README "Definitions").

MuJoCo answers a bad acceleration, velocity or position by resetting the
state (and raising a warning); a full contact or constraint buffer drops
contacts. Any of those warnings during the step, or a non-finite or huge
state, ends the episode.
"""

import logging
import math

import mujoco
import numpy as np

# Ours: a joint speed (rad/s) or body speed (m/s) above this is a blow-up,
# two orders of magnitude above anything the hand or the DLO does.
MAX_STATE_SPEED = 1e3
_WARNING_NAMES = ('mjWARN_BADQACC', 'mjWARN_BADQVEL', 'mjWARN_BADQPOS',
                  'mjWARN_CONTACTFULL', 'mjWARN_CNSTRFULL')
_WARNINGS = np.array([int(getattr(mujoco.mjtWarning, name))
                      for name in _WARNING_NAMES])
# The test's fast path: a squared joint-speed norm below this (with margin
# for the dot product's rounding) means every speed is below
# MAX_STATE_SPEED.
_SAFE_SPEED_SQUARED = 0.999 * MAX_STATE_SPEED**2
_LOGGED = False


def warning_snapshot(views):
  """The warning counters of `views` (a `measurement.DataViews`) as bytes,
  which `cause` compares as they are."""
  return views.warnings.tobytes()


def cause(views, snapshot):
  """Why the physics in `views` cannot be trusted since `snapshot` (the
  `warning_snapshot` taken before the step), or None."""
  numbers = views.warnings
  if numbers.tobytes() != snapshot:
    counts = numbers[_WARNINGS]
    before = np.frombuffer(snapshot, dtype=numbers.dtype)[_WARNINGS]
    new = np.flatnonzero(counts > before)
    if new.size:
      return 'MuJoCo warning ' + ', '.join(_WARNING_NAMES[i] for i in new)
  qpos, qvel = views.qpos, views.qvel
  # Fast path: a finite sum of squares means every element is finite (a
  # NaN or an infinity propagates), and one below _SAFE_SPEED_SQUARED
  # every speed below MAX_STATE_SPEED; anything else takes the full test.
  if (math.isfinite(qpos.dot(qpos))
      and qvel.dot(qvel) <= _SAFE_SPEED_SQUARED):
    return None
  speed = np.max(np.abs(qvel), initial=0.0)
  if np.isfinite(qpos.sum()) and speed <= MAX_STATE_SPEED:
    return None
  if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
    return 'non-finite state'
  if speed > MAX_STATE_SPEED:
    return f'speed above {MAX_STATE_SPEED:g}'
  return None


def log_once(divergence):
  """Logs, once per process, that a diverged episode ends as a failure."""
  global _LOGGED
  if not _LOGGED:
    logging.warning('Physics diverged (%s): the episode ends as a failure '
                    "(failure_reason 'physics_divergence'); the next reset "
                    'starts a healthy episode. Logged once per process.',
                    divergence)
    _LOGGED = True
