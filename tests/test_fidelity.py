"""Physical fidelity of the chosen simulation settings (`assets/arena.xml`).

Each test is a physical check that a faster setting must also pass before it
is taken (BUILD_NOTES.md, "Physics settings"): the DLO stays connected, does not
stretch under the 0.4 kg weight, lies still in the hand, is held by a closed
hand against gravity, and does not sink into what it rests on.

The `measure_*` functions return the measured quantity so that
`agents/benchmark.py`-style sweeps can apply them to other settings; the
tests assert the thresholds of the issue on the settings as shipped.
"""

import dataclasses

import numpy as np
import poses
import pytest

from dexdlo_suite import props
from dexdlo_suite import rewards
from dexdlo_suite import suite
from dexdlo_suite.hands import shadow_hand_constants as hand_consts
from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import grab
from dexdlo_suite.tasks import pull
from dm_control import composer

MAX_GAP = 0.001  # m, between consecutive capsules (issue).
MAX_STRETCH = 0.01  # relative, under the 0.4 kg weight (issue).
MAX_REST_SPEED = 0.001  # m/s, keypoints of a DLO at rest in the hand (issue).
MAX_PENETRATION = 0.002  # m, DLO contacts at rest (issue).
# Ours: "after settling" -- the draped DLO's slowest mode (slide on the
# floor) decays below 1 mm/s after about 2.7 s with the shipped settings
# (0.8 mm/s at 4 s).
SETTLE_SECONDS = 4.0
REST_WINDOW = 0.3  # s over which the rest speed is the maximum.
# Ours: a held DLO may creep at most this far along its length through the
# closed hand in HOLD_SECONDS, and must stay within HOLD_REACH of the palm.
# (The DLO settles about 2 cm into the fist when the load comes on; an open
# hand lets it slide off and fall, metres.)
MAX_SLIP = 0.04  # m
HOLD_REACH = 0.08  # m
HOLD_SECONDS = 2.0

# A fist around a DLO lying across the palm: index to little finger flexed
# (J3 and the coupled distal pair J0), thumb rotated over the palm and
# flexed. Targets are fractions of each actuator's range (0 = lower limit).
FIST_FRACTIONS = {
    'rh_A_FFJ3': 1.0, 'rh_A_FFJ0': 0.6,
    'rh_A_MFJ3': 1.0, 'rh_A_MFJ0': 0.6,
    'rh_A_RFJ3': 1.0, 'rh_A_RFJ0': 0.6,
    'rh_A_LFJ3': 1.0, 'rh_A_LFJ0': 0.6, 'rh_A_LFJ5': 0.5,
    'rh_A_THJ5': 0.8, 'rh_A_THJ4': 1.0, 'rh_A_THJ2': 0.6, 'rh_A_THJ1': 0.8,
}


def _steps(seconds):
  return int(round(seconds / base.CONTROL_TIMESTEP))


def make_env(task_name='grab_right', seed=0, task=None):
  if task is not None:
    return composer.Environment(task, random_state=seed,
                                strip_singleton_obs_buffer_dim=True)
  return suite.load('dexdlo', task_name,
                    environment_kwargs={'random_state': seed})


def capsule_gaps(physics, dlo):
  """(n-1,) distances between the touching ends of consecutive capsules'
  centre-line segments (each spans the full segment length), m."""
  capsules = physics.bind(dlo.capsules)
  centres = np.array(capsules.xpos)
  axes = np.array(capsules.xmat).reshape(-1, 3, 3)[:, :, 2]
  half = 0.5 * dlo.segment_length
  ends = centres[:, None] + np.array([-1.0, 1.0])[None, :, None] * half * (
      axes[:, None])  # (n, 2, 3)
  pairwise = np.linalg.norm(ends[:-1, :, None] - ends[1:, None, :], axis=-1)
  return pairwise.reshape(len(centres) - 1, -1).min(axis=1)


def centre_line_length(physics, dlo):
  """Tip to tip along the joint centres, m."""
  points = ([physics.bind(dlo.first_tip_site).xpos]
            + [_shared_end(physics, dlo, i)
               for i in range(dlo.num_segments - 1)]
            + [physics.bind(dlo.last_tip_site).xpos])
  points = np.array(points)
  return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _shared_end(physics, dlo, i):
  """The end that capsule i shares with capsule i+1 (midpoint of the two
  closest ends)."""
  capsules = physics.bind(dlo.capsules)
  centres = np.array(capsules.xpos)[i:i + 2]
  axes = np.array(capsules.xmat).reshape(-1, 3, 3)[i:i + 2, :, 2]
  half = 0.5 * dlo.segment_length
  ends = centres[:, None] + np.array([-1.0, 1.0])[None, :, None] * half * (
      axes[:, None])
  distances = np.linalg.norm(ends[0][:, None] - ends[1][None], axis=-1)
  a, b = np.unravel_index(np.argmin(distances), distances.shape)
  return 0.5 * (ends[0][a] + ends[1][b])


def arc_position(keypoints, point, spacing):
  """(s, distance): the arc-length coordinate (m, from P_0, keypoint
  spacing `spacing`) of the keypoint polyline's point nearest `point`, and
  its distance to `point`."""
  start, direction = keypoints[:-1], np.diff(keypoints, axis=0)
  t = np.clip(np.sum((point - start) * direction, axis=1)
              / np.sum(direction * direction, axis=1), 0.0, 1.0)
  distances = np.linalg.norm(start + t[:, None] * direction - point, axis=1)
  i = int(np.argmin(distances))
  return (i + t[i]) * spacing, float(distances[i])


def dlo_contact_depth(physics, dlo):
  """Deepest penetration (m, >= 0) over contacts that involve the DLO."""
  data = physics.data
  ids = set(int(i) for i in physics.bind(dlo.capsules).element_id)
  contact = data.contact
  mask = np.array([g1 in ids or g2 in ids
                   for g1, g2 in zip(contact.geom1, contact.geom2)], bool)
  if not mask.any():
    return 0.0
  return float(max(0.0, -np.min(contact.dist[mask])))


def _target(env, fractions):
  spec = env.action_spec()
  target = np.clip(np.zeros(spec.shape), spec.minimum, spec.maximum)
  for name, fraction in fractions.items():
    i = hand_consts.ACTUATOR_NAMES.index(name)
    target[i] = spec.minimum[i] + fraction * (spec.maximum[i] - spec.minimum[i])
  return target


def _rest_action(env):
  """The initial (open) targets: the hand holds its starting pose."""
  spec = env.action_spec()
  return np.clip(np.zeros(spec.shape), spec.minimum, spec.maximum)


# --- Measurements. ---


def measure_gaps_random(seconds=2.0, seed=0, configure=None):
  """Largest capsule gap over an episode with random actions (grab_right)."""
  env = make_env('grab_right', seed)
  env.reset()
  if configure:
    configure(env.physics)
  rng = np.random.RandomState(seed)
  spec = env.action_spec()
  worst = 0.0
  for _ in range(_steps(seconds)):
    env.step(rng.uniform(spec.minimum, spec.maximum))
    worst = max(worst, capsule_gaps(env.physics, env.task.dlo).max())
  return worst


def measure_fall_onto_hand(seconds=SETTLE_SECONDS + REST_WINDOW,
                           configure=None):
  """(largest gap, deepest DLO contact at the end, fastest speed of a
  keypoint on the hand over the last REST_WINDOW s) for the DLO dropped 10 cm onto the hand held
  in a hook (an open hand lets it roll off the fingers); it drapes over the
  hand onto the floor 12 cm below the palm."""
  env = make_env('grab_right')
  env.reset()
  if configure:
    configure(env.physics)
  action = poses.target(env, poses.HOOK)
  worst_gap = 0.0
  keypoints = []
  for _ in range(_steps(seconds)):
    env.step(action)
    worst_gap = max(worst_gap, capsule_gaps(env.physics, env.task.dlo).max())
    keypoints.append(env.task.step_state.keypoints.copy())
  tail = np.array(keypoints[-_steps(REST_WINDOW) - 1:])
  # The keypoints on the hand (within the drop rule's reach of the palm):
  # the draped ends creep on the floor at about 1 mm/s for seconds more.
  palm = env.task.step_state.palm
  on_hand = np.linalg.norm(tail[-1] - palm, axis=-1) < (
      rewards.DROP_PALM_DISTANCE)
  assert on_hand.any(), 'the DLO is not on the hand'
  speed = np.linalg.norm(np.diff(tail[:, on_hand], axis=0), axis=-1).max() / (
      base.CONTROL_TIMESTEP)
  return worst_gap, dlo_contact_depth(env.physics, env.task.dlo), speed


def measure_hanging_stretch(seconds=1.5, configure=None):
  """Largest relative change of the DLO's centre-line length while the
  0.4 kg weight hangs on it (pull task, open hand)."""
  task = pull.Pull(pull.default_config(), weight_mass=props.MAX_WEIGHT_MASS)
  env = make_env(task=task)
  env.reset()
  if configure:
    configure(env.physics)
  dlo = env.task.dlo
  nominal = dlo.segment_length * dlo.num_segments
  action = _rest_action(env)
  worst = 0.0
  tension_seen = False
  for _ in range(_steps(seconds)):
    env.step(action)
    length = centre_line_length(env.physics, dlo)
    worst = max(worst, abs(length - nominal) / nominal)
    string = env.physics.bind(task.string)
    tension_seen |= bool(string.length >= string.range[1] - 1e-3)
  return worst, tension_seen


def measure_hold(hold_seconds=HOLD_SECONDS, closed=True, configure=None):
  """A soft DLO lies off-centre across the palm (P_6 over it, so its longer
  side outweighs the shorter one 3 to 1) with its ends on the floor; the hand
  closes into a fist around it (or stays open, `closed=False`); then the
  floor stops colliding and gravity pulls the whole DLO down through the
  hand for `hold_seconds`.

  The physics is stepped directly (the task's drop rule would end the
  episode). Returns (slip, reach): how far (m, along the DLO) the DLO's point
  nearest the palm moved while held, and the largest distance from the palm
  to the DLO during the hold."""
  config = dataclasses.replace(
      grab.default_config(grab.RIGHT_KEYPOINT), stiffness_type='soft',
      placement_keypoint=6)
  env = make_env(task=grab.Grab(config))
  env.reset()
  physics, task = env.physics, env.task
  if configure:
    configure(physics)
  rest = _rest_action(env)
  fist = _target(env, FIST_FRACTIONS) if closed else rest
  actuators = physics.bind(task.hand.actuators)
  keypoints = physics.bind(task.dlo.keypoint_sites)
  palm = physics.bind(task.hand.palm_site)

  def run(seconds, target):
    for _ in range(int(round(seconds / base.PHYSICS_TIMESTEP))):
      actuators.ctrl = target
      physics.step()

  def nearest():
    return arc_position(np.array(keypoints.xpos), np.array(palm.xpos),
                        task.dlo.segment_length)

  run(1.0, rest)  # the DLO falls onto the palm and settles
  for fraction in np.linspace(0, 1, 41)[1:]:  # close over 0.4 s
    run(0.01, rest + fraction * (fist - rest))
  run(0.5, fist)
  floor = physics.bind(task.arena.floor)
  floor.contype, floor.conaffinity = 0, 0
  start, reach = nearest()
  position = start
  for _ in range(_steps(hold_seconds)):
    run(base.CONTROL_TIMESTEP, fist)
    position, distance = nearest()
    reach = max(reach, distance)
  return abs(position - start), reach


# --- Tests on the shipped settings. ---


def test_capsule_gaps_are_measured_between_touching_ends():
  env = make_env()
  env.reset()
  gaps = capsule_gaps(env.physics, env.task.dlo)
  assert gaps.shape == (env.task.dlo.num_segments - 1,)
  assert gaps.max() < 1e-9
  length = centre_line_length(env.physics, env.task.dlo)
  dlo = env.task.dlo
  np.testing.assert_allclose(length, dlo.segment_length * dlo.num_segments,
                             rtol=1e-9)


def test_dlo_stays_connected_under_random_actions():
  assert measure_gaps_random() < MAX_GAP


def test_dlo_falling_onto_the_hand_stays_connected_settles_and_does_not_sink():
  gap, depth, speed = measure_fall_onto_hand()
  assert gap < MAX_GAP
  assert depth < MAX_PENETRATION
  assert speed < MAX_REST_SPEED


def test_dlo_does_not_stretch_under_the_heaviest_weight():
  stretch, tension_seen = measure_hanging_stretch()
  assert tension_seen, 'the string never became taut: the test measured no load'
  assert stretch < MAX_STRETCH


def test_closed_hand_holds_the_dlo_against_gravity():
  slip, reach = measure_hold()
  assert slip < MAX_SLIP
  assert reach < HOLD_REACH


def test_open_hand_lets_the_same_dlo_slip_off():
  # The construction has teeth: without the fist, the DLO is lost.
  _, reach = measure_hold(closed=False)
  assert reach > HOLD_REACH


if __name__ == '__main__':
  pytest.main([__file__, '-q'])
