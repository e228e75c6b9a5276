"""DLO end-tip position control (paper Sec. "DLO End-tip position control").

X = P_0; the hand is fixed 10 cm beneath P_7; P_24's end-tip is fixed. G is
drawn uniformly from the ball of radius 0.1 m centred midway between X's
initial position and the palm.
"""

import numpy as np

from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import config

SUCCESS_DISTANCE = 0.05  # d, m (paper).
FLOOR_HEIGHT = -0.12  # m (paper "Hand-DLO placement").
STIFFNESS_TYPE = 'stiff'  # paper "DLO parameters".
CONTROLLED_KEYPOINT = 0  # X = P_0.
HAND_KEYPOINT = 7  # the hand is 10 cm beneath P_7.
GOAL_BALL_RADIUS = 0.1  # m (paper).


class EndTipControl(base.DLOGoalTask):

  def _sample_goal(self, physics, random_state):
    x0 = self.step_keypoints(physics)[CONTROLLED_KEYPOINT]
    centre = 0.5 * (x0 + self.palm_position(physics))
    direction = random_state.normal(size=3)
    direction /= np.linalg.norm(direction)
    radius = GOAL_BALL_RADIUS * random_state.uniform() ** (1.0 / 3.0)
    return centre + radius * direction


def default_config():
  """Every number of the task (`config.TaskConfig`), as the paper states it
  or as this module derives it."""
  return config.TaskConfig(
      controlled_keypoint=CONTROLLED_KEYPOINT,
      success_distance=SUCCESS_DISTANCE,
      floor_height=FLOOR_HEIGHT,
      stiffness_type=STIFFNESS_TYPE,
      placement_keypoint=HAND_KEYPOINT,
      anchored_end='last')
