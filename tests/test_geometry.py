"""Constructed states for the contact-state surfaces."""

import numpy as np
import pytest

from dexdlo_suite import geometry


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
    top = 0.20  # Above the curtain, 0.15 m (ours, DISABLED_SURFACE_HEIGHT).
    dlo = _line([0.1, -0.7, top], [0.1, 0.7, top])
    assert not geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)

  def test_dlo_under_the_thumb_crosses_the_thumb_wrist_plane(self):
    # Vertical strand through the plane (T, W, B) between thumb and wrist.
    inside = (THUMB_TIP + WRIST + BASE) / 3
    dlo = _line(inside - [0, 0, 0.05], inside + [0, 0, 0.05])
    assert geometry.is_disabled(dlo, THUMB_TIP, WRIST, BASE)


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
