"""What a task needs of a hand: the seam a second hand plugs into.

A hand is a composer entity, fixed at its base, whose origin is the hand
base, with position actuators (the action is one joint target per actuator,
in `actuators` order) and these sites:

- `fingertip_sites`: the fingertips, thumb first (the fingertip
  observations and the DLO-to-fingertip distances);
- `palm_site`: "the hand palm" of the paper (G of grab and pull, the
  DLO-to-palm observations, the drop rule);
- `thumb_chain_sites` and `index_chain_sites`: four points each, proximal to
  distal and ending at the fingertip, that span the controlled-state surface
  (`geometry.controlled_surface`); the first index point is the knuckle that
  the DLO's placement is measured from;
- `wrist_site` and `base_site`: with the thumb tip, the disabled-state
  surface (`geometry.disabled_surface`).

`right_side_direction` and `finger_direction` are world-frame unit vectors
with the hand at its default pose: toward the hand's right-hand side, and
along the fingers (palm to fingertips).

Every hand has the observables of `HandObservables`.
"""

import abc

from dm_control import composer
from dm_control.composer.observation import observable

CHAIN_POINTS = 4  # points per thumb and index chain (6 triangles between).


class HandObservables(composer.Observables):
  """The hand's observations (paper Table "Observation Space"), true
  values, world frame: joint positions (rad) and velocities (rad/s) of
  `joints`, the fingertip positions ((5, 3), m, thumb first) and the palm
  position (m). Disabled until a task enables them."""

  @composer.observable
  def joint_positions(self):
    return observable.MJCFFeature('qpos', self._entity.joints)

  @composer.observable
  def joint_velocities(self):
    return observable.MJCFFeature('qvel', self._entity.joints)

  @composer.observable
  def fingertip_positions(self):
    return observable.MJCFFeature('xpos', self._entity.fingertip_sites)

  @composer.observable
  def palm_position(self):
    return observable.MJCFFeature('xpos', self._entity.palm_site)


class Hand(composer.Entity, abc.ABC):
  """A fixed-base hand that the DexDLO tasks can use."""

  right_side_direction = None  # np.ndarray (3,), set by each hand.
  finger_direction = None  # np.ndarray (3,), set by each hand.

  def _build_observables(self):
    return HandObservables(self)

  @property
  @abc.abstractmethod
  def joints(self):
    """The joints observed (positions and velocities), in order."""

  @property
  @abc.abstractmethod
  def actuators(self):
    """The position actuators, in the action's order."""

  @property
  def actuator_names(self):
    return tuple(actuator.name for actuator in self.actuators)

  @property
  @abc.abstractmethod
  def fingertip_sites(self):
    """Fingertip sites, thumb first."""

  @property
  @abc.abstractmethod
  def palm_site(self):
    """The palm site."""

  @property
  @abc.abstractmethod
  def thumb_chain_sites(self):
    """`CHAIN_POINTS` sites along the thumb, ending at its tip."""

  @property
  @abc.abstractmethod
  def index_chain_sites(self):
    """`CHAIN_POINTS` sites along the index finger, from its knuckle to its
    tip."""

  @property
  @abc.abstractmethod
  def wrist_site(self):
    """The wrist site."""

  @property
  @abc.abstractmethod
  def base_site(self):
    """The hand base site."""
