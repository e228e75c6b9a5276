"""DLO grabbing, from the right and from the left (paper Sec. "DLO Grabbing").

The DLO starts straight across the hand, 10 cm above the upper palm, P_0 on
the hand's right-hand side and P_24 on its left, and falls freely. The hand must
bring X into the palm: X = P_2 (grab right: the DLO slides from right to
left) or X = P_22 (grab left).
"""

from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import config

SUCCESS_DISTANCE = 0.08  # d, m (paper "DLO Grabbing").
FLOOR_HEIGHT = -0.12  # m (paper "Hand-DLO placement").
STIFFNESS_TYPE = 'medium'  # paper "DLO parameters".
RIGHT_KEYPOINT = 2  # X = P_2.
LEFT_KEYPOINT = 22  # X = P_22.
# The keypoint placed over the upper palm, derived from the distances the
# paper reports X moving (Sec. "Experiment Results": grab right 0.6 m, grab
# left 0.35 m; an episode ends within d of G, so X starts about 0.6 + d and
# 0.35 + d from G). With the DLO's axis 10 cm above the upper palm, P_14 over
# it puts P_2 0.71 m and P_22 0.48 m from G at reset: of the keypoints, the
# least-squares fit to 0.68 m and 0.43 m (P_12, the middle, gives 0.60 m
# and 0.60 m).
PLACEMENT_KEYPOINT = 14


class Grab(base.DLOGoalTask):
  """G is the palm (its position at reset)."""

  def _sample_goal(self, physics, random_state):
    del random_state
    return self.palm_position(physics)


def default_config(controlled_keypoint):
  """Every number of the task (`config.TaskConfig`), as the paper states it
  or as this module derives it."""
  return config.TaskConfig(
      controlled_keypoint=controlled_keypoint,
      success_distance=SUCCESS_DISTANCE,
      floor_height=FLOOR_HEIGHT,
      stiffness_type=STIFFNESS_TYPE,
      placement_keypoint=PLACEMENT_KEYPOINT)
