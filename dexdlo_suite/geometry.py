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
neither.
"""

import numpy as np


# Ours (the paper gives none), m: how high the curtain reaches above the
# forearm's axis; the Menagerie forearm is at most 7.5 cm in radius, so a DLO
# lying on it (centre 2 cm higher) always crosses the curtain.
DISABLED_SURFACE_HEIGHT = 0.15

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


def disabled_surface(thumb_tip, wrist, base, height=DISABLED_SURFACE_HEIGHT):
  """(3, 3, 3) triangles of the disabled surface (see module docstring)."""
  tip, w, b = (np.asarray(x, dtype=float) for x in (thumb_tip, wrist, base))
  up = _UP * height
  return np.array([(tip, w, b), (w, b, b + up), (w, b + up, w + up)])


def is_controlled(keypoints, thumb_chain, index_chain):
  """1_controlled: the DLO passes between the thumb and the index finger."""
  return polyline_crosses(keypoints,
                          controlled_surface(thumb_chain, index_chain))


def is_disabled(keypoints, thumb_tip, wrist, base,
                height=DISABLED_SURFACE_HEIGHT):
  """1_disabled: the DLO crosses the thumb-wrist-base vertical surface."""
  return polyline_crosses(keypoints,
                          disabled_surface(thumb_tip, wrist, base, height))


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


# Layout of the (10, 3) `surface_points` of `contact_states`: the thumb
# chain t0..t3 (t3 = the thumb tip T), the index chain f0..f3, the wrist W
# and the base B. Rows 10 and 11 are added: B + up and W + up.
_T, _F, _W, _B, _B_UP, _W_UP = (0, 1, 2, 3), (4, 5, 6, 7), 8, 9, 10, 11
_SURFACE_TRIANGLES = np.array(
    [tri for k in range(3)
     for tri in ((_T[k], _F[k], _T[k + 1]), (_T[k + 1], _F[k], _F[k + 1]))]
    + [(_T[3], _W, _B), (_W, _B, _B_UP), (_W, _B_UP, _W_UP)])
_NUM_CONTROLLED = 6
_NUM_TRIANGLES = len(_SURFACE_TRIANGLES)


def contact_states(keypoints, surface_points, height=DISABLED_SURFACE_HEIGHT):
  """(1_controlled, 1_disabled) in one test of both surfaces.

  The same answers as `is_controlled` and `is_disabled` (the triangles are
  those of `controlled_surface` and `disabled_surface`), at a fraction of the
  cost (see `ContactStates`, which the task calls every control step).

  Args:
    keypoints: (n, 3) keypoints P_0 .. P_{n-1}.
    surface_points: (10, 3): the thumb chain (4, proximal joint to tip), the
      index chain (4, same), the wrist and the base.
    height: of the disabled surface's curtain, m.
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
  key = (n, float(height))
  test = _CONTACT_STATES.get(key)
  if test is None:
    test = _CONTACT_STATES[key] = contact_state_test(
        np.arange(n), np.arange(n, n + 10), height)
  return test(np.concatenate([keypoints, points]))


_CONTACT_STATES = {}  # contact_states' testers, by (n, height).


def contact_state_test(keypoint_rows, surface_rows,
                       height=DISABLED_SURFACE_HEIGHT):
  """`contact_states` for points that sit in fixed rows of one array.

  Returns `test(points)` -> (1_controlled, 1_disabled) for an (R, 3) float64
  array whose rows `keypoint_rows` are P_0 .. P_{n-1} (n >= 2) and whose rows
  `surface_rows` are the 10 surface points (as `contact_states`'
  `surface_points`): a `ContactStates`. The task calls it every control step.
  """
  return ContactStates(keypoint_rows, surface_rows, height)

# The ufunc reductions that ndarray.any, .all and .min call, without their
# Python wrappers (numpy/_core/_methods.py): the same results.
_ANY = np.logical_or.reduce
_ALL = np.logical_and.reduce
_MIN = np.minimum.reduce


def _flat(rows):
  """Flat indices of the 3 coordinates of each row of an (R, 3) array."""
  return (3 * np.asarray(rows)[:, None] + np.arange(3)).ravel()


class ContactStates:
  """The contact-state test of `contact_state_test`.

  The task gathers every site it reads in one (R, 3) array per control step
  and calls this with it. The result is `contact_states`', computed as
  `_segments_cross` computes it -- the same coefficient matrix, the same
  segment rows, the same matrix product and comparisons -- but with each of
  its arrays gathered at once by index arrays fixed here into persistent
  buffers (`take`'s and the ufuncs' `out`), rather than assembled from
  slices, concatenations and transposes: about 22 NumPy calls instead of
  70. The test runs every control step, right after the physics has
  evicted NumPy's code and data from the caches, and what costs there is
  the number of calls (about 2 us each), not the arithmetic.

  Three reformulations, each exact except where noted:

  * Every segment is tested, with no bounding-box filter (which cost a
    third of the calls, and gave arrays of varying size). The filter only
    dropped segments outside the box of all corners, which cannot cross a
    triangle. The products of the other segments are the filtered test's,
    bit for bit, except when a single segment was near: NumPy's matmul then
    multiplies one row by BLAS's gemv, whose rounding differs from gemm's
    at the 1e-16 level, so the filtered test could differ from
    `is_controlled` and `is_disabled` (all segments, one gemm) at exact
    ties (a keypoint exactly on a triangle's edge or plane: 9 of 30000
    cases on a 1 cm grid). This test is theirs: the same booleans on those
    30000 cases, and the filtered test's on the ~150k-case corpus and the
    recorded trajectories.
  * The coefficients' negated entries are computed negated rather than
    multiplied by -1: a x b with its operands swapped (b x a), v0 - v1 for
    -edge1, the dot products of v0 with -n. Rounding is symmetric, so these
    are the same numbers up to the sign of a zero (x - x is +0, where
    -(x - x) is -0), which changes no sum that is not zero and no
    comparison made here (a zero det is parallel; +-0 / det >= 0).
  * The conditions u, v, t >= 0, u + v <= 1, t <= 1 are tested as one
    minimum: min(u, v, t, 1 - t, 1 - (u + v)) >= 0 (1 - x >= 0 exactly
    when x <= 1: a difference is 0 only when its operands are equal, and
    otherwise keeps the exact difference's sign). A parallel pair (|det|
    below _EPSILON) fails, as in `_segments_cross`; det is checked only
    when there is something to check: exactly zero (no division then), or a
    crossing to confirm.

  The buffers are reused: one instance serves one caller at a time.
  """

  def __init__(self, keypoint_rows, surface_rows,
               height=DISABLED_SURFACE_HEIGHT):
    """Args: the rows of the keypoints P_0 .. P_{n-1} (n >= 2) and of the
    10 surface points (as `contact_states`' `surface_points`) in the arrays
    this will be called with; the curtain's height, m."""
    keypoint_rows = np.asarray(keypoint_rows, dtype=int)
    surface_rows = np.asarray(surface_rows, dtype=int)
    if len(surface_rows) != 10 or len(keypoint_rows) < 2:
      raise ValueError('ContactStates needs 10 surface rows and at least 2 '
                       'keypoint rows.')
    n = len(keypoint_rows)
    m = _NUM_TRIANGLES
    s = n - 1  # segments.
    self._up = _UP * height
    # Scratch rows: 0 is zero; 1..12 the corners (the 10 surface points,
    # then B and W, which get raised: rows 11 and 12); 13.. the keypoints.
    self._scratch = np.zeros((13 + n, 3))
    self._rows = np.concatenate([surface_rows, surface_rows[[_B, _W]],
                                 keypoint_rows])
    corner = lambda i: 1 + np.asarray(i)
    keypoint = lambda i: 13 + np.asarray(i)
    v0, v1, v2 = (corner(_SURFACE_TRIANGLES[:, j]) for j in range(3))
    segment = np.arange(s)
    # One subtraction of two gathered halves makes W = [edge1; edge2; v0;
    # -edge1; D; O] (rows of 3): the triangles' edges, first vertex and
    # negated first edge (v0 - v1), and each segment's direction
    # D = P_{i+1} - P_i and origin O = P_i (v0 and O minus the zero row: the
    # same numbers).
    self._operands = np.stack([
        _flat(np.concatenate([v1, v2, v0, v0, keypoint(segment + 1),
                              keypoint(segment)])),
        _flat(np.concatenate([v0, v0, np.zeros(m, int), v1,
                              keypoint(segment), np.zeros(s, int)]))])
    e1_row, e2_row, v0_row, minus_e1_row = 0, m, 2 * m, 3 * m
    d_row, o_row = 4 * m, 4 * m + s  # first rows of D and O in W.
    # Then one cross product of row pairs (a, b), a[next] * b[previous] -
    # a[previous] * b[next], gives X = [edge1 x edge2 (the normals n);
    # edge2 x edge1 (-n); v0 x edge2 (-(edge2 x v0)); edge1 x v0
    # (-(v0 x edge1)); O x D].
    tri = np.arange(m)
    rows_a = np.concatenate([e1_row + tri, e2_row + tri, v0_row + tri,
                             e1_row + tri, o_row + segment])
    rows_b = np.concatenate([e2_row + tri, e1_row + tri, e2_row + tri,
                             v0_row + tri, d_row + segment])
    a = 3 * rows_a[:, None]
    b = 3 * rows_b[:, None]
    self._cross = np.stack([
        np.stack([a + _NEXT, a + _PREVIOUS]).reshape(2, -1),
        np.stack([b + _PREVIOUS, b + _NEXT]).reshape(2, -1)])
    # Source = [X; W; v0 . -n; 0; 1], flat, and where `_segments_cross`' two
    # matrices take their entries from it.
    x_size = 3 * (4 * m + s)
    w_size = 3 * (4 * m + 2 * s)
    w_at, dot_at = x_size, x_size + w_size
    zero_at, one_at = dot_at + m, dot_at + m + 1
    n_at, minus_n_at, minus_a_at, minus_b_at, od_at = (
        3 * r for r in (0, m, 2 * m, 3 * m, 4 * m))
    index = np.full((10, 4 * m), zero_at)
    for j in range(m):
      for r in range(3):
        # Rows 0:3: -(n, edge2 x v0, v0 x edge1).T.
        index[r, j] = minus_n_at + 3 * j + r
        index[r, m + j] = minus_a_at + 3 * j + r
        index[r, 2 * m + j] = minus_b_at + 3 * j + r
        index[3 + r, m + j] = w_at + 3 * (e2_row + j) + r  # edge2.T.
        index[3 + r, 2 * m + j] = w_at + 3 * (minus_e1_row + j) + r  # -e1.T
        index[6 + r, 3 * m + j] = n_at + 3 * j + r  # n.T.
      index[9, 3 * m + j] = dot_at + j  # -v0 . n.
    self._coefficient_index = index
    # Segment rows (D, O x D, O, 1).
    self._segment_index = np.concatenate([
        w_at + 3 * (d_row + segment)[:, None] + np.arange(3),
        od_at + 3 * segment[:, None] + np.arange(3),
        w_at + 3 * (o_row + segment)[:, None] + np.arange(3),
        np.full((s, 1), one_at)], axis=1)
    # The persistent arrays that the steps below write into, and their
    # views, made here once.
    self._source = np.zeros(dot_at + m + 2)
    self._source[one_at] = 1.0
    self._x = self._source[:x_size]
    self._w = self._source[w_at:w_at + w_size]
    self._dots = self._source[dot_at:dot_at + m]
    self._v0_rows = self._w[3 * v0_row:3 * (v0_row + m)].reshape(m, 3)
    self._minus_normal_rows = self._x[minus_n_at:minus_n_at + 3 * m].reshape(
        m, 3)
    self._scratch_points = self._scratch[1:]
    self._raised = self._scratch[11:13]
    self._flat = self._scratch.ravel()
    self._gathered_operands = np.empty(self._operands.shape)
    self._gathered = np.empty(self._cross.shape)
    self._factors = np.empty(self._cross.shape[1:])
    # (3, M): the sums over the first axis add contiguous rows, in the
    # order (x + y) + z of a sum over the last axis of (M, 3).
    self._products_of_normals = np.empty((3, m))
    self._coefficients = np.empty(index.shape)
    self._segments = np.empty(self._segment_index.shape)
    self._products = np.empty((s, 4 * m))
    self._det = self._products[:, :m]
    # (3, S, M) views: the numerators of u, v, t.
    self._numerators = self._products[:, m:].reshape(s, 3, m).transpose(
        1, 0, 2)
    # (5, S, M): u, v, t, then 1 - t and 1 - (u + v) (the minimum over the
    # first axis is elementwise over contiguous blocks).
    self._terms = np.empty((5, s, m))
    self._uvt = self._terms[:3]
    self._u, self._v, self._t, self._one_minus_t, self._one_minus_uv = (
        self._terms)
    self._least = np.empty((s, m))
    self._pair_crossed = np.empty((s, m), bool)

  def __call__(self, points):
    """(1_controlled, 1_disabled) of the keypoints and surface points in
    `points` (an (R, 3) float array, rows as given to the constructor)."""
    # The points, the raised corners, then W, X, the dot products, the two
    # matrices and their product (see `_segments_cross`).
    points.take(self._rows, axis=0, out=self._scratch_points)
    np.add(self._raised, self._up, out=self._raised)
    operands = self._flat.take(self._operands, out=self._gathered_operands)
    np.subtract(operands[0], operands[1], out=self._w)
    g = self._w.take(self._cross, out=self._gathered)
    p = np.multiply(g[0], g[1], out=self._factors)
    np.subtract(p[0], p[1], out=self._x)
    np.multiply(self._v0_rows, self._minus_normal_rows,
                out=self._products_of_normals.T)
    np.add.reduce(self._products_of_normals, axis=0, out=self._dots)
    source = self._source
    np.matmul(source.take(self._segment_index, out=self._segments),
              source.take(self._coefficient_index, out=self._coefficients),
              out=self._products)
    det = self._det
    # (A det of magnitude below ~1e-300, far below _EPSILON, could overflow
    # the division; the products of real coordinates are 0 or far above.)
    if _ALL(det, axis=None):
      np.divide(self._numerators, det, out=self._uvt)
    else:  # A zero det: no division by it (NaN fails every comparison).
      det = np.where(np.abs(det) < _EPSILON, np.nan, det)
      np.divide(self._numerators, det, out=self._uvt)
    np.subtract(1.0, self._t, out=self._one_minus_t)
    np.subtract(1.0, np.add(self._u, self._v, out=self._one_minus_uv),
                out=self._one_minus_uv)
    crossed = np.greater_equal(_MIN(self._terms, axis=0, out=self._least),
                               0.0, out=self._pair_crossed)
    triangles = _ANY(crossed, axis=0).tolist()
    if any(triangles):  # Parallel pairs (|det| < _EPSILON) do not cross.
      crossed &= np.abs(self._det) >= _EPSILON
      triangles = _ANY(crossed, axis=0).tolist()
    return any(triangles[:_NUM_CONTROLLED]), any(triangles[_NUM_CONTROLLED:])
