"""The compiled contact-state test agrees with the definitions.

`geometry.contact_state_test` (what the task runs every control step: the C
test of `_contact.c` where it is built, else the definition) and
`contact_states` must give the answers of `is_controlled` / `is_disabled`,
and `segment_triangle_intersections` those of a scalar Moller-Trumbore
written out pair by pair.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

from dexdlo_suite import geometry

needs_compiled = pytest.mark.skipif(
    geometry._contact is None,  # pylint: disable=protected-access
    reason='dexdlo_suite._contact is not built (no C compiler when the '
    'package was installed).')


def _scalar_intersects(a, b, triangle, epsilon=1e-12):
  """Moller-Trumbore for one segment [a, b] and one triangle, plain floats."""
  v0, v1, v2 = triangle
  direction = b - a
  edge1, edge2 = v1 - v0, v2 - v0
  p = np.cross(direction, edge2)
  det = float(np.dot(edge1, p))
  if abs(det) < epsilon:
    return False
  s = a - v0
  u = float(np.dot(s, p)) / det
  q = np.cross(s, edge1)
  v = float(np.dot(direction, q)) / det
  t = float(np.dot(edge2, q)) / det
  return u >= 0 and v >= 0 and u + v <= 1 and 0 <= t <= 1


def _random_scene(rng):
  """A 25-keypoint polyline near a random hand-sized set of surface points."""
  thumb = rng.normal(scale=0.05, size=(4, 3))
  index = rng.normal(scale=0.05, size=(4, 3)) + [0.05, 0, 0]
  wrist, base = rng.normal(scale=0.05, size=(2, 3)) - [0.1, 0, 0]
  start = rng.normal(scale=0.1, size=3)
  steps = rng.normal(scale=0.03, size=(24, 3))
  keypoints = np.concatenate([[start], start + np.cumsum(steps, axis=0)])
  return keypoints, thumb, index, wrist, base


def test_batched_intersections_match_the_scalar_test():
  rng = np.random.default_rng(0)
  hits = 0
  for _ in range(200):
    points = rng.normal(scale=0.3, size=(6, 3))
    triangles = rng.normal(scale=0.3, size=(4, 3, 3))
    batched = geometry.segment_triangle_intersections(points, triangles)
    expected = np.array([[_scalar_intersects(points[i], points[i + 1], tri)
                          for tri in triangles] for i in range(5)])
    np.testing.assert_array_equal(batched, expected)
    hits += expected.sum()
  assert hits > 50  # the comparison covered crossings, not only misses


def test_contact_states_match_is_controlled_and_is_disabled():
  rng = np.random.default_rng(1)
  seen = set()
  for _ in range(1500):
    keypoints, thumb, index, wrist, base = _random_scene(rng)
    surface_points = np.concatenate([thumb, index, [wrist, base]])
    expected = (geometry.is_controlled(keypoints, thumb, index),
                geometry.is_disabled(keypoints, thumb[3], wrist, base))
    assert geometry.contact_states(keypoints, surface_points) == expected
    seen.add(expected)
  # Every combination of the two states occurred.
  assert seen == {(False, False), (True, False), (False, True), (True, True)}


def test_contact_states_far_from_the_hand_are_both_false():
  keypoints = np.stack([np.linspace(-1, 1, 25), np.full(25, 2.0),
                        np.zeros(25)], axis=1)
  surface_points = np.random.default_rng(2).normal(scale=0.05, size=(10, 3))
  assert geometry.contact_states(keypoints, surface_points) == (False, False)


def test_contact_states_rejects_a_wrong_surface_point_count():
  with pytest.raises(ValueError, match=r'\(10, 3\)'):
    geometry.contact_states(np.zeros((25, 3)), np.zeros((9, 3)))


@pytest.mark.parametrize('surface', geometry.DISABLED_SURFACES)
@pytest.mark.parametrize('compiled', [
    pytest.param(True, marks=needs_compiled), False])
def test_contact_state_test_matches_the_definitions(compiled, surface):
  """Both tests, with the points in scattered rows of a larger array (as
  the task's gathered sites are)."""
  rng = np.random.default_rng(3)
  order = rng.permutation(40)  # 25 keypoints, 10 surface points, 5 others.
  test = geometry.contact_state_test(order[:25], order[25:35],
                                     compiled=compiled, surface=surface)
  seen = set()
  for _ in range(1500):
    keypoints, thumb, index, wrist, base = _random_scene(rng)
    points = rng.normal(size=(40, 3))
    points[order[:35]] = np.concatenate([keypoints, thumb, index,
                                         [wrist, base]])
    expected = (geometry.is_controlled(keypoints, thumb, index),
                geometry.is_disabled(keypoints, thumb[3], wrist, base,
                                     surface=surface))
    before = points.copy()
    assert test(points) == expected
    np.testing.assert_array_equal(points, before)  # The input is kept.
    seen.add(expected)
  assert seen == {(False, False), (True, False), (False, True), (True, True)}


def test_contact_state_test_checks_its_rows():
  with pytest.raises(ValueError, match='10 surface rows'):
    geometry.contact_state_test(np.arange(25), np.arange(25, 34))
  with pytest.raises(ValueError, match='at least 2'):
    geometry.contact_state_test(np.arange(1), np.arange(1, 11))


@needs_compiled
def test_the_compiled_test_checks_its_arguments():
  test = geometry.contact_state_test(np.arange(25), np.arange(25, 35),
                                     compiled=True)
  points = np.zeros((35, 3))
  assert test(points) == (False, False)
  with pytest.raises(ValueError, match='points must be a 2-D array'):
    test(points.astype(np.float32))
  with pytest.raises(ValueError, match=r'shape \(R, 3\)'):
    test(np.zeros((35, 4)))
  with pytest.raises(IndexError, match='outside the 30 points'):
    test(np.zeros((30, 3)))
  with pytest.raises(TypeError, match='C-contiguous'):
    test(np.zeros((3, 35)).T)


@pytest.mark.parametrize('value, compiled', [
    ('definition', False), pytest.param('compiled', True, marks=needs_compiled),
    ('fortran', None)])
def test_the_environment_variable_picks_the_test(value, compiled):
  result = subprocess.run(
      [sys.executable, '-c',
       'from dexdlo_suite import geometry; print(geometry.COMPILED)'],
      env=dict(os.environ, DEXDLO_CONTACT_TEST=value), capture_output=True,
      text=True, timeout=60)
  if compiled is None:
    assert result.returncode != 0
    assert ("DEXDLO_CONTACT_TEST must be one of ('compiled', 'definition')"
            in result.stderr)
  else:
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == str(compiled)
