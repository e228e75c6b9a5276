"""The DLO entity's kinematic tree: where it is rooted and what stays the same.

A free DLO is rooted at its middle segment (two child chains, so that its
block of the mass matrix is two shallow blocks); an anchored one at its pinned
tip. Whatever the root, the keypoints, tips, joints and bodies keep their
meaning, also after `set_dimensions`.
"""

from dm_control import mjcf
import numpy as np
import pytest

from dexdlo_suite import dlo as dlo_module


def _compile(dlo):
  physics = mjcf.Physics.from_mjcf_model(dlo.mjcf_model)
  physics.forward()
  return physics


def _depth(model, body_id):
  depth = 0
  while body_id != 0:
    body_id = model.body_parentid[body_id]
    depth += 1
  return depth


@pytest.mark.parametrize('anchored_end', dlo_module.ANCHORED_ENDS)
@pytest.mark.parametrize('dimensions', [None, (1.2, 0.01, 0.3)])
def test_straight_dlo_keeps_its_keypoints_tips_and_order(anchored_end,
                                                         dimensions):
  dlo = dlo_module.DLO(anchored_end=anchored_end)
  if dimensions is not None:
    assert dlo.set_dimensions(*dimensions)
  physics = _compile(dlo)
  n, segment = dlo.num_segments, dlo.segment_length
  first = physics.bind(dlo.first_tip_site).xpos
  last = physics.bind(dlo.last_tip_site).xpos
  keypoints = physics.bind(dlo.keypoint_sites).xpos
  # In the entity frame the DLO grows from P_0's tip along +x (anchored at
  # 'last': from P_{n-1}'s tip along +x, so P_0 is at the far end).
  direction = -1.0 if anchored_end == 'last' else 1.0
  expected = first + direction * np.outer(np.arange(n) + 0.5, [segment, 0, 0])
  np.testing.assert_allclose(keypoints, expected, atol=1e-12)
  np.testing.assert_allclose(np.linalg.norm(last - first), dlo.length,
                             rtol=1e-12)
  # Keypoint = capsule centre; capsules and bodies in keypoint order.
  capsules = physics.bind(dlo.capsules)
  np.testing.assert_allclose(capsules.xpos, keypoints, atol=1e-12)
  np.testing.assert_allclose(capsules.size[:, 0], dlo.radius)
  np.testing.assert_allclose(physics.bind(dlo.root_body).xpos,
                             first + direction * dlo.root_offset
                             * np.array([1.0, 0, 0]), atol=1e-12)
  assert [b.name for b in dlo.bodies] == [f'segment_{i:02d}'
                                         for i in range(n)]
  joint_segments = [int(j.name.split('_')[1]) for j in dlo.joints]
  assert joint_segments == sorted(joint_segments)
  for joint in dlo.joints:
    assert joint.parent is dlo.bodies[int(joint.name.split('_')[1])]


def test_free_dlo_is_rooted_at_its_middle_segment():
  dlo = dlo_module.DLO()
  n = dlo.num_segments
  assert dlo.root_body is dlo.bodies[n // 2]
  assert dlo.root_index == n // 2
  # Every segment but the root carries a ball joint (the root gets the free
  # joint when the entity is attached as a free entity).
  assert [int(j.name.split('_')[1]) for j in dlo.joints] == [
      i for i in range(n) if i != n // 2]
  physics = _compile(dlo)
  model = physics.model
  depths = [_depth(model, physics.bind(b).element_id) for b in dlo.bodies]
  # Two chains hanging from the root: no body deeper than about n / 2.
  assert max(depths) <= n // 2 + 1
  assert depths[n // 2] == 1
  # ... so the mass matrix is far sparser than one n-deep serial chain's.
  # (The standalone entity has no free joint: 3 (n - 1) ball-joint dofs.)
  dofs = 3 * (n - 1)
  serial_nm = dofs * (dofs + 1) // 2
  assert model.nM < 0.6 * serial_nm


@pytest.mark.parametrize('anchored_end, pinned', [('first', 0), ('last', -1)])
def test_anchored_dlo_is_rooted_at_its_pinned_tip(anchored_end, pinned):
  dlo = dlo_module.DLO(anchored_end=anchored_end)
  assert dlo.root_body is dlo.bodies[pinned]
  tip = dlo.first_tip_site if anchored_end == 'first' else dlo.last_tip_site
  assert tip.parent is dlo.root_body
  physics = _compile(dlo)
  # The root's ball joint sits exactly at the pinned tip.
  joint = physics.bind(dlo.joints[pinned])
  np.testing.assert_allclose(joint.xanchor, physics.bind(tip).xpos,
                             atol=1e-12)
  assert len(dlo.joints) == dlo.num_segments


def _surface_extent(physics, dlo):
  """Each capsule's (start, end) along the DLO, arc length from P_0's tip
  (m), caps included, for a straight DLO along the world's x axis."""
  capsules = physics.bind(dlo.capsules)
  origin = physics.bind(dlo.first_tip_site).xpos
  sign = np.sign(physics.bind(dlo.last_tip_site).xpos[0] - origin[0])
  centres = sign * (capsules.xpos[:, 0] - origin[0])
  half = capsules.size[:, 1] + capsules.size[:, 0]  # half-length + cap.
  return np.stack([centres - half, centres + half], axis=1)


@pytest.mark.parametrize('anchored_end', dlo_module.ANCHORED_ENDS)
def test_tip_to_tip_capsules_touch_only_at_the_joints(anchored_end):
  dlo = dlo_module.DLO(anchored_end=anchored_end)
  extent = _surface_extent(_compile(dlo), dlo)
  segment = dlo.segment_length
  # Each capsule covers exactly its segment: neighbours meet at a point.
  np.testing.assert_allclose(extent[:, 0], np.arange(25) * segment,
                             atol=1e-12)
  np.testing.assert_allclose(extent[:, 1], (np.arange(25) + 1) * segment,
                             atol=1e-12)


@pytest.mark.parametrize('anchored_end', dlo_module.ANCHORED_ENDS)
def test_overlapping_capsules_make_a_smooth_dlo_of_the_same_length(
    anchored_end):
  dlo = dlo_module.DLO(anchored_end=anchored_end, capsules='overlapping')
  physics = _compile(dlo)
  extent = _surface_extent(physics, dlo)
  segment, radius = dlo.segment_length, dlo.radius
  # Every inner joint lies one radius inside both of its capsules: the
  # cylinders meet there, no waist; the outer tips stay where they were.
  np.testing.assert_allclose(extent[1:, 0], np.arange(1, 25) * segment
                             - radius, atol=1e-12)
  np.testing.assert_allclose(extent[:-1, 1], np.arange(1, 25) * segment
                             + radius, atol=1e-12)
  np.testing.assert_allclose([extent[0, 0], extent[-1, 1]],
                             [0.0, 1.45], atol=1e-12)
  np.testing.assert_allclose(
      np.linalg.norm(physics.bind(dlo.last_tip_site).xpos
                     - physics.bind(dlo.first_tip_site).xpos), 1.45,
      rtol=1e-12)
  # The paper's mass (Table "DLO parameter randomization range": 250 g).
  np.testing.assert_allclose(physics.bind(dlo.bodies).mass.sum(), 0.250)


def test_the_hands_contact_settings_are_the_menagerie_plastic_class():
  hand, default = dlo_module.DLO(contact='hand'), dlo_module.DLO()
  hand_physics, default_physics = _compile(hand), _compile(default)
  geoms = hand_physics.bind(hand.capsules)
  np.testing.assert_allclose(geoms.solref, [[0.005, 1.0]] * 25)
  np.testing.assert_allclose(geoms.solimp[:, :3], [[0.5, 0.99, 0.0001]] * 25)
  # MuJoCo's defaults otherwise.
  np.testing.assert_allclose(default_physics.bind(default.capsules).solref,
                             [[0.02, 1.0]] * 25)


@pytest.mark.parametrize('argument', ['capsules', 'contact'])
def test_an_unknown_layout_or_contact_is_refused(argument):
  with pytest.raises(ValueError, match=f'DLO {argument} must be one of'):
    dlo_module.DLO(**{argument: 'braided'})
