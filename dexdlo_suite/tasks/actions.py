"""The action (paper "Action Space"): 20 joint targets, rad.

What an action is (`ACTIONS`): the joint targets themselves (`target`), or
the change of each target from the one executed at the previous control
step (`target_change`, in [-`MAX_TARGET_CHANGE`, `MAX_TARGET_CHANGE`]:
zero holds the previous targets). Either way each target is clipped to its
actuator's control range, then to within `MAX_TARGET_CHANGE` of a reference
(`TARGET_LIMITS`): the target executed at the previous control step (at
reset, the initial target), or the actuated joint angle now (the
actuator's length: the joint's angle, or the sum of the two coupled joints'
angles for a tendon-driven one), as the paper words it, "a joint angle
change limit of 0.4 rad per timestep for each joint".
"""

import math

from dm_env import specs
import numpy as np

MAX_TARGET_CHANGE = 0.4  # rad per control step (paper "Action Space").
# What the limit is measured from: the previous target, or the joint angle.
TARGET_LIMITS = ('previous_target', 'joint_angle')
# What the policy's action is: the targets, or their change from the
# previous step's targets.
ACTIONS = ('target', 'target_change')


class InvalidActionError(ValueError):
  """An action that cannot be passed to the physics."""


def validated(action, names):
  """`action` as float64 joint targets, one per actuator in `names`.

  Raises:
    InvalidActionError: not numeric, not of shape (len(names),), or not
      finite; the message names what is allowed.
  """
  try:
    action = np.asarray(action, dtype=np.float64)
  except (TypeError, ValueError) as error:
    raise InvalidActionError(
        f'The action must be numeric with shape ({len(names)},), got '
        f'{action!r}.') from error
  if action.shape != (len(names),):
    raise InvalidActionError(
        f'The action must have shape ({len(names)},) -- one joint target '
        f'(rad) per actuator {names} -- got shape {action.shape}.')
  # A finite sum of squares means finite elements (NaN and infinity
  # propagate); only an overflow or a bad action takes the full test.
  if not math.isfinite(action.dot(action)) and not np.all(
      np.isfinite(action)):
    bad = [names[i] for i in np.flatnonzero(~np.isfinite(action))]
    raise InvalidActionError(
        f'The action must be finite; NaN or infinite targets for {bad}.')
  return action


def clipped(target, low, high, previous):
  """`target` clipped to [`low`, `high`] and then to within
  `MAX_TARGET_CHANGE` of `previous`."""
  # ndarray.clip is what np.clip calls, without its dispatch.
  return target.clip(low, high).clip(previous - MAX_TARGET_CHANGE,
                                     previous + MAX_TARGET_CHANGE)


class Actuators:
  """The hand's actuators in one compiled model: the action spec (their
  control ranges, or +-`MAX_TARGET_CHANGE` for a target change; rad) and
  where their targets go in `ctrl`."""

  def __init__(self, physics, hand, target_limit=TARGET_LIMITS[0],
               action=ACTIONS[0]):
    if target_limit not in TARGET_LIMITS:
      raise ValueError(f'target_limit must be one of {TARGET_LIMITS}, got '
                       f'{target_limit!r}.')
    if action not in ACTIONS:
      raise ValueError(f'action must be one of {ACTIONS}, got {action!r}.')
    self._from_joint_angle = target_limit == 'joint_angle'
    self._change = action == 'target_change'
    ids = np.array(physics.bind(hand.actuators).element_id)
    self.ids = ids
    # The actuators' slice of ctrl when they are consecutive (they are: the
    # hand's are the model's only ones), which a write takes faster than the
    # index array; the same elements.
    self._index = (
        slice(int(ids[0]), int(ids[-1]) + 1)
        if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[-1] + 1))
        else ids)
    ctrl_range = np.array(physics.model.actuator_ctrlrange[ids])
    self.low, self.high = ctrl_range[:, 0].copy(), ctrl_range[:, 1].copy()
    bounds = ((np.full(len(ids), -MAX_TARGET_CHANGE),
               np.full(len(ids), MAX_TARGET_CHANGE)) if self._change
              else (ctrl_range[:, 0], ctrl_range[:, 1]))
    self.spec = specs.BoundedArray(
        shape=(len(ids),), dtype=np.float64, minimum=bounds[0],
        maximum=bounds[1], name='\t'.join(hand.actuator_names))

  def initial_targets(self):
    """The initial (open, all-zero) pose's targets, inside every range."""
    return np.clip(0.0, self.low, self.high)

  def send(self, views, action, previous):
    """Writes the target of `action` (itself, or `previous` + `action` for
    a target change), clipped (`clipped`) against `previous` or, with the
    joint-angle limit, against the actuators' lengths now, into the ctrl of
    `views` (a `measurement.DataViews`); returns what it wrote."""
    target = previous + action if self._change else action
    reference = (views.data.actuator_length[self._index]
                 if self._from_joint_angle else previous)
    target = clipped(target, self.low, self.high, reference)
    views.ctrl[self._index] = target
    return target
