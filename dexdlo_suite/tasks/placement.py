"""Where the DLO starts (paper Sec. "Hand-DLO placement"; README
"Definitions").

The DLO starts straight along +y (P_0 on the hand's right-hand side, -y),
`DLO_START_HEIGHT` above the upper palm (`upper_palm_position`), positioned
so that the task's placement keypoint sits there. Positions are taken with
the hand at its default base and in its initial pose; the hand's base offset
(randomization) then moves the hand, not the DLO.
"""

from dm_control import mjcf
import numpy as np

DLO_START_HEIGHT = 0.10  # m above the palm (paper "Hand-DLO placement").


def upper_palm_position(palm, knuckle, finger_direction, dlo_radius):
  """Where the DLO's axis is placed over the hand, before the lift: "the
  upper area of the hand palm" (paper "DLO Grabbing"), made precise as the
  palm site moved along the fingers (`finger_direction`, a unit vector) to
  the index knuckle (the FFJ3 joint centre, the palm's upper edge) plus one
  DLO radius, so that the DLO comes to lie against the knuckles, over the
  web between the thumb and the index finger. `palm` and `knuckle`: the
  palm site and the index knuckle with the hand in its initial pose at this
  episode's base (world frame, m)."""
  to_knuckle = (knuckle - palm).dot(finger_direction)
  return palm + (to_knuckle + dlo_radius) * finger_direction


def start_tip(upper_palm, placement_keypoint, segment_length,
              right_side_direction):
  """World position of P_0's outer tip when the DLO is placed (straight),
  keypoint `placement_keypoint` `DLO_START_HEIGHT` above `upper_palm`."""
  reference = upper_palm + np.array([0, 0, DLO_START_HEIGHT])
  along = -right_side_direction  # P_0 -> P_{n-1}.
  return reference - (placement_keypoint + 0.5) * segment_length * along


def place_dlo(physics, dlo, anchor, first_tip, right_side_direction,
              rotations):
  """Puts `dlo` straight from `first_tip` along -`right_side_direction`,
  its ball joints turned by `rotations` (rotation vectors, rad, one row per
  joint), at rest; an anchored DLO is placed by moving its `anchor`."""
  along = -right_side_direction
  quats = np.array([axis_angle_to_quat(r) for r in rotations])
  physics.bind(dlo.joints).qpos = quats.ravel()
  physics.bind(dlo.joints).qvel = 0.0
  # The root body's origin: the pinned tip of an anchored DLO, or the
  # joint before the middle segment of a free one (see dlo.DLO).
  root_origin = first_tip + dlo.root_offset * along
  root_quat = quat_x_to(dlo.root_direction_sign * along)
  if anchor is None:
    dlo.set_pose(physics, position=root_origin, quaternion=root_quat)
    dlo.set_velocity(physics, velocity=np.zeros(3),
                     angular_velocity=np.zeros(3))
  else:
    anchor.set_pose(physics, position=root_origin)
    physics.bind(mjcf.get_attachment_frame(dlo.mjcf_model)).quat = root_quat


def axis_angle_to_quat(rotation_vector):
  """The unit quaternion (w, x, y, z) of a rotation vector (rad)."""
  angle = np.linalg.norm(rotation_vector)
  if angle < 1e-12:
    return np.array([1.0, 0.0, 0.0, 0.0])
  axis = rotation_vector / angle
  return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_x_to(direction):
  """Quaternion of the rotation about z that maps +x onto `direction`."""
  yaw = np.arctan2(direction[1], direction[0])
  return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
