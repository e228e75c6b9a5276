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
  triangles = np.asarray(triangles, dtype=float)
  origin = points[:-1, None, :]  # (S, 1, 3)
  direction = (points[1:] - points[:-1])[:, None, :]  # (S, 1, 3)
  v0 = triangles[None, :, 0]
  edge1 = triangles[None, :, 1] - v0
  edge2 = triangles[None, :, 2] - v0
  p = np.cross(direction, edge2)
  det = np.sum(edge1 * p, axis=-1)
  parallel = np.abs(det) < _EPSILON
  inv_det = 1.0 / np.where(parallel, 1.0, det)
  s = origin - v0
  u = np.sum(s * p, axis=-1) * inv_det
  q = np.cross(s, edge1)
  v = np.sum(direction * q, axis=-1) * inv_det
  t = np.sum(edge2 * q, axis=-1) * inv_det
  return ((~parallel) & (u >= 0) & (v >= 0) & (u + v <= 1)
          & (t >= 0) & (t <= 1))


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
  triangles = []
  for k in range(3):
    triangles.append((t[k], f[k], t[k + 1]))
    triangles.append((t[k + 1], f[k], f[k + 1]))
  return np.array(triangles)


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
