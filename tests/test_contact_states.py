"""The contact-state tests agree with the definitions.

`geometry.contact_state_test` (what the task runs every control step: the C
test of `_contact.c` where it is built, else the definition) and
`contact_states` must give the answers of a reference written out here from
the definitions in `geometry`'s docstring: the surfaces' triangles built by
hand and a scalar Moller-Trumbore tried pair by pair -- so that, without the
compiled test, the NumPy definition is still checked against something other
than itself; `segment_triangle_intersections` must give that scalar test's
answers too.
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


def _plain_crossings(points, triangles, epsilon=1e-12):
  """Whether any segment of the polyline `points` crosses any of
  `triangles`: `_scalar_intersects` pair by pair, in plain Python floats
  (the reference's speed)."""
  edges = []
  for v0, v1, v2 in triangles:
    edges.append((v0, [v1[i] - v0[i] for i in range(3)],
                  [v2[i] - v0[i] for i in range(3)]))
  for a, b in zip(points[:-1], points[1:]):
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    for v0, e1, e2 in edges:
      p0, p1, p2 = d1 * e2[2] - d2 * e2[1], d2 * e2[0] - d0 * e2[2], (
          d0 * e2[1] - d1 * e2[0])
      det = e1[0] * p0 + e1[1] * p1 + e1[2] * p2
      if abs(det) < epsilon:
        continue
      s0, s1, s2 = a[0] - v0[0], a[1] - v0[1], a[2] - v0[2]
      u = (s0 * p0 + s1 * p1 + s2 * p2) / det
      if u < 0 or u > 1:
        continue
      q0, q1, q2 = s1 * e1[2] - s2 * e1[1], s2 * e1[0] - s0 * e1[2], (
          s0 * e1[1] - s1 * e1[0])
      v = (d0 * q0 + d1 * q1 + d2 * q2) / det
      t = (e2[0] * q0 + e2[1] * q1 + e2[2] * q2) / det
      if v >= 0 and u + v <= 1 and 0 <= t <= 1:
        return True
  return False


# geometry.DISABLED_SURFACE_HEIGHT, ours: the curtain's height, m.
_CURTAIN_HEIGHT = 0.15


def _reference_states(keypoints, thumb, index, wrist, base, surface='plane'):
  """(1_controlled, 1_disabled) from the definitions (`geometry`'s module
  docstring), written out: the thumb-index strip (t_k, f_k, t_{k+1}),
  (t_{k+1}, f_k, f_{k+1}); the disabled surface (T, W, B) and the curtain
  (W, B, B+up), (W, B+up, W+up), with T moved sideways onto the vertical
  plane through W and B for the 'vertical' reading."""
  t, f = thumb.tolist(), index.tolist()
  controlled_triangles = []
  for k in range(3):
    controlled_triangles += [(t[k], f[k], t[k + 1]),
                             (t[k + 1], f[k], f[k + 1])]
  tip = np.asarray(thumb[3], float)
  if surface == 'vertical':
    normal = np.cross(wrist - base, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    tip = tip - np.dot(tip - wrist, normal) * normal
  up = np.array([0.0, 0.0, _CURTAIN_HEIGHT])
  disabled_triangles = [(tip, wrist, base), (wrist, base, base + up),
                        (wrist, base + up, wrist + up)]
  disabled_triangles = [[list(v) for v in triangle]
                        for triangle in disabled_triangles]
  points = keypoints.tolist()
  return (_plain_crossings(points, controlled_triangles),
          _plain_crossings(points, disabled_triangles))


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
    expected = _reference_states(keypoints, thumb, index, wrist, base)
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
    expected = _reference_states(keypoints, thumb, index, wrist, base,
                                 surface)
    before = points.copy()
    assert test(points) == expected
    np.testing.assert_array_equal(points, before)  # The input is kept.
    seen.add(expected)
  assert seen == {(False, False), (True, False), (False, True), (True, True)}


# A hand-built scene with known answers: an open pinch whose web is the
# vertical strip from the thumb (x 0.30, y -0.05) to the index finger (x
# 0.34, y -0.01), z 0.02 to 0.10; the wrist and the base on the x axis, so
# the curtain is the plane y = 0 for x in [0, 0.213], z up to 0.15 m.
_THUMB = np.array([[0.30, -0.05, z] for z in (0.02, 0.05, 0.08, 0.10)])
_INDEX = np.array([[0.34, -0.01, z] for z in (0.02, 0.05, 0.08, 0.10)])
_WRIST, _BASE = np.array([0.213, 0.0, 0.01]), np.zeros(3)
# Along x at y -0.03 through the web (at x 0.32), starting beyond the
# thumb-wrist-base triangle (x <= 0.30) and the curtain.
_THROUGH_THE_PINCH = np.linspace([0.31, -0.03, 0.06], [0.6, -0.03, 0.06], 12)
# Across the forearm 10 cm up, through the curtain, far from the pinch.
_ACROSS_THE_FOREARM = np.linspace([0.1, -0.7, 0.10], [0.1, 0.7, 0.10], 13)
_SCENES = {
    'through_the_pinch': (_THROUGH_THE_PINCH, (True, False)),
    'across_the_forearm': (_ACROSS_THE_FOREARM, (False, True)),
    'both': (np.concatenate([_ACROSS_THE_FOREARM, _THROUGH_THE_PINCH]),
             (True, True)),
    'above_the_hand': (np.linspace([-0.5, -0.7, 1.0], [0.5, 0.7, 1.0], 25),
                       (False, False)),
    # The curtain's top (geometry.DISABLED_SURFACE_HEIGHT, ours: 0.15 m
    # above the forearm's axis) at x 0.1: 0.15 + 0.01 * 0.1 / 0.213 =
    # 0.1547 m; 1 mm under it and 1 mm over it.
    'just_under_the_curtain_top': (
        np.linspace([0.1, -0.7, 0.1537], [0.1, 0.7, 0.1537], 25),
        (False, True)),
    'just_over_the_curtain_top': (
        np.linspace([0.1, -0.7, 0.1557], [0.1, 0.7, 0.1557], 25),
        (False, False)),
}


@pytest.mark.parametrize('surface', geometry.DISABLED_SURFACES)
@pytest.mark.parametrize('compiled', [
    pytest.param(True, marks=needs_compiled), False])
@pytest.mark.parametrize('scene', sorted(_SCENES))
def test_contact_state_test_gives_the_known_answers(scene, compiled, surface):
  keypoints, answer = _SCENES[scene]
  test = geometry.contact_state_test(np.arange(len(keypoints)),
                                     len(keypoints) + np.arange(10),
                                     compiled=compiled, surface=surface)
  points = np.concatenate([keypoints, _THUMB, _INDEX, [_WRIST, _BASE]])
  assert test(points) == answer
  assert _reference_states(keypoints, _THUMB, _INDEX, _WRIST, _BASE,
                           surface) == answer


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
