"""DLO bending (paper Sec. "DLO Bending").

P_0's end-tip is fixed; the hand is fixed 10 cm beneath P_20's initial
position; X = P_11. G lies 0.1 to 0.4 m beneath X's initial position, and
only its height counts: the distance used by r_reach and by the success
test is |z(X) - z(G)|.

Success needs the hand to hold the DLO: |z(X) - z(G)| < d for more than 5
control steps in the controlled state. The paper's bending is done by "the
hand [that] grasps near to one end-tip" (Fig. "Five example tasks", (e)),
and "a DLO held by the hand with the thumb and index finger is in the
controlled state" (Sec. "Reward Function"). Without it, a hand that lets
the DLO slide off passes X through every goal height on its way down
before the drop rule can end the episode: gravity alone would succeed.
"""

from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import config

SUCCESS_DISTANCE = 0.05  # d, m (paper).
FLOOR_HEIGHT = -0.6  # m (paper "Hand-DLO placement").
STIFFNESS_TYPE = 'medium'  # paper "DLO parameters".
CONTROLLED_KEYPOINT = 11  # X = P_11.
HAND_KEYPOINT = 20  # the hand is 10 cm beneath P_20.
GOAL_DEPTH_RANGE = (0.1, 0.4)  # m beneath X's initial position (paper).


class Bend(base.DLOGoalTask):

  def _sample_goal(self, physics, random_state):
    x0 = self.step_keypoints(physics)[CONTROLLED_KEYPOINT]
    depth = random_state.uniform(*GOAL_DEPTH_RANGE)
    return x0 - [0.0, 0.0, depth]

  def goal_distance(self, keypoint, goal):
    return float(abs(keypoint[2] - goal[2]))


def default_config():
  """Every number of the task (`config.TaskConfig`), as the paper states it
  or as this module derives it."""
  return config.TaskConfig(
      controlled_keypoint=CONTROLLED_KEYPOINT,
      success_distance=SUCCESS_DISTANCE,
      floor_height=FLOOR_HEIGHT,
      stiffness_type=STIFFNESS_TYPE,
      placement_keypoint=HAND_KEYPOINT,
      anchored_end='first',
      success_needs_control=True)
