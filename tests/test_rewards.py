"""The reward terms and the episode-end conditions (`dexdlo_suite.rewards`)
on constructed measurements, against the paper's numbers written as
literals (Sec. "Reward Function"): lambda_1..4 = 100, -1, 100, -100; success
after more than 5 steps within d; failure after more than 50 disabled
steps, or on a drop (nearest keypoint over 10 cm from the palm, highest
under 5 cm above the floor)."""

import types

import numpy as np
import pytest

from dexdlo_suite import rewards


def _line(start, end, n=25):
  return np.linspace(start, end, n)


class TestRewardTerms:

  def test_reach_reward_is_100_per_m_of_progress_when_controlled(self):
    # lambda_1 = 100: 1 cm of progress pays 1.
    assert rewards.reach_reward(0.30, 0.29, controlled=True) == pytest.approx(
        1.0)
    assert rewards.reach_reward(0.30, 0.29, controlled=False) == 0.0
    assert rewards.reach_reward(0.30, 0.30, controlled=False) == 0.0

  def test_reach_reward_always_charges_regress(self):
    for controlled in (True, False):
      assert rewards.reach_reward(
          0.29, 0.30, controlled=controlled) == pytest.approx(-1.0)

  def test_ungated_reach_reward_pays_progress_anyway(self):
    assert rewards.reach_reward(
        0.30, 0.29, controlled=False, gated=False) == pytest.approx(1.0)

  def test_the_indicator_terms_default_to_the_papers_weights(self):
    # lambda_2 = -1, lambda_3 = 100, lambda_4 = -100.
    assert (rewards.disabled_reward(True), rewards.success_reward(True),
            rewards.failure_reward(True)) == (-1.0, 100.0, -100.0)
    assert (rewards.disabled_reward(False), rewards.success_reward(False),
            rewards.failure_reward(False)) == (0.0, 0.0, 0.0)

  def test_indicator_terms_scale_their_weight(self):
    for term, weight in ((rewards.disabled_reward, -3.0),
                         (rewards.success_reward, 5.0),
                         (rewards.failure_reward, -7.0)):
      assert term(True, weight) == weight
      assert term(False, weight) == 0.0

  def test_a_step_counts_toward_success_strictly_within_d(self):
    assert rewards.counts_toward_success(0.0799, 0.08, False, False)
    assert not rewards.counts_toward_success(0.08, 0.08, False, False)
    # Bend also needs the controlled state.
    assert not rewards.counts_toward_success(0.01, 0.05, False, True)
    assert rewards.counts_toward_success(0.01, 0.05, True, True)

  def test_nearest_palm_distance(self):
    keypoints = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 0.12], [1.0, 1.0, 1.0]])
    assert rewards.nearest_palm_distance(keypoints, np.zeros(3)) == (
        pytest.approx(0.12))


class TestDropRules:
  """Paper "Failure reward": "the distance from the nearest DLO keypoint to
  the palm is further than 10cm, or the highest DLO keypoint is less than
  5cm above the floor"."""

  @pytest.mark.parametrize('clearance, dropped', [
      (0.0499, True), (0.0501, False), (0.04, True), (0.06, False)])
  def test_drop_by_floor_clearance(self, clearance, dropped):
    floor = -0.12
    keypoints = _line([0, -0.7, floor + clearance], [0, 0.7, floor + clearance])
    assert rewards.is_dropped(keypoints, np.zeros(3), floor,
                              palm_rule_armed=False) == dropped
    assert rewards.is_dropped_by(floor + clearance, 0.0, floor,
                                 palm_rule_armed=False) == dropped

  @pytest.mark.parametrize('distance, dropped', [
      (0.1001, True), (0.0999, False), (0.11, True), (0.09, False)])
  def test_drop_by_palm_distance_only_when_armed(self, distance, dropped):
    # A straight DLO whose middle keypoint is `distance` above the palm.
    keypoints = _line([0, -0.7, distance], [0, 0.7, distance])
    assert rewards.is_dropped(keypoints, np.zeros(3), -0.6,
                              palm_rule_armed=True) == dropped
    assert not rewards.is_dropped(keypoints, np.zeros(3), -0.6,
                                  palm_rule_armed=False)

  def test_palm_rule_arms_within_10_cm_and_stays_armed(self):
    # A DLO falling from 12 cm is not dropped; once it came within 10 cm,
    # leaving is a drop.
    assert not rewards.palm_rule_armed(False, 0.12)
    assert not rewards.palm_rule_armed(False, 0.1001)
    assert rewards.palm_rule_armed(False, 0.10)
    assert rewards.palm_rule_armed(True, 0.5)
    armed = False
    for distance in (0.12, 0.11, 0.09, 0.15):
      armed = rewards.palm_rule_armed(armed, distance)
    assert armed
    far = _line([0, -0.7, 0.15], [0, 0.7, 0.15])
    assert rewards.is_dropped(far, np.zeros(3), -0.6, palm_rule_armed=armed)


class TestStepOutcome:
  """`rewards.step_outcome` on constructed measurements."""

  CONFIG = types.SimpleNamespace(success_distance=0.08, floor_height=-0.12,
                                 success_needs_control=False,
                                 reward_weights=rewards.PAPER_WEIGHTS)

  @staticmethod
  def measured(distance=0.5, controlled=False, disabled=False,
               highest_keypoint=0.1, nearest_palm=0.05):
    return types.SimpleNamespace(
        distance=distance, controlled=controlled, disabled=disabled,
        highest_keypoint=highest_keypoint, nearest_palm=nearest_palm)

  def run(self, states, config=None, **settings):
    status = rewards.EpisodeStatus()
    statuses = []
    for previous, state in zip(states, states[1:]):
      status = rewards.step_outcome(previous, state, status,
                                    config or self.CONFIG, **settings)
      statuses.append(status)
    return statuses

  def test_success_on_the_sixth_step_within_d(self):
    # "for more than 5 timesteps without leaving".
    statuses = self.run([self.measured(0.5)] + [self.measured(0.05)] * 6)
    assert [s.success for s in statuses] == [False] * 5 + [True]
    assert statuses[-1].reward_terms['success'] == 100.0
    assert statuses[-1].steps == 6
    assert statuses[-1].reward == pytest.approx(
        sum(statuses[-1].reward_terms.values()))

  def test_leaving_d_restarts_the_dwell(self):
    inside, outside = self.measured(0.05), self.measured(0.09)
    statuses = self.run([inside] * 5 + [outside] + [inside] * 5)
    assert not any(s.success for s in statuses)
    assert statuses[-1].success_streak == 5

  def test_bend_counts_only_controlled_steps(self):
    config = types.SimpleNamespace(**{**vars(self.CONFIG),
                                      'success_needs_control': True})
    loose = self.run([self.measured(0.01)] * 7, config)
    held = self.run([self.measured(0.01, controlled=True)] * 7, config)
    assert not loose[-1].success and held[-1].success

  def test_the_reward_is_the_sum_of_the_four_terms(self):
    # Controlled progress of 2 cm while disabled: 100 * 0.02 - 1 = 1.
    statuses = self.run([self.measured(0.30),
                         self.measured(0.28, controlled=True, disabled=True)])
    assert statuses[-1].reward_terms == pytest.approx(
        {'reach': 2.0, 'disabled': -1.0, 'success': 0.0, 'failure': 0.0})
    assert statuses[-1].reward == pytest.approx(1.0)

  def test_disabled_for_more_than_50_steps_fails_on_the_51st(self):
    states = [self.measured()] + [self.measured(disabled=True)] * 51
    statuses = self.run(states)
    assert [s.failure for s in statuses] == [False] * 50 + [True]
    assert statuses[-1].failure_reason == 'disabled_too_long'
    assert [s.reward_terms['disabled'] for s in statuses] == [-1.0] * 51
    assert statuses[-1].reward_terms['failure'] == -100.0
    # A step out of the disabled state restarts the count.
    interrupted = self.run([self.measured()] + [self.measured(disabled=True)]
                           * 30 + [self.measured()]
                           + [self.measured(disabled=True)] * 50)
    assert not any(s.failure for s in interrupted)

  def test_without_the_disabled_terms_disabled_is_free(self):
    statuses = self.run([self.measured()] + [self.measured(disabled=True)]
                        * 60, disabled_terms=False)
    assert not any(s.failure for s in statuses)
    assert {s.reward_terms['disabled'] for s in statuses} == {0.0}

  def test_drops_by_the_floor_and_by_the_armed_palm_rule(self):
    on_floor = self.run([self.measured(), self.measured(
        highest_keypoint=self.CONFIG.floor_height + 0.04)])
    assert on_floor[-1].failure_reason == 'dropped'
    # Falling from 12 cm: not armed, not dropped; once within 10 cm,
    # moving away is a drop.
    falling = self.run([self.measured(nearest_palm=d)
                        for d in (0.12, 0.12, 0.11, 0.09, 0.11)])
    assert [s.palm_rule_armed for s in falling] == [False, False, True, True]
    assert [s.failure for s in falling] == [False, False, False, True]
    assert falling[-1].reward_terms['failure'] == -100.0

  def test_a_drop_on_the_step_of_success_is_not_a_failure(self):
    dropped = self.measured(0.05, nearest_palm=0.2)
    before = self.run([self.measured(0.05)] * 5 + [dropped])  # 5th step
    assert before[-1].failure and not before[-1].success
    on = self.run([self.measured(0.05)] * 6 + [dropped])  # 6th step
    assert on[-1].success and not on[-1].failure

  def test_divergence_is_a_failure_with_zero_reward(self):
    status = rewards.diverged_outcome(rewards.EpisodeStatus(steps=3),
                                      'non-finite state')
    assert (status.failure, status.success, status.steps) == (True, False, 4)
    assert status.failure_reason == 'physics_divergence'
    assert status.divergence_cause == 'non-finite state'
    assert status.reward == 0.0 and set(status.reward_terms.values()) == {0.0}
