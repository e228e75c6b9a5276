"""The DexDLO reward terms and episode-end conditions, as pure functions.

Paper Sec. "DexDLO Framework", "Reward Function":
  r = r_reach + r_disabled + r_success + r_failure.
"""

import numpy as np

REACH_WEIGHT = 100.0  # lambda_1
DISABLED_WEIGHT = -1.0  # lambda_2
SUCCESS_WEIGHT = 100.0  # lambda_3
FAILURE_WEIGHT = -100.0  # lambda_4

# Success: ||X - G|| < d "for more than 5 timesteps without leaving": the
# episode succeeds on the 6th consecutive control step inside d.
SUCCESS_DWELL_STEPS = 5
# Failure: "staying in the disabled state for over 50 timesteps", i.e. on the
# 51st consecutive disabled control step.
DISABLED_LIMIT_STEPS = 50
# Drop failure: nearest keypoint farther than 10 cm from the palm, m ...
DROP_PALM_DISTANCE = 0.10
# ... or highest keypoint less than 5 cm above the floor, m.
DROP_FLOOR_CLEARANCE = 0.05


def reach_reward(previous_distance, distance, controlled, gated=True):
  """r_reach = lambda_1 * Delta, Delta = ||X_{t-1} - G|| - ||X_t - G||.

  The positive part is paid only in the controlled state (1_controlled); a
  negative Delta is always paid. `gated=False` is the paper's ablation that
  drops the controlled-state gating.
  """
  delta = previous_distance - distance
  if delta >= 0 and gated and not controlled:
    return 0.0
  return REACH_WEIGHT * delta


def disabled_reward(disabled):
  """r_disabled = lambda_2 * 1_disabled."""
  return DISABLED_WEIGHT * float(disabled)


def success_reward(success):
  """r_success = lambda_3 * 1_success."""
  return SUCCESS_WEIGHT * float(success)


def failure_reward(failure):
  """r_failure = lambda_4 * 1_failure."""
  return FAILURE_WEIGHT * float(failure)


def counts_toward_success(distance, success_distance, controlled,
                          needs_control):
  """Whether a control step counts toward the success dwell: ||X - G|| < d
  and, where the task needs it (bend), the DLO in the controlled state."""
  return distance < success_distance and (controlled or not needs_control)


def nearest_palm_distance(keypoints, palm):
  """Distance from the palm to the nearest keypoint, m."""
  return float(np.min(np.linalg.norm(np.asarray(keypoints) - palm, axis=-1)))


def is_dropped(keypoints, palm, floor_height, palm_rule_armed=True):
  """The DLO dropped away from the hand (the paper's first failure case).

  Dropped when the highest keypoint is less than `DROP_FLOOR_CLEARANCE` above
  the floor, or -- once armed (`palm_rule_armed`) -- when the nearest
  keypoint is farther than `DROP_PALM_DISTANCE` from the palm.
  """
  keypoints = np.asarray(keypoints)
  return is_dropped_by(keypoints[:, 2].max(),
                       nearest_palm_distance(keypoints, palm), floor_height,
                       palm_rule_armed)


def palm_rule_armed(armed, nearest_palm):
  """Whether the palm-distance drop rule applies from this step on.

  A DLO can only "drop away from the hand" once it has been on it: the rule
  is armed the first time the nearest keypoint comes within
  `DROP_PALM_DISTANCE` of the palm, and stays armed for the episode. Every
  task starts the DLO 10 cm above the upper palm, at or beyond the rule's
  distance; a DLO that never comes near the hand is caught by the floor
  rule (or, when an end is pinned, by the episode's step limit).
  """
  return bool(armed or nearest_palm <= DROP_PALM_DISTANCE)


def is_dropped_by(highest_keypoint, nearest_palm, floor_height,
                  palm_rule_armed=True):
  """`is_dropped` from the two numbers it tests: the highest keypoint's z
  and `nearest_palm_distance` (the task has both at hand every step)."""
  if highest_keypoint - floor_height < DROP_FLOOR_CLEARANCE:
    return True
  return bool(palm_rule_armed and nearest_palm > DROP_PALM_DISTANCE)
