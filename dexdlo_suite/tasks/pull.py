"""DLO pulling (paper Sec. "DLO Pulling").

A weight hangs over a fixed pulley on a string tied to P_0's tip, on the
hand's right-hand side; the DLO starts across the hand as in grabbing. The
hand pulls X = P_4 into the palm, lifting the weight.

The weight follows the paper's curriculum (`randomization.weight_mass`: 0.01
kg, +0.01 kg per success, up to 0.4 kg) unless `weight_mass` fixes it; with
`randomize=False` and no `weight_mass` it is 0.4 kg.

The string is a spatial tendon tip -> pulley -> weight with an upper length
limit: slack when shorter, inextensible (a one-sided constraint) when taut.
"""

import numpy as np

from dexdlo_suite import props
from dexdlo_suite import randomization
from dexdlo_suite.tasks import config
from dexdlo_suite.tasks import grab

SUCCESS_DISTANCE = 0.08  # d, m (paper "DLO Pulling").
FLOOR_HEIGHT = -0.6  # m (paper "Hand-DLO placement").
STIFFNESS_TYPE = 'soft'  # paper "DLO parameters".
CONTROLLED_KEYPOINT = 4  # X = P_4.
EPISODE_STEPS = 3000  # paper "Experiment Setup".
# The keypoint placed over the upper palm, derived from the paper's "pull
# 0.3 m" (Sec. "Experiment Results"; X ends within d of G, so it starts
# about 0.3 + d = 0.38 m from G): P_10 over the upper palm puts P_4 0.37 m
# from G at reset.
PLACEMENT_KEYPOINT = 10
# Ours: the pulley is 15 cm beyond P_0's tip, at its starting height, and
# the weight's hook starts 50 cm beneath the pulley: bringing P_4 to the
# palm lifts the weight about 0.35 m, so it still hangs free, 0.15 m below
# the pulley, when the task succeeds; the weight starts 0.16 m above the
# floor (-0.6 m).
PULLEY_OFFSET = 0.15  # m, towards the hand's right-hand side.
HANG_DEPTH = 0.50  # m.
# Ours: a stiff string constraint (time constant 2 physics steps).
STRING_SOLREF = (0.004, 1.0)


class Pull(grab.Grab):
  """Grabbing with a weight on P_0 over a pulley; G is the palm."""

  def __init__(self, config, weight_mass=None, **kwargs):
    """`weight_mass`: a fixed mass (kg, in (0, 0.4]), or None for the
    curriculum's; other kwargs as `base.DLOGoalTask`."""
    self._fixed_weight_mass = weight_mass
    super().__init__(config, **kwargs)

  def _build_props(self):
    self._pulley = props.Pulley()
    self._weight = props.Weight(
        mass=(props.MAX_WEIGHT_MASS if self._fixed_weight_mass is None
              else self._fixed_weight_mass))
    self._arena.attach(self._pulley)
    self._arena.attach(self._weight)
    self._string = self._arena.mjcf_model.tendon.add(
        'spatial', name='string', limited=True, range=[0, 1],
        solreflimit=STRING_SOLREF, width=0.003, rgba=[0.9, 0.9, 0.9, 1])
    self._string.add('site', site=self._dlo.first_tip_site)
    self._string.add('site', site=self._pulley.string_site)
    self._string.add('site', site=self._weight.hook_site)

  @property
  def pulley(self):
    return self._pulley

  @property
  def weight(self):
    return self._weight

  @property
  def string(self):
    return self._string

  def weight_mass(self, physics):
    return self._weight.mass(physics)

  def episode_weight_mass(self):
    """The weight's mass (kg) for an episode starting now."""
    if self._fixed_weight_mass is not None:
      return self._fixed_weight_mass
    if self.randomize:
      return randomization.weight_mass(self.successes)
    return props.MAX_WEIGHT_MASS

  def _initialize_props(self, physics, random_state):
    del random_state
    self._weight.set_mass(physics, self.episode_weight_mass())
    tip = self.dlo_start_tip()
    pulley = tip + PULLEY_OFFSET * self.hand.right_side_direction
    self._pulley.set_pose(physics, position=pulley)
    hook_offset = physics.bind(self._weight.hook_site).pos
    self._weight.set_pose(
        physics, position=pulley - np.array([0, 0, HANG_DEPTH]) - hook_offset)
    physics.bind(self._weight.slide_joint).qpos = 0.0
    physics.bind(self._weight.slide_joint).qvel = 0.0
    physics.forward()
    xpos = lambda site: physics.bind(site).xpos
    pulley_site = xpos(self._pulley.string_site)
    length = (np.linalg.norm(xpos(self._dlo.first_tip_site) - pulley_site)
              + np.linalg.norm(pulley_site - xpos(self._weight.hook_site)))
    physics.bind(self._string).range = [0.0, length]


def default_config():
  """Every number of the task (`config.TaskConfig`), as the paper states it
  or as this module derives it."""
  return config.TaskConfig(
      controlled_keypoint=CONTROLLED_KEYPOINT,
      success_distance=SUCCESS_DISTANCE,
      floor_height=FLOOR_HEIGHT,
      stiffness_type=STIFFNESS_TYPE,
      placement_keypoint=PLACEMENT_KEYPOINT,
      episode_steps=EPISODE_STEPS)
