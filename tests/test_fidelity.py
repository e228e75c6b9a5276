"""Physical fidelity of the chosen simulation settings (`assets/arena.xml`).

Each test is a physical check that a faster setting must also pass before it
is taken (BUILD_NOTES.md, "Physics settings"), measured where the physics can
break it: under random actions the DLO does not pass through what it hits
and the hand stays within its joint limits; dropped onto the hand, the DLO
loses energy, comes to rest and does not sink into what it rests on; the
string holding the 0.4 kg weight does not stretch; a closed hand holds the
DLO against gravity.

The DLO is a chain of bodies on ball joints, in generalized coordinates: its
capsules cannot come apart and its centre line cannot stretch, whatever the
physics does, so neither is checked. A blow-up must fail every check: the
measurements propagate NaN (`np.max`, not `max`), and an episode that ends in
'physics_divergence' (MuJoCo resets a diverged state, which would then
measure as healthy) fails the check it happened in.

The `measure_*` functions return the measured quantities so that
`agents/benchmark.py`-style sweeps can apply them to other settings
(`configure` changes the compiled model first); the tests assert the
thresholds on the settings as shipped, and that softer settings fail them.
"""

import dataclasses

import mujoco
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
from dm_control import mjcf

# Ours: under random actions the DLO hits the floor and is slammed by the
# fingers; it must never sink as deep as its radius (the paper's 20 mm) into
# what it hits, i.e. its centre line never enters another body. Measured:
# 15 mm (an impact on the floor); with soft contacts (solref 0.1 s) 99 mm.
MAX_IMPACT_DEPTH = 0.020  # m
# Ours: how far a hand joint may go beyond its range under random actions.
# Measured: 4.5 mrad; with the joint limits disabled 12.6 mrad.
MAX_LIMIT_VIOLATION = 0.01  # rad
MAX_REST_SPEED = 0.001  # m/s, keypoints of a DLO at rest in the hand (ours).
MAX_PENETRATION = 0.002  # m, DLO contacts at rest (ours).
# Ours: once the DLO has landed on the still hand, the system's mechanical
# energy (MuJoCo's kinetic plus potential) may not rise by more than this in
# a control step: a passive DLO on a still hand only loses energy. Measured:
# it never rises (the largest change is -1e-5 J); underdamped contacts
# (solref 0.004 s, damping ratio 0.1) make it rise without bound.
MAX_ENERGY_RISE = 1e-4  # J per control step
ENERGY_FROM = 0.5  # s: the DLO has landed and the hand holds its hook.
# Ours: the string's length limit is a soft constraint (`pull.STRING_SOLREF`,
# "inextensible when taut"); under the 0.4 kg weight hanging still it may
# stretch by this fraction of its length. Measured: 4e-5; with MuJoCo's
# default softness (solref 0.02 s) 6e-4.
MAX_STRETCH = 1e-4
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


class DivergedError(AssertionError):
  """A measured episode ended in 'physics_divergence'."""


def _step(env, action):
  """env.step, refusing a diverged step: MuJoCo resets a diverged state,
  which every later measurement would find healthy."""
  timestep = env.step(action)
  if timestep.last() and env.task.failure_reason == 'physics_divergence':
    raise DivergedError(f'the physics diverged: {env.task.divergence_cause}')
  return timestep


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
  # np.maximum, not max: a NaN distance must not read as no penetration.
  return float(np.maximum(0.0, -np.min(contact.dist[mask])))


def joint_limit_violation(physics, hand):
  """How far (rad, >= 0) the hand's joints are beyond their ranges, the
  largest over the joints (NaN for a NaN angle)."""
  joints = physics.bind(hand.joints)
  angle, (low, high) = np.array(joints.qpos), np.array(joints.range).T
  return float(np.max(np.maximum(0.0, np.maximum(low - angle, angle - high))))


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


def measure_random_actions(seconds=2.0, seed=0, configure=None):
  """(deepest DLO contact, largest hand joint-limit violation) over an
  episode of uniformly random actions (grab_right), m and rad."""
  env = make_env('grab_right', seed)
  env.reset()
  if configure:
    configure(env.physics)
  rng = np.random.RandomState(seed)
  spec = env.action_spec()
  depths, violations = [], []
  for _ in range(_steps(seconds)):
    _step(env, rng.uniform(spec.minimum, spec.maximum))
    depths.append(dlo_contact_depth(env.physics, env.task.dlo))
    violations.append(joint_limit_violation(env.physics, env.task.hand))
  return float(np.max(depths)), float(np.max(violations))


def measure_fall_onto_hand(seconds=SETTLE_SECONDS + REST_WINDOW,
                           configure=None):
  """(largest rise of the mechanical energy in a control step from
  ENERGY_FROM on, deepest DLO contact at the end, fastest speed of a
  keypoint on the hand over the last REST_WINDOW s) for the DLO dropped
  10 cm onto the hand held in a hook (an open hand lets it roll off the
  fingers); it drapes over the hand onto the floor 12 cm below the palm."""
  env = make_env('grab_right')
  env.reset()
  physics = env.physics
  physics.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
  if configure:
    configure(physics)
  action = poses.target(env, poses.HOOK)
  keypoints, energy = [], []
  for _ in range(_steps(seconds)):
    _step(env, action)
    keypoints.append(env.task.step_state.keypoints.copy())
    energy.append(float(np.sum(physics.data.energy)))
  energy_rise = float(np.max(np.diff(energy[_steps(ENERGY_FROM):])))
  tail = np.array(keypoints[-_steps(REST_WINDOW) - 1:])
  # The keypoints on the hand (within the drop rule's reach of the palm):
  # the draped ends creep on the floor at about 1 mm/s for seconds more.
  palm = env.task.step_state.palm
  on_hand = np.linalg.norm(tail[-1] - palm, axis=-1) < (
      rewards.DROP_PALM_DISTANCE)
  assert on_hand.any(), 'the DLO is not on the hand'
  speed = np.linalg.norm(np.diff(tail[:, on_hand], axis=0), axis=-1).max() / (
      base.CONTROL_TIMESTEP)
  return energy_rise, dlo_contact_depth(physics, env.task.dlo), speed


def measure_hanging_stretch(seconds=0.35, configure=None):
  """(largest stretch of the string beyond its length limit, as a fraction
  of the limit; whether the string was taut) while the 0.4 kg weight hangs
  still beneath the pulley on it: pull with P_0's end pinned (the pulley's
  side of the string fixed), the hand open. The DLO, no longer held, drops
  from the hand after about 0.4 s (the episode's end)."""
  config = dataclasses.replace(pull.default_config(), anchored_end='first')
  task = pull.Pull(config, weight_mass=props.MAX_WEIGHT_MASS)
  env = make_env(task=task)
  env.reset()
  if configure:
    configure(env.physics)
  action = _rest_action(env)
  stretches = []
  tension_seen = False
  for _ in range(_steps(seconds)):
    assert not _step(env, action).last(), env.task.failure_reason
    string = env.physics.bind(task.string)
    limit = float(string.range[1])
    stretches.append((float(string.length) - limit) / limit)
    tension_seen |= bool(string.length >= limit - 1e-3)
  return float(np.max(stretches)), tension_seen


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


def test_the_measurements_see_penetration_limit_violation_and_nan():
  env = make_env()
  env.reset()
  physics, task = env.physics, env.task
  assert dlo_contact_depth(physics, task.dlo) == 0.0  # In the air.
  assert joint_limit_violation(physics, task.hand) == 0.0
  # The straight DLO moved away from the hand and lowered 5 mm into the
  # floor.
  root = physics.bind(mjcf.get_frame_freejoint(task.dlo.mjcf_model))
  capsules = physics.bind(task.dlo.capsules)
  lowest = np.min(capsules.xpos[:, 2]) - task.dlo.radius
  root.qpos[:3] += [1.5, 1.5, task.config.floor_height - 0.005 - lowest]
  physics.forward()
  assert dlo_contact_depth(physics, task.dlo) == pytest.approx(0.005,
                                                               abs=1e-4)
  joints = physics.bind(task.hand.joints)
  joints.qpos[3] = joints.range[3][1] + 0.02
  assert joint_limit_violation(physics, task.hand) == pytest.approx(0.02)
  joints.qpos[3] = np.nan
  assert np.isnan(joint_limit_violation(physics, task.hand))


def test_dlo_does_not_pass_through_what_it_hits_under_random_actions():
  depth, violation = measure_random_actions()
  assert depth < MAX_IMPACT_DEPTH
  assert violation < MAX_LIMIT_VIOLATION


def test_dlo_falling_onto_the_hand_loses_energy_settles_and_does_not_sink():
  energy_rise, depth, speed = measure_fall_onto_hand()
  assert energy_rise < MAX_ENERGY_RISE
  assert depth < MAX_PENETRATION
  assert speed < MAX_REST_SPEED


def test_the_string_does_not_stretch_under_the_heaviest_weight():
  stretch, tension_seen = measure_hanging_stretch()
  assert tension_seen, 'the string never became taut: the test measured no load'
  assert stretch < MAX_STRETCH


def _soft_contacts(physics):
  physics.model.geom_solref[:] = (0.1, 1.0)


def _underdamped_contacts(physics):
  physics.model.geom_solref[:] = (0.004, 0.1)


def _no_joint_limits(physics):
  physics.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)


def _soft_string(physics):
  physics.model.tendon_solref_lim[:] = (0.02, 1.0)


def _fails(measure, configure, index, limit):
  try:
    return not measure(configure=configure)[index] < limit
  except DivergedError:
    return True


@pytest.mark.parametrize('measure, configure, index, limit', [
    (measure_random_actions, _soft_contacts, 0, MAX_IMPACT_DEPTH),
    (measure_random_actions, _no_joint_limits, 1, MAX_LIMIT_VIOLATION),
    (measure_fall_onto_hand, _underdamped_contacts, 0, MAX_ENERGY_RISE),
    (measure_hanging_stretch, _soft_string, 0, MAX_STRETCH),
], ids=['soft_contacts', 'no_joint_limits', 'underdamped_contacts',
        'soft_string'])
def test_softer_physics_fails_the_checks(measure, configure, index, limit):
  # The checks have teeth: settings that break the physics they measure
  # fail them (or diverge, which fails every check).
  assert _fails(measure, configure, index, limit)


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
