"""What one task is: every number it uses (`TaskConfig`), and how a user
replaces some of them (`configure`, `suite.load`'s
`task_kwargs={'config_overrides': ...}`)."""

import dataclasses
from typing import Optional

from dexdlo_suite import dlo
from dexdlo_suite import geometry
from dexdlo_suite import rewards
from dexdlo_suite.tasks import actions

EPISODE_STEPS = 1500  # control steps (paper Sec. "Experiment Setup").


@dataclasses.dataclass(frozen=True)
class TaskConfig:
  """What one task is (each field's source is in the task's module)."""
  controlled_keypoint: int  # i of X = P_i.
  success_distance: float  # d, m.
  floor_height: float  # m, world z.
  stiffness_type: str  # key of dlo.STIFFNESS.
  placement_keypoint: int  # the keypoint placed 10 cm above the upper palm.
  anchored_end: Optional[str] = None  # see dlo.ANCHORED_ENDS.
  episode_steps: int = EPISODE_STEPS
  # Whether a step counts towards success only in the controlled state
  # (the hand holds the DLO between thumb and index finger).
  success_needs_control: bool = False
  reward_weights: rewards.RewardWeights = rewards.PAPER_WEIGHTS
  # Readings where the paper is open (docs/tasks.md), each one of its
  # `CHOICES`; the first of each is the default.
  disabled_surface: str = geometry.DISABLED_SURFACES[0]
  dlo_capsules: str = dlo.CAPSULE_LAYOUTS[0]
  dlo_contact: str = dlo.CONTACT_SETTINGS[0]
  target_limit: str = actions.TARGET_LIMITS[0]
  # What the action is: the paper's targets, or their change (not a
  # reading: an exploration change, docs/tasks.md "The action as a target
  # change").
  action: str = actions.ACTIONS[0]


# The choices of TaskConfig's string fields: the readings and the action.
CHOICES = {
    'disabled_surface': geometry.DISABLED_SURFACES,
    'dlo_capsules': dlo.CAPSULE_LAYOUTS,
    'dlo_contact': dlo.CONTACT_SETTINGS,
    'target_limit': actions.TARGET_LIMITS,
    'action': actions.ACTIONS,
}


def check(config):
  """`config`, or a ValueError naming a field whose value is not one of
  its choices (`CHOICES`) and listing the valid ones."""
  for name, valid in CHOICES.items():
    value = getattr(config, name)
    if value not in valid:
      raise ValueError(f'config_overrides {name}={value!r} is not one of '
                       f'{list(valid)}.')
  return config


def configure(config, overrides=None):
  """`config` with `overrides` (field name -> value) replaced; a
  `reward_weights` override may be a dict of the weights it changes.

  Raises:
    ValueError: an override names no field of `TaskConfig` or of
      `rewards.RewardWeights`.
  """
  overrides = dict(overrides or {})
  _check_fields('config_overrides', overrides, TaskConfig)
  weights = overrides.get('reward_weights')
  if isinstance(weights, dict):
    _check_fields('reward_weights', weights, rewards.RewardWeights)
    overrides['reward_weights'] = dataclasses.replace(config.reward_weights,
                                                      **weights)
  return check(dataclasses.replace(config, **overrides))


def _check_fields(argument, overrides, cls):
  valid = [field.name for field in dataclasses.fields(cls)]
  unknown = sorted(set(overrides) - set(valid))
  if unknown:
    raise ValueError(f'Unknown {argument} {unknown}; valid names are '
                     f'{valid}.')


def ablation_names(argument, names, valid):
  """The ablation names (a name or a sequence of them) in `valid`'s order.

  Raises:
    ValueError: a name is not in `valid`; the message lists the valid ones.
  """
  if isinstance(names, str):
    names = (names,)
  names = tuple(names)
  unknown = [name for name in names if name not in valid]
  if unknown:
    raise ValueError(f'Unknown {argument} {unknown}; valid names are '
                     f'{list(valid)} (any combination).')
  return tuple(name for name in valid if name in names)
