"""Constructed states for the contact-state surfaces and reward terms."""

import types

import numpy as np
import pytest

from dexdlo_suite import geometry
from dexdlo_suite import rewards


def _line(start, end, n=25):
  return np.linspace(start, end, n)


class TestSegmentTriangle:
  TRIANGLE = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)

  def test_crossing_segment_hits(self):
    points = np.array([[0.2, 0.2, -1], [0.2, 0.2, 1]])
    assert geometry.segment_triangle_intersections(points, self.TRIANGLE)[0, 0]

  def test_segment_that_stops_short_misses(self):
    points = np.array([[0.2, 0.2, -1], [0.2, 0.2, -0.01]])
    assert not geometry.polyline_crosses(points, self.TRIANGLE)

  def test_segment_outside_triangle_misses(self):
    points = np.array([[0.8, 0.8, -1], [0.8, 0.8, 1]])
    assert not geometry.polyline_crosses(points, self.TRIANGLE)

  def test_only_the_crossing_segment_is_reported(self):
    points = np.array([[0.2, 0.2, -2], [0.2, 0.2, -1], [0.2, 0.2, 1],
                       [0.2, 0.2, 2]])
    hits = geometry.segment_triangle_intersections(points, self.TRIANGLE)
    np.testing.assert_array_equal(hits[:, 0], [False, True, False])

  def test_coplanar_segment_is_not_a_crossing(self):
    points = np.array([[0.1, 0.1, 0], [0.3, 0.1, 0]])
    assert not geometry.polyline_crosses(points, self.TRIANGLE)


# A thumb and an index finger held apart and upright, 4 cm apart along y,
# like an open pinch: the controlled surface is the vertical web between.
THUMB = np.array([[0.30, -0.05, 0.02], [0.30, -0.05, 0.05],
                  [0.30, -0.05, 0.08], [0.30, -0.05, 0.10]])
INDEX = np.array([[0.34, -0.01, 0.02], [0.34, -0.01, 0.05],
                  [0.34, -0.01, 0.08], [0.34, -0.01, 0.10]])


class TestControlledState:

  def test_surface_has_six_triangles_sharing_chain_points(self):
    triangles = geometry.controlled_surface(THUMB, INDEX)
    assert triangles.shape == (6, 3, 3)
    vertices = {tuple(v) for v in triangles.reshape(-1, 3)}
    assert vertices == {tuple(v) for v in np.vstack([THUMB, INDEX])}

  def test_dlo_between_thumb_and_index_is_controlled(self):
    # The DLO runs along x through the gap between the two fingers.
    dlo = _line([0.0, -0.03, 0.06], [0.6, -0.03, 0.06])
    assert geometry.is_controlled(dlo, THUMB, INDEX)

  def test_dlo_above_the_fingers_is_not_controlled(self):
    dlo = _line([0.0, -0.03, 0.15], [0.6, -0.03, 0.15])
    assert not geometry.is_controlled(dlo, THUMB, INDEX)

  def test_dlo_beside_the_pinch_is_not_controlled(self):
    dlo = _line([0.0, 0.10, 0.06], [0.6, 0.10, 0.06])
    assert not geometry.is_controlled(dlo, THUMB, INDEX)

  def test_bad_chain_shape_raises(self):
    with pytest.raises(ValueError, match=r'\(4, 3\)'):
      geometry.controlled_surface(THUMB[:3], INDEX)


# Hand points at the Menagerie rest pose (world frame): base at the origin,
# wrist on the forearm axis, thumb tip beside the palm on the -y side.
BASE = np.array([0.0, 0.0, 0.0])
WRIST = np.array([0.213, 0.0, 0.01])
THUMB_TIP = np.array([0.35, -0.108, 0.012])


class TestDisabledState:

  def test_dlo_across_the_forearm_is_disabled(self):
    dlo = _line([0.1, -0.7, 0.10], [0.1, 0.7, 0.10])
    assert geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_draped_over_the_wrist_is_disabled(self):
    y = np.linspace(-0.7, 0.7, 25)
    dlo = np.stack([np.full(25, 0.2), y, 0.08 - 0.3 * np.abs(y)], axis=1)
    assert geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_resting_on_the_palm_is_not_disabled(self):
    dlo = _line([0.29, -0.7, 0.042], [0.29, 0.7, 0.042])
    assert not geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_on_the_fingers_is_not_disabled(self):
    dlo = _line([0.40, -0.7, 0.04], [0.40, 0.7, 0.04])
    assert not geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_high_above_the_forearm_is_not_disabled(self):
    top = geometry.DISABLED_SURFACE_HEIGHT + 0.05
    dlo = _line([0.1, -0.7, top], [0.1, 0.7, top])
    assert not geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_under_the_thumb_crosses_the_thumb_wrist_plane(self):
    # Vertical strand through the plane (T, W, B) between thumb and wrist.
    inside = (THUMB_TIP + WRIST + BASE) / 3
    dlo = _line(inside - [0, 0, 0.05], inside + [0, 0, 0.05])
    assert geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)


class TestRewardTerms:

  def test_reach_reward_pays_progress_only_when_controlled(self):
    assert rewards.reach_reward(0.30, 0.29, controlled=True) == pytest.approx(
        rewards.PAPER_WEIGHTS.reach * 0.01)
    assert rewards.reach_reward(0.30, 0.29, controlled=False) == 0.0

  def test_reach_reward_always_charges_regress(self):
    for controlled in (True, False):
      assert rewards.reach_reward(
          0.29, 0.30, controlled=controlled) == pytest.approx(
              -rewards.PAPER_WEIGHTS.reach * 0.01)

  def test_ungated_reach_reward_pays_progress_anyway(self):
    assert rewards.reach_reward(
        0.30, 0.29, controlled=False, gated=False) == pytest.approx(
            rewards.PAPER_WEIGHTS.reach * 0.01)

  def test_indicator_terms_scale_their_weight(self):
    for term, weight in ((rewards.disabled_reward, -3.0),
                         (rewards.success_reward, 5.0),
                         (rewards.failure_reward, -7.0)):
      assert term(True, weight) == weight
      assert term(False, weight) == 0.0

  def test_drop_by_floor_clearance(self):
    palm = np.zeros(3)
    floor = -0.12
    low = _line([0, -0.7, floor + 0.04], [0, 0.7, floor + 0.04])
    high = low + [0, 0, 0.02]
    assert rewards.is_dropped(low, palm, floor, palm_rule_armed=False)
    assert not rewards.is_dropped(high, palm, floor, palm_rule_armed=False)

  def test_drop_by_palm_distance_only_when_armed(self):
    palm = np.zeros(3)
    far = _line([0, -0.7, 0.11], [0, 0.7, 0.11])
    near = far - [0, 0, 0.02]
    assert rewards.is_dropped(far, palm, -0.6, palm_rule_armed=True)
    assert not rewards.is_dropped(far, palm, -0.6, palm_rule_armed=False)
    assert not rewards.is_dropped(near, palm, -0.6, palm_rule_armed=True)

  def test_palm_rule_arms_within_its_distance_and_stays_armed(self):
    # A DLO falling from 12 cm is not dropped; once it came within 10 cm,
    # leaving is a drop.
    assert not rewards.palm_rule_armed(False, 0.12)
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


# A thumb flexed over the palm: its tip above the palm's middle, on the
# thumb's side of the forearm's axis and over a DLO held on the palm.
FLEXED_THUMB_TIP = np.array([0.30, -0.06, 0.07])


class TestVerticalDisabledSurface:
  """The 'vertical' reading (paper: "the vertical surface from the thumb to
  the wrist and the base"): T moved sideways onto the vertical plane
  through W and B."""

  def test_thumb_tip_moves_sideways_onto_the_forearm_plane(self):
    # W and B on y = 0: the plane is y = 0; x and z stay.
    moved = geometry.vertical_thumb_tip(THUMB_TIP, WRIST, BASE)
    np.testing.assert_allclose(moved, [0.35, 0.0, 0.012], atol=1e-12)
    # A forearm along the diagonal x = y: the plane through it, vertical.
    tip = geometry.vertical_thumb_tip([1.0, 0.0, 0.3], [1.0, 1.0, 0.0],
                                      [0.0, 0.0, 0.0])
    np.testing.assert_allclose(tip, [0.5, 0.5, 0.3], atol=1e-12)

  def test_the_surface_is_one_vertical_plane(self):
    triangles = geometry.disabled_surface(FLEXED_THUMB_TIP, WRIST, BASE,
                                          surface='vertical')
    np.testing.assert_allclose(triangles[..., 1], 0.0, atol=1e-12)
    # The curtain over the forearm is the plane reading's.
    np.testing.assert_array_equal(
        triangles[1:], geometry.disabled_surface(FLEXED_THUMB_TIP, WRIST,
                                                 BASE)[1:])

  def test_dlo_under_the_flexed_thumbs_tip_rising_across_the_palm(self):
    # At x = 0.27 m the DLO passes under the thumb's tip (y -0.046 m, z
    # 0.056 m, inside the tilted plane (T, W, B)) and rises across the
    # palm: it reaches the forearm's vertical plane y = 0 at z 0.080 m,
    # above the vertical triangle (T', W, B), whose top there is B-T' at
    # 0.27 / 0.30 * 0.07 = 0.063 m.
    y = np.linspace(-0.7, 0.7, 25)
    dlo = np.stack([np.full(25, 0.27), y, 0.056 + 0.52 * (y + 0.046)],
                   axis=1)
    assert geometry.is_disabled(dlo, FLEXED_THUMB_TIP, WRIST, BASE)
    assert not geometry.is_disabled(dlo, FLEXED_THUMB_TIP, WRIST, BASE,
                                    surface='vertical')
    # Lowered into the vertical triangle (z 0.056 m at y = 0), it crosses
    # the vertical reading's surface too.
    dlo[:, 2] -= 0.024
    assert geometry.is_disabled(dlo, FLEXED_THUMB_TIP, WRIST, BASE,
                                surface='vertical')

  @pytest.mark.parametrize('surface', geometry.DISABLED_SURFACES)
  def test_dlo_across_the_forearm_is_disabled_in_both(self, surface):
    dlo = _line([0.1, -0.7, 0.10], [0.1, 0.7, 0.10])
    assert geometry.is_disabled(dlo, FLEXED_THUMB_TIP, WRIST, BASE,
                                surface=surface)

  def test_an_unknown_surface_is_refused(self):
    with pytest.raises(ValueError, match=r"one of \('plane', 'vertical'\)"):
      geometry.disabled_surface(THUMB_TIP, WRIST, BASE, surface='curved')
