"""A deformable linear object (rope, cable) as a procedural composer entity.

dm_control's PyMJCF cannot parse MuJoCo's `<composite>`, so the DLO is built
as a chain of `num_segments` capsule bodies joined by ball joints. Segment i
spans the centre line from joint i to joint i+1, and its capsule covers that
span as `CAPSULE_LAYOUTS` says; the DLO's tip-to-tip length is `length`.
Keypoint P_i is the midpoint of segment i (paper: "25 capsules connected
with spherical joints", keypoints P_0 .. P_24).

The DLO lies along the entity's local +x axis, P_0 at the -x end. A free
DLO (`anchored_end=None`) is rooted at its middle segment P_m, m = n // 2
(the body that carries the free joint), with two child chains
m-1 -> ... -> 0 and m+1 -> ... -> n-1: every body's ancestors are at most
about n / 2 deep, so the DLO's block of the mass matrix is two independent
blocks instead of one dense n-deep one (about twice as fast to factorize and
solve; notes/perf.md). The root body's origin is the joint between P_{m-1}
and P_m, at arc length `root_offset` from P_0's tip. With `anchored_end` set,
the chain is rooted at that end-tip instead, whose root body carries a ball
joint at the tip: attached to a fixed body (see `props.Anchor`), that
end-tip is pinned exactly, without a soft equality constraint, and the DLO
grows from it along local +x.

Each ball joint sits at the end of its segment nearer the root and rotates
that segment relative to its parent.

Physical defaults are the centres of the paper's Table "DLO parameter
randomization range"; the joint damping is ours (the paper gives none).
"""

from dm_control import composer
from dm_control import mjcf
from dm_control.composer.observation import observable
import numpy as np

NUM_KEYPOINTS = 25  # n, paper Sec. "Goal-conditioned DLO Manipulation".
RADIUS = 0.020  # m, paper Table "DLO parameter randomization range".
LENGTH = 1.45  # m, same table.
MASS = 0.250  # kg, same table.
FRICTION = 0.5  # sliding friction coefficient, same table.
# Joint stiffness by DLO type, N m / rad, same table.
STIFFNESS = {'soft': 0.020, 'medium': 0.2, 'stiff': 2.0}
# Ours, N m s / rad: damps the chain's fastest bending mode at the 2 ms
# timestep without visibly slowing the fall of the rope (BUILD_NOTES.md).
JOINT_DAMPING = 0.002
# Ours: rotational friction coefficients of the capsule contacts (unused with
# condim 3, kept at MuJoCo's defaults for clarity).
TORSIONAL_FRICTION = 0.005
ROLLING_FRICTION = 0.0001

ANCHORED_ENDS = (None, 'first', 'last')

# How a capsule covers its segment: 'tip_to_tip', its caps inside the
# segment, so neighbours touch only at the joint and the surface has a waist
# of depth `radius` there; 'overlapping', its cylinder spanning the whole
# segment, so the caps overlap the neighbours' and the surface is smooth
# (MuJoCo's own cable model). Either way the DLO's outer tips are inset by
# the radius, so its tip-to-tip length is `length`.
CAPSULE_LAYOUTS = ('tip_to_tip', 'overlapping')
# The contact parameters of the DLO's geoms, which their priority makes
# those of every contact they are in: MuJoCo's defaults (solref 0.02 1,
# solimp 0.9 0.95 0.001), or the Menagerie hand's own ("plastic" class).
CONTACT_SETTINGS = ('mujoco_default', 'hand')
HAND_SOLREF = (0.005, 1.0)  # Menagerie shadow_hand right_hand.xml "plastic".
HAND_SOLIMP = (0.5, 0.99, 0.0001)  # same class.

# Collision bits: DLO capsules collide with the hand and the floor
# (contype 1 / conaffinity 1) but not with each other unless asked.
_DLO_CONTYPE = 2
_DLO_CONAFFINITY = 1
_DLO_SELF_CONAFFINITY = 3


def _check_positive(name, value):
  if not np.isfinite(value) or value <= 0:
    raise ValueError(f'DLO {name} must be a positive finite number, '
                     f'got {value!r}.')


def _check_shape(num_segments, length, radius):
  segment_length = length / num_segments
  if 2 * radius >= segment_length:
    raise ValueError(
        f'radius {radius} m is too large for segments of '
        f'{segment_length:.4f} m (length {length} m / {num_segments}): '
        'the diameter must be smaller than a segment.')


class DLOObservables(composer.Observables):
  """The DLO's observation: the positions of its observed keypoints
  ((k, 3), m, world frame; `DLO.observed_keypoints`), true values. Disabled
  until a task enables it."""

  @composer.observable
  def keypoint_positions(self):
    entity = self._entity
    return observable.MJCFFeature(
        'xpos', [entity.keypoint_sites[i] for i in entity.observed_keypoints])


class DLO(composer.Entity):
  """Chain of capsules on ball joints: a rope or cable."""

  def _build(self,
             num_segments=NUM_KEYPOINTS,
             length=LENGTH,
             radius=RADIUS,
             mass=MASS,
             friction=FRICTION,
             stiffness=STIFFNESS['medium'],
             damping=JOINT_DAMPING,
             anchored_end=None,
             self_collision=False,
             rgba=(0.85, 0.55, 0.2, 1.0),
             observed_keypoints=None,
             capsules=CAPSULE_LAYOUTS[0],
             contact=CONTACT_SETTINGS[0],
             name='dlo'):
    """Builds the chain.

    Args:
      num_segments: number of capsules n (and of keypoints).
      length: tip-to-tip length, m.
      radius: capsule radius, m.
      mass: total mass, kg, shared equally by the capsules.
      friction: sliding friction coefficient of every capsule.
      stiffness: bending stiffness of every ball joint, N m / rad.
      damping: damping of every ball joint, N m s / rad.
      anchored_end: None (free DLO), 'first' (P_0's tip is the pinned root)
        or 'last' (P_{n-1}'s tip is the pinned root).
      self_collision: whether capsules collide with each other.
      rgba: colour of the capsules.
      observed_keypoints: indices of the keypoints its observable shows, in
        order (default: all).
      capsules: one of `CAPSULE_LAYOUTS`.
      contact: one of `CONTACT_SETTINGS`.
      name: model name.
    """
    if int(num_segments) != num_segments or num_segments < 2:
      raise ValueError(f'num_segments must be an integer >= 2, got '
                       f'{num_segments!r}.')
    for label, value in (('length', length), ('radius', radius),
                         ('mass', mass), ('friction', friction)):
      _check_positive(label, value)
    for label, value in (('stiffness', stiffness), ('damping', damping)):
      if not np.isfinite(value) or value < 0:
        raise ValueError(f'DLO {label} must be a finite number >= 0, got '
                         f'{value!r}.')
    if anchored_end not in ANCHORED_ENDS:
      raise ValueError(f'anchored_end must be one of {ANCHORED_ENDS}, got '
                       f'{anchored_end!r}.')
    _check_shape(num_segments, length, radius)
    for label, value, valid in (('capsules', capsules, CAPSULE_LAYOUTS),
                                ('contact', contact, CONTACT_SETTINGS)):
      if value not in valid:
        raise ValueError(f'DLO {label} must be one of {valid}, got '
                         f'{value!r}.')
    self._overlapping = capsules == 'overlapping'

    self._num_segments = int(num_segments)
    observed = (range(self._num_segments) if observed_keypoints is None
                else observed_keypoints)
    self._observed_keypoints = tuple(int(i) for i in observed)
    if not self._observed_keypoints or not all(
        0 <= i < self._num_segments for i in self._observed_keypoints):
      raise ValueError(f'observed_keypoints must be indices in [0, '
                       f'{self._num_segments}), got {observed_keypoints!r}.')
    self._anchored_end = anchored_end
    self._mjcf_root = mjcf.RootElement(model=name)
    # priority: DLO contacts take the DLO's friction (MuJoCo otherwise uses
    # the larger of the two geoms' coefficients, and the hand's and the
    # floor's 1.0 would hide the DLO's friction and its randomization).
    self._mjcf_root.default.geom.set_attributes(
        type='capsule', priority=1,
        friction=[friction, TORSIONAL_FRICTION, ROLLING_FRICTION],
        contype=_DLO_CONTYPE,
        conaffinity=(_DLO_SELF_CONAFFINITY if self_collision
                     else _DLO_CONAFFINITY),
        rgba=rgba)
    if contact == 'hand':
      self._mjcf_root.default.geom.set_attributes(solref=HAND_SOLREF,
                                                  solimp=HAND_SOLIMP)
    self._mjcf_root.default.joint.set_attributes(
        type='ball', stiffness=stiffness, damping=damping)

    n = self._num_segments
    # Chains hanging from the root, each in order from the root outwards.
    # `_sign[i]`: +1 where segment i extends along its body's +x from the
    # body's origin (its joint), -1 where it extends along -x.
    if anchored_end == 'first':
      self._root_index = 0
      chains = [list(range(n))]
    elif anchored_end == 'last':
      self._root_index = n - 1
      chains = [list(reversed(range(n)))]
    else:
      self._root_index = n // 2
      chains = [list(range(n // 2, n)), list(reversed(range(n // 2)))]
    self._sign = {}
    bodies, joints, keypoints = {}, {}, {}
    for chain_number, chain in enumerate(chains):
      parent = (self._mjcf_root.worldbody if chain_number == 0
                else bodies[self._root_index])
      for index in chain:
        body = parent.add('body', name=f'segment_{index:02d}')
        if index != self._root_index or anchored_end is not None:
          joints[index] = body.add('joint', name=f'joint_{index:02d}')
        body.add('geom', name=f'capsule_{index:02d}')
        keypoints[index] = body.add(
            'site', name=f'keypoint_{index:02d}', rgba=[1, 1, 1, 1], group=4)
        bodies[index] = body
        # Along the chain from P_0 towards P_{n-1} grows along +x.
        self._sign[index] = (-1.0 if anchored_end is None
                             and index < self._root_index else 1.0)
        parent = body
    # End-tip sites: P_0's outer tip and P_{n-1}'s outer tip.
    self._first_tip = bodies[0].add('site', name='tip_first', size=[0.005])
    self._last_tip = bodies[self._num_segments - 1].add(
        'site', name='tip_last', size=[0.005])
    self._bodies = tuple(bodies[i] for i in range(self._num_segments))
    self._keypoint_sites = tuple(
        keypoints[i] for i in range(self._num_segments))
    self._joints = tuple(joints[i] for i in sorted(joints))
    self._capsules = tuple(b.geom[0] for b in self._bodies)
    self._dimensions = None
    self.set_dimensions(length=length, radius=radius, mass=mass)

  def set_dimensions(self, length, radius, mass):
    """Sets the DLO's length (m), radius (m) and mass (kg) in its MJCF.

    These change the compiled model: a physics compiled before the call
    does not see them (the environment recompiles). Returns whether anything
    changed.
    """
    for label, value in (('length', length), ('radius', radius),
                         ('mass', mass)):
      _check_positive(label, value)
    _check_shape(self._num_segments, length, radius)
    dimensions = (float(length), float(radius), float(mass))
    if dimensions == self._dimensions:
      return False
    self._dimensions = dimensions
    segment = length / self._num_segments
    self._segment_length = segment
    self._mjcf_root.default.geom.set_attributes(
        size=[radius], mass=mass / self._num_segments)
    root = self._root_index
    for index, body in enumerate(self._bodies):
      sign = self._sign[index]
      # A body's origin is its joint: the far end of its parent segment, or
      # (the first body of the chain hanging towards P_0) the root's origin.
      parent_is_root_across = (self._anchored_end is None
                               and index == root - 1)
      if index == root or parent_is_root_across:
        body.pos = [0, 0, 0]
      else:
        body.pos = [sign * segment, 0, 0]
      inset = [radius, radius]  # at the joint end (0) and the far end.
      if self._overlapping:
        inset = [0.0, 0.0]
        # The DLO's outer tips stay where tip_to_tip puts them.
        for end in (0, self._num_segments - 1):
          if index == end:
            tip = self._tip_at_origin(end)
            inset[0 if tip else 1] = radius
      body.geom[0].fromto = [sign * inset[0], 0, 0,
                             sign * (segment - inset[1]), 0, 0]
      self._keypoint_sites[index].pos = [sign * segment / 2, 0, 0]
      self._keypoint_sites[index].size = [radius * 0.3]
    self._first_tip.pos = [0.0 if self._tip_at_origin(0)
                           else self._sign[0] * segment, 0, 0]
    self._last_tip.pos = [0.0 if self._tip_at_origin(self._num_segments - 1)
                          else segment, 0, 0]
    return True

  def _tip_at_origin(self, end):
    """Whether end segment `end`'s outer tip is its body's origin (the
    anchored root) rather than its far end."""
    return ((end == 0 and self._anchored_end == 'first')
            or (end == self._num_segments - 1
                and self._anchored_end == 'last'))

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def num_segments(self):
    return self._num_segments

  @property
  def segment_length(self):
    """Centre-line length of one segment, m."""
    return self._segment_length

  @property
  def length(self):
    """Tip-to-tip length, m (as last set in the MJCF)."""
    return self._dimensions[0]

  @property
  def radius(self):
    """Capsule radius, m (as last set in the MJCF)."""
    return self._dimensions[1]

  @property
  def mass(self):
    """Total mass, kg (as last set in the MJCF)."""
    return self._dimensions[2]

  @property
  def anchored_end(self):
    return self._anchored_end

  @property
  def root_body(self):
    """The chain's root: the middle segment n // 2 of a free DLO, or the
    anchored end's segment."""
    return self._mjcf_root.worldbody.body[0]

  @property
  def root_index(self):
    """Keypoint index of the root body's segment."""
    return self._root_index

  @property
  def root_offset(self):
    """Arc length (m) from P_0's tip to the root body's origin: 0 ('first'),
    `root_index` segments (free) or the whole length ('last')."""
    if self._anchored_end == 'last':
      return self._num_segments * self._segment_length
    return self._root_index * self._segment_length

  @property
  def root_direction_sign(self):
    """+1 where the root body's +x points from P_0 towards P_{n-1}, -1 where
    it points back (anchored at 'last')."""
    return -1.0 if self._anchored_end == 'last' else 1.0

  @property
  def bodies(self):
    """Segment bodies, in keypoint order P_0 .. P_{n-1}."""
    return self._bodies

  @property
  def capsules(self):
    """Capsule geoms, in keypoint order."""
    return self._capsules

  @property
  def keypoint_sites(self):
    """Sites at the capsule centres P_0 .. P_{n-1}."""
    return self._keypoint_sites

  @property
  def observed_keypoints(self):
    """Indices of the keypoints `observables.keypoint_positions` shows."""
    return self._observed_keypoints

  def _build_observables(self):
    return DLOObservables(self)

  @property
  def joints(self):
    """Ball joints, in keypoint order of the segment that carries them."""
    return self._joints

  @property
  def first_tip_site(self):
    """The outer tip of segment 0 (the P_0 end of the DLO)."""
    return self._first_tip

  @property
  def last_tip_site(self):
    """The outer tip of segment n-1 (the P_{n-1} end of the DLO)."""
    return self._last_tip
