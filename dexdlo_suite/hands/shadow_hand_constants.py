"""Names of the Menagerie Shadow Hand (right) that code and tests share.

The order of `JOINT_NAMES` is the order of the hand joint observations; the
order of `ACTUATOR_NAMES` is the order of the action vector. Both follow the
Menagerie `right_hand.xml`.
"""

MENAGERIE_ROBOT = 'shadow_hand'
MENAGERIE_XML = 'right_hand.xml'

# 24 joints, kinematic order of the Menagerie model.
JOINT_NAMES = (
    'rh_WRJ2', 'rh_WRJ1',
    'rh_FFJ4', 'rh_FFJ3', 'rh_FFJ2', 'rh_FFJ1',
    'rh_MFJ4', 'rh_MFJ3', 'rh_MFJ2', 'rh_MFJ1',
    'rh_RFJ4', 'rh_RFJ3', 'rh_RFJ2', 'rh_RFJ1',
    'rh_LFJ5', 'rh_LFJ4', 'rh_LFJ3', 'rh_LFJ2', 'rh_LFJ1',
    'rh_THJ5', 'rh_THJ4', 'rh_THJ3', 'rh_THJ2', 'rh_THJ1',
)

# 20 position actuators; the four *J0 drive the coupled distal pair J1+J2
# through a fixed tendon, so their target is the sum of two joint angles.
ACTUATOR_NAMES = (
    'rh_A_WRJ2', 'rh_A_WRJ1',
    'rh_A_THJ5', 'rh_A_THJ4', 'rh_A_THJ3', 'rh_A_THJ2', 'rh_A_THJ1',
    'rh_A_FFJ4', 'rh_A_FFJ3', 'rh_A_FFJ0',
    'rh_A_MFJ4', 'rh_A_MFJ3', 'rh_A_MFJ0',
    'rh_A_RFJ4', 'rh_A_RFJ3', 'rh_A_RFJ0',
    'rh_A_LFJ5', 'rh_A_LFJ4', 'rh_A_LFJ3', 'rh_A_LFJ0',
)

NUM_JOINTS = len(JOINT_NAMES)
NUM_ACTUATORS = len(ACTUATOR_NAMES)

# Bodies of the model that the hand entity refers to.
BASE_BODY = 'rh_forearm'
WRIST_BODY = 'rh_wrist'
PALM_BODY = 'rh_palm'

# Fingertip sites added by the entity: (site name, distal body, position of
# the tip in the distal body's frame, metres). The tip is the far end of the
# distal collision mesh along the phalanx axis (measured from the mesh AABB).
FINGERTIP_SITES = (
    ('thtip', 'rh_thdistal', (0.0, 0.0, 0.035)),
    ('fftip', 'rh_ffdistal', (0.0, 0.0, 0.032)),
    ('mftip', 'rh_mfdistal', (0.0, 0.0, 0.032)),
    ('rftip', 'rh_rfdistal', (0.0, 0.0, 0.032)),
    ('lftip', 'rh_lfdistal', (0.0, 0.0, 0.032)),
)
FINGERTIP_NAMES = tuple(name for name, _, _ in FINGERTIP_SITES)

# The palm site: centre of the palm's front surface (palm collision boxes end
# at y = -0.012 in the palm frame; the palm spans z = 0 .. 0.095 to the
# knuckles). It is "the hand palm" of the paper: G of the grab and pull
# tasks, and the reference of every DLO-to-palm observation.
PALM_SITE = ('palm', PALM_BODY, (0.005, -0.012, 0.045))

# Sites that span the contact-state surfaces (see `dexdlo_suite.geometry`):
# joint centres along the thumb and the index finger, the wrist joint and the
# hand base. Each is placed at the origin of the named body.
SURFACE_SITES = (
    ('th_proximal', 'rh_thproximal'),
    ('th_middle', 'rh_thmiddle'),
    ('th_distal', 'rh_thdistal'),
    ('ff_proximal', 'rh_ffproximal'),
    ('ff_middle', 'rh_ffmiddle'),
    ('ff_distal', 'rh_ffdistal'),
    ('wrist', WRIST_BODY),
    ('base', BASE_BODY),
)

# Thumb and index chains, proximal to distal, ending at their fingertips.
THUMB_CHAIN = ('th_proximal', 'th_middle', 'th_distal', 'thtip')
INDEX_CHAIN = ('ff_proximal', 'ff_middle', 'ff_distal', 'fftip')
