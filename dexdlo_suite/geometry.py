r"""Contact-state geometry: pure functions of arrays, no MuJoCo.

The paper (Fig. "Disabled state and controlled state") defines two states by
the DLO "penetrating" a surface spanned by hand points. We make both precise
as segment-triangle intersection tests: the DLO is the polyline through its
keypoints P_0 .. P_{n-1}; it penetrates a surface when any segment
[P_i, P_{i+1}] intersects any of the surface's triangles.

Controlled surface (paper: "multiple triangles formed by the thumb and the
index finger"): the triangle strip between the thumb chain
t0..t3 = (THJ4 joint, THJ2 joint, THJ1 joint, thumb tip) and the index chain
f0..f3 = (FFJ3 joint, FFJ2 joint, FFJ1 joint, index tip)::

      t3 ------- f3        triangles, k = 0, 1, 2:
      | \\        |           (t_k, f_k, t_{k+1})
      t2 ---\\--- f2           (t_{k+1}, f_k, f_{k+1})
      |  \\      |
      t1 ---\\--- f1        six triangles: the web and the gap between the
      |   \\     |          thumb and the index finger, whatever their pose.
      t0 ------- f0

Disabled surface (paper: "the vertical surface from the thumb fingertip to
the wrist and the base"; caption: "the upper plane between the thumb
fingertip, the wrist, and the base"). With T the thumb tip, W the wrist joint,
B the hand base (the forearm's root) and up = (0, 0, H), it is the union of
the plane triangle (T, W, B) and the vertical curtain standing on the forearm
from W to B, of height H::

      W+up -------------- B+up      triangles:
       |                    |         (T, W, B)        the thumb-wrist-base plane
       |     curtain        |         (W, B, B+up)     the vertical curtain
  T -- W ------------------ B         (W, B+up, W+up)  over the forearm
    \___ plane (T, W, B) __/

A DLO lying across the wrist or the forearm crosses the curtain; one that
slips under the thumb, between its tip and the wrist, crosses the plane; one
resting on the palm or the fingers, or held in front of the thumb, crosses
neither. That is the 'plane' reading (`DISABLED_SURFACES`). The plane
(T, W, B) tilts with the thumb: a thumb flexed over the palm lays it flat at
palm height, where a DLO held on the palm crosses it.

The 'vertical' reading takes the paper's "vertical surface" literally: the
thumb tip T is moved sideways (horizontally, perpendicular to the forearm)
onto the vertical plane through W and B, giving T'; the surface is the
vertical triangle (T', W, B) and the same curtain. All of it stands in one
vertical plane along the forearm's axis, so where the thumb points sideways
does not tilt it: a DLO crosses it where it passes above the wrist and the
forearm, or low over the palm between the wrist and the thumb tip, below
the line from the wrist up to the thumb tip.
"""

import functools
import logging
import os

import numpy as np


# Ours (the paper gives none), m: how high the curtain reaches above the
# forearm's axis; the Menagerie forearm is at most 7.5 cm in radius, so a DLO
# lying on it (centre 2 cm higher) always crosses the curtain.
DISABLED_SURFACE_HEIGHT = 0.15
# The readings of the disabled surface (module docstring).
DISABLED_SURFACES = ('plane', 'vertical')

_UP = np.array([0.0, 0.0, 1.0])
_EPSILON = 1e-12


_NEXT = np.array([1, 2, 0])
_PREVIOUS = np.array([2, 0, 1])


def _cross(a, b):
  """Row-wise cross product of (K, 3) arrays (np.cross is several times
  slower on arrays this small)."""
  return a[:, _NEXT] * b[:, _PREVIOUS] - a[:, _PREVIOUS] * b[:, _NEXT]


def segment_triangle_intersections(points, triangles):
  """Which polyline segments cross which triangles.

  Args:
    points: (N, 3) polyline vertices; segments are [points[i], points[i+1]].
    triangles: (M, 3, 3) triangle vertices.

  Returns:
    (N-1, M) boolean array; True where segment i intersects triangle j
    (Moller-Trumbore, endpoints and edges included, coplanar pairs excluded).
  """
  points = np.asarray(points, dtype=float)
  return _segments_cross(points[:-1], points[1:] - points[:-1],
                         np.asarray(triangles, dtype=float))


def _segments_cross(origin, direction, triangles):
  """(S, M) Moller-Trumbore: segments origin + [0, 1] direction, (S, 3)
  each, against (M, 3, 3) triangles."""
  # Moller-Trumbore with origin O and direction D per segment, vertex v0,
  # edges e1, e2 and normal n = e1 x e2 per triangle, rewritten with the
  # scalar triple product so that all (segment, triangle) products are one
  # (S, 10) x (10, 4M) matrix product -- this runs every control step:
  #   det   = e1 . (D x e2)        = -D . n
  #   u det = (O - v0) . (D x e2)  = (O x D) . e2 - D . (e2 x v0)
  #   v det = D . ((O - v0) x e1)  = -(O x D) . e1 - D . (v0 x e1)
  #   t det = e2 . ((O - v0) x e1) = O . n - v0 . n
  v0 = triangles[:, 0]
  edge1 = triangles[:, 1] - v0
  edge2 = triangles[:, 2] - v0
  m = len(triangles)
  crosses = _cross(np.concatenate([edge1, edge2, v0]),
                   np.concatenate([edge2, v0, edge1]))
  normal = crosses[:m]
  # Rows: D (3), O x D (3), O (3), 1; columns: det, u det, v det, t det.
  coefficients = np.zeros((10, 4 * m))
  coefficients[0:3, :3 * m] = -crosses.T  # -n, -(e2 x v0), -(v0 x e1).
  coefficients[3:6, m:2 * m] = edge2.T
  coefficients[3:6, 2 * m:3 * m] = -edge1.T
  coefficients[6:9, 3 * m:] = normal.T
  coefficients[9, 3 * m:] = -np.sum(v0 * normal, axis=1)
  segments = np.empty((len(origin), 10))
  segments[:, 0:3] = direction
  segments[:, 3:6] = _cross(origin, direction)
  segments[:, 6:9] = origin
  segments[:, 9] = 1.0
  products = segments @ coefficients
  det = products[:, :m]
  parallel = np.abs(det) < _EPSILON
  uvt = (products[:, m:].reshape(-1, 3, m)
         / np.where(parallel, 1.0, det)[:, None])
  return ((~parallel) & (uvt.min(axis=1) >= 0)
          & (uvt[:, 0] + uvt[:, 1] <= 1) & (uvt[:, 2] <= 1))


def polyline_crosses(points, triangles):
  """True when any segment of the polyline intersects any triangle."""
  return bool(segment_triangle_intersections(points, triangles).any())


def controlled_surface(thumb_chain, index_chain):
  """(6, 3, 3) triangles of the controlled surface (see module docstring).

  Args:
    thumb_chain: (4, 3) thumb points, proximal joint to fingertip.
    index_chain: (4, 3) index points, proximal joint to fingertip.
  """
  t = np.asarray(thumb_chain, dtype=float)
  f = np.asarray(index_chain, dtype=float)
  if t.shape != (4, 3) or f.shape != (4, 3):
    raise ValueError('thumb_chain and index_chain must be (4, 3) arrays, got '
                     f'{t.shape} and {f.shape}.')
  # Rows k = 0, 1, 2 of (t_k, f_k, t_{k+1}) then of (t_{k+1}, f_k, f_{k+1}),
  # interleaved.
  first = np.stack([t[:3], f[:3], t[1:]], axis=1)
  second = np.stack([t[1:], f[:3], f[1:]], axis=1)
  return np.stack([first, second], axis=1).reshape(6, 3, 3)


def vertical_thumb_tip(thumb_tip, wrist, base):
  """T': the thumb tip moved horizontally, perpendicular to the forearm,
  onto the vertical plane through the wrist W and the base B (T itself
  when W - B is vertical, and the plane undefined)."""
  tip, w, b = (np.asarray(x, dtype=float) for x in (thumb_tip, wrist, base))
  axis = w - b
  side = np.array([-axis[1], axis[0], 0.0])  # up x axis: horizontal.
  length_squared = side.dot(side)
  if length_squared < _EPSILON:
    return tip
  return tip - ((tip - w).dot(side) / length_squared) * side


def disabled_surface(thumb_tip, wrist, base, height=DISABLED_SURFACE_HEIGHT,
                     surface='plane'):
  """(3, 3, 3) triangles of the disabled surface of reading `surface`
  (`DISABLED_SURFACES`; see module docstring)."""
  _check_surface(surface)
  tip, w, b = (np.asarray(x, dtype=float) for x in (thumb_tip, wrist, base))
  if surface == 'vertical':
    tip = vertical_thumb_tip(tip, w, b)
  up = _UP * height
  return np.array([(tip, w, b), (w, b, b + up), (w, b + up, w + up)])


def _check_surface(surface):
  if surface not in DISABLED_SURFACES:
    raise ValueError(f'The disabled surface must be one of '
                     f'{DISABLED_SURFACES}, got {surface!r}.')


def is_controlled(keypoints, thumb_chain, index_chain):
  """1_controlled: the DLO passes between the thumb and the index finger."""
  return polyline_crosses(keypoints,
                          controlled_surface(thumb_chain, index_chain))


def is_disabled(keypoints, thumb_tip, wrist, base,
                height=DISABLED_SURFACE_HEIGHT, surface='plane'):
  """1_disabled: the DLO crosses the thumb-wrist-base surface."""
  return polyline_crosses(keypoints, disabled_surface(
      thumb_tip, wrist, base, height, surface))


def hand_keypoint_observations(keypoints, fingertips, palm):
  """The paper's DLO-to-hand observations of keypoints (k, 3).

  Returns:
    DLO to palm vectors, palm - P_i, flat (3k,); DLO to palm distances,
    ||palm - P_i||, (k,); DLO to fingertip distances ||F_j - P_i||,
    keypoint-major (k * len(fingertips),).
  """
  # The fingertips and the palm minus each keypoint, (f + 1, k, 3): [f]
  # holds the keypoint-to-palm vectors, [:f] the fingertip ones. sqrt of
  # the sum of squares over the last axis is what np.linalg.norm(x,
  # axis=-1) computes, bit for bit, without its per-call overhead.
  hand = np.concatenate([fingertips, palm[None]])
  to_hand = hand[:, None] - keypoints
  distances = np.sqrt(np.add.reduce(to_hand * to_hand, axis=-1))
  f = len(fingertips)
  return to_hand[f].ravel(), distances[f], distances[:f].T.ravel()


try:  # Built by setup.py from _contact.c (optional: the definition otherwise).
  from dexdlo_suite import _contact
except ImportError:
  _contact = None

# Which test `contact_state_test` picks by default: the compiled one when it
# is built, unless the environment variable DEXDLO_CONTACT_TEST=definition
# asks for the definition (for comparisons; it reaches SubprocVecEnv
# workers too).
_CHOICES = ('', 'compiled', 'definition')
_CHOICE = os.environ.get('DEXDLO_CONTACT_TEST', '')
if _CHOICE not in _CHOICES:
  raise ValueError(f'DEXDLO_CONTACT_TEST must be one of {_CHOICES[1:]} or '
                   f'unset, got {_CHOICE!r}.')
if _CHOICE == 'compiled' and _contact is None:
  raise ImportError('DEXDLO_CONTACT_TEST=compiled, but dexdlo_suite._contact '
                    'is not built: reinstall the package with a C compiler.')
COMPILED = _contact is not None and _CHOICE != 'definition'
_FALLBACK_LOGGED = False


def contact_states(keypoints, surface_points, height=DISABLED_SURFACE_HEIGHT,
                   surface='plane'):
  """(1_controlled, 1_disabled) of the keypoints and the hand's surface
  points, in one call (`contact_state_test`).

  Args:
    keypoints: (n, 3) keypoints P_0 .. P_{n-1}.
    surface_points: (10, 3): the thumb chain (4, proximal joint to tip), the
      index chain (4, same), the wrist and the base.
    height: of the disabled surface's curtain, m.
    surface: the disabled surface's reading (`DISABLED_SURFACES`).
  """
  points = np.asarray(surface_points, dtype=float)
  if points.shape != (10, 3):
    raise ValueError('surface_points must be a (10, 3) array (thumb chain, '
                     f'index chain, wrist, base), got {points.shape}.')
  keypoints = np.asarray(keypoints, dtype=float)
  if keypoints.ndim != 2 or keypoints.shape[1] != 3:
    raise ValueError(f'keypoints must be an (n, 3) array, got '
                     f'{keypoints.shape}.')
  n = len(keypoints)
  if n < 2:  # No segment, no crossing.
    return False, False
  test = contact_state_test(np.arange(n), np.arange(n, n + 10), height,
                            surface=surface)
  return test(np.concatenate([keypoints, points]))


def contact_state_test(keypoint_rows, surface_rows,
                       height=DISABLED_SURFACE_HEIGHT, compiled=None,
                       surface='plane'):
  """The contact-state test for points that sit in fixed rows of one array.

  Returns `test(points)` -> (1_controlled, 1_disabled) for an (R, 3) float64
  array whose rows `keypoint_rows` are P_0 .. P_{n-1} (n >= 2) and whose rows
  `surface_rows` are the 10 surface points (as `contact_states`'
  `surface_points`). The task calls it every control step.

  `compiled` (default: when it is built, `COMPILED`) picks the C test of
  `_contact.c`; otherwise the test is the definition, `is_controlled` and
  `is_disabled`. The C test computes `_segments_cross`' formulas pair by
  pair; the two can differ only where a keypoint lies on a triangle's edge
  or plane to within rounding, because NumPy's matrix product may sum in
  another order. With the 'vertical' `surface`, the compiled test's disabled
  state is that of the points with the thumb tip's row replaced by T'
  (`vertical_thumb_tip`).
  """
  global _FALLBACK_LOGGED
  keypoint_rows = np.asarray(keypoint_rows, dtype=np.int64)
  surface_rows = np.asarray(surface_rows, dtype=np.int64)
  if len(surface_rows) != 10 or len(keypoint_rows) < 2:
    raise ValueError('The contact-state test needs 10 surface rows and at '
                     'least 2 keypoint rows.')
  _check_surface(surface)
  if compiled is None:
    compiled = COMPILED
    if _contact is None and not _FALLBACK_LOGGED:
      logging.warning(
          'dexdlo_suite._contact is not built (no C compiler when the package '
          'was installed?): the contact-state test runs as its NumPy '
          'definition, slower. Reinstall with a C compiler to build it.')
      _FALLBACK_LOGGED = True
  if compiled:
    if _contact is None:
      raise RuntimeError('dexdlo_suite._contact is not built.')
    compiled_test = functools.partial(
        _contact.contact_states,
        np.concatenate([keypoint_rows, surface_rows]), float(height))
    if surface == 'plane':
      return compiled_test
    tip_row, wrist_row, base_row = surface_rows[[3, 8, 9]]

    def vertical(points):
      # The thumb tip is also a corner of the controlled surface: that state
      # comes from the points as they are, the disabled one from T'.
      controlled, _ = compiled_test(points)
      moved = points.copy()
      moved[tip_row] = vertical_thumb_tip(points[tip_row], points[wrist_row],
                                          points[base_row])
      return controlled, compiled_test(moved)[1]

    return vertical

  def definition(points):
    keypoints, hand = points[keypoint_rows], points[surface_rows]
    return (is_controlled(keypoints, hand[:4], hand[4:8]),
            is_disabled(keypoints, hand[3], hand[8], hand[9], height,
                        surface))

  return definition
