"""The DexDLO reward terms and episode-end conditions, as pure functions.

Paper Sec. "DexDLO Framework", "Reward Function":
  r = r_reach + r_disabled + r_success + r_failure.

`step_outcome` composes them into one control step's bookkeeping
(`EpisodeStatus`): the task measures, this module decides.
"""

import dataclasses
from typing import Mapping, Optional

import numpy as np


# The reward ablations (paper "Ablation Studies on Reward Function and
# Observations"; task kwarg `reward_ablations`, any combination).
REWARD_ABLATIONS = (
    'no_controlled_gating',  # r_reach's positive part without 1_controlled.
    'no_disabled',  # no r_disabled and no disabled-state failure.
)


@dataclasses.dataclass(frozen=True)
class RewardWeights:
  """lambda_1..lambda_4 (paper Sec. "Reward Function"); a task's
  `TaskConfig.reward_weights`, so a reweighting is a config override."""
  reach: float = 100.0  # lambda_1, per m of progress.
  disabled: float = -1.0  # lambda_2, per disabled step.
  success: float = 100.0  # lambda_3, once.
  failure: float = -100.0  # lambda_4, once.


PAPER_WEIGHTS = RewardWeights()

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


def reach_reward(previous_distance, distance, controlled, gated=True,
                 weight=PAPER_WEIGHTS.reach):
  """r_reach = lambda_1 * Delta, Delta = ||X_{t-1} - G|| - ||X_t - G||.

  The positive part is paid only in the controlled state (1_controlled); a
  negative Delta is always paid. `gated=False` is the paper's ablation that
  drops the controlled-state gating.
  """
  delta = previous_distance - distance
  if delta >= 0 and gated and not controlled:
    return 0.0
  return weight * delta


def disabled_reward(disabled, weight=PAPER_WEIGHTS.disabled):
  """r_disabled = lambda_2 * 1_disabled."""
  return weight * float(disabled)


def success_reward(success, weight=PAPER_WEIGHTS.success):
  """r_success = lambda_3 * 1_success."""
  return weight * float(success)


def failure_reward(failure, weight=PAPER_WEIGHTS.failure):
  """r_failure = lambda_4 * 1_failure."""
  return weight * float(failure)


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


@dataclasses.dataclass(frozen=True)
class EpisodeStatus:
  """An episode's bookkeeping after a control step (`EpisodeStatus()` at
  reset, before the first measurement)."""
  steps: int = 0  # control steps taken
  success_streak: int = 0  # consecutive steps counting toward success
  disabled_streak: int = 0  # consecutive disabled steps (with r_disabled)
  palm_rule_armed: bool = False  # see `palm_rule_armed`
  success: bool = False
  failure: bool = False
  # 'dropped', 'disabled_too_long', 'physics_divergence', or None.
  failure_reason: Optional[str] = None
  divergence_cause: Optional[str] = None  # what a divergence was
  reward_terms: Mapping[str, float] = dataclasses.field(default_factory=dict)
  reward: float = 0.0


def step_outcome(previous, state, status, config, gated=True,
                 disabled_terms=True):
  """The `EpisodeStatus` after one control step, from what was measured.

  Args:
    previous: the previous step's measurement (its `distance` is used).
    state: this step's measurement: `distance` (||X - G||, m), `controlled`,
      `disabled`, `highest_keypoint` (z, m) and `nearest_palm` (m).
    status: the `EpisodeStatus` before this step.
    config: the task's `success_distance`, `success_needs_control`,
      `floor_height` and `reward_weights`.
    gated: pay the positive reach reward only when controlled (False: the
      `no_controlled_gating` ablation).
    disabled_terms: r_disabled and the disabled failure apply (False: the
      `no_disabled` ablation).
  """
  armed = palm_rule_armed(status.palm_rule_armed, state.nearest_palm)
  success_streak = (status.success_streak + 1 if counts_toward_success(
      state.distance, config.success_distance, state.controlled,
      config.success_needs_control) else 0)
  disabled_streak = (status.disabled_streak + 1
                     if state.disabled and disabled_terms else 0)
  success = success_streak > SUCCESS_DWELL_STEPS
  dropped = is_dropped_by(state.highest_keypoint, state.nearest_palm,
                          config.floor_height, armed)
  too_long_disabled = disabled_streak > DISABLED_LIMIT_STEPS
  failure = (not success) and (dropped or too_long_disabled)
  failure_reason = status.failure_reason
  if failure:
    failure_reason = 'dropped' if dropped else 'disabled_too_long'
  weights = config.reward_weights
  terms = {
      'reach': reach_reward(previous.distance, state.distance,
                            state.controlled, gated, weights.reach),
      'disabled': (disabled_reward(state.disabled, weights.disabled)
                   if disabled_terms else 0.0),
      'success': success_reward(success, weights.success),
      'failure': failure_reward(failure, weights.failure),
  }
  return EpisodeStatus(
      steps=status.steps + 1, success_streak=success_streak,
      disabled_streak=disabled_streak, palm_rule_armed=armed,
      success=success, failure=failure, failure_reason=failure_reason,
      reward_terms=terms, reward=float(sum(terms.values())))


def diverged_outcome(status, cause):
  """The `EpisodeStatus` of a step whose physics diverged: a failure with
  reward 0 (as composer gives when it catches a PhysicsError)."""
  return dataclasses.replace(
      status, steps=status.steps + 1, success=False, failure=True,
      failure_reason='physics_divergence', divergence_cause=cause,
      reward_terms={'reach': 0.0, 'disabled': 0.0, 'success': 0.0,
                    'failure': 0.0},
      reward=0.0)
