"""Every number the paper states, and every number of ours that the docs
state, pinned by its literal with the paper's section beside it: none can
change without a test failing.

Most are also measured as behaviour elsewhere (the episode limits, the 0.4
rad limit, the reward weights, the thresholds); this table is where a
number that only a constant holds is caught, and the few measured here are
the ones no other test measures against the literal.
"""

import dataclasses

from dm_control import mjcf
import mujoco
import numpy as np
import pytest

from agents import configs
from agents import ppo
from dexdlo_suite import dlo
from dexdlo_suite import geometry
from dexdlo_suite import gym_env
from dexdlo_suite import props
from dexdlo_suite import randomization
from dexdlo_suite import rewards
from dexdlo_suite import suite
from dexdlo_suite.tasks import actions
from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import bend
from dexdlo_suite.tasks import config
from dexdlo_suite.tasks import divergence
from dexdlo_suite.tasks import end_tip_control
from dexdlo_suite.tasks import grab
from dexdlo_suite.tasks import observations
from dexdlo_suite.tasks import placement
from dexdlo_suite.tasks import pull

# (value, literal, where the paper states it; "ours" where it does not).
PINS = {
    # Sec. "Goal-conditioned DLO Manipulation".
    'n': (dlo.NUM_KEYPOINTS, 25, 'paper: "we set n=25"'),
    'grab_right X': (grab.RIGHT_KEYPOINT, 2, 'paper "DLO Grabbing": P_2'),
    'grab_left X': (grab.LEFT_KEYPOINT, 22, 'paper "DLO Grabbing": P_22'),
    'grab d': (grab.SUCCESS_DISTANCE, 0.08, 'paper "DLO Grabbing"'),
    'pull X': (pull.CONTROLLED_KEYPOINT, 4, 'paper "DLO Pulling": P_4'),
    'pull d': (pull.SUCCESS_DISTANCE, 0.08, 'paper "DLO Pulling"'),
    'max weight': (props.MAX_WEIGHT_MASS, 0.4, 'paper "DLO Pulling": 0.4kg'),
    'end_tip X': (end_tip_control.CONTROLLED_KEYPOINT, 0,
                  'paper "DLO End-tip position control": P_0'),
    'end_tip d': (end_tip_control.SUCCESS_DISTANCE, 0.05,
                  'paper "DLO End-tip position control"'),
    'goal ball radius': (end_tip_control.GOAL_BALL_RADIUS, 0.1,
                         'paper "DLO End-tip position control": 0.1m'),
    'end_tip hand keypoint': (end_tip_control.HAND_KEYPOINT, 7,
                              'paper: "10cm beneath P_7"'),
    'bend X': (bend.CONTROLLED_KEYPOINT, 11, 'paper "DLO Bending": P_11'),
    'bend d': (bend.SUCCESS_DISTANCE, 0.05, 'paper "DLO Bending"'),
    'bend goal depth': (bend.GOAL_DEPTH_RANGE, (0.1, 0.4),
                        'paper "DLO Bending": 0.1m to 0.4m beneath X'),
    'bend hand keypoint': (bend.HAND_KEYPOINT, 20,
                           'paper: "10cm beneath ... P_20"'),
    # Sec. "DexDLO Framework".
    'control timestep': (base.CONTROL_TIMESTEP, 0.01,
                         'paper Fig. "Policy training": 100Hz'),
    'physics timestep': (base.PHYSICS_TIMESTEP, 0.002,
                         'paper Fig. "Policy training": 500Hz'),
    'network': (ppo.NET_ARCH, (1024, 512, 128),
                'paper: "1024-512-128 nodes ... ReLU"'),
    'frame stack': (gym_env.FRAME_STACK, 4, 'paper: "a four-frame stack"'),
    'target change limit': (actions.MAX_TARGET_CHANGE, 0.4,
                            'paper "Action Space": 0.4 rad per timestep'),
    'lambda_1': (rewards.PAPER_WEIGHTS.reach, 100.0, 'paper: lambda_1 = 100'),
    'lambda_2': (rewards.PAPER_WEIGHTS.disabled, -1.0,
                 'paper: lambda_2 = -1'),
    'lambda_3': (rewards.PAPER_WEIGHTS.success, 100.0,
                 'paper: lambda_3 = 100'),
    'lambda_4': (rewards.PAPER_WEIGHTS.failure, -100.0,
                 'paper: lambda_4 = -100'),
    'success dwell': (rewards.SUCCESS_DWELL_STEPS, 5,
                      'paper "Success reward": more than 5 timesteps'),
    'disabled limit': (rewards.DISABLED_LIMIT_STEPS, 50,
                       'paper "Failure reward": over 50 timesteps'),
    'drop palm distance': (rewards.DROP_PALM_DISTANCE, 0.10,
                           'paper "Failure reward": 10cm'),
    'drop floor clearance': (rewards.DROP_FLOOR_CLEARANCE, 0.05,
                             'paper "Failure reward": 5cm'),
    'ablation keypoints': (observations.NUM_ABLATION_KEYPOINTS, 9,
                           'paper "Observation redundancy": 9 keypoints'),
    # Sec. "Experiment Setup".
    'episode steps': (config.EPISODE_STEPS, 1500,
                      'paper "Experiment Setup": 1500 steps'),
    'pull episode steps': (pull.EPISODE_STEPS, 3000,
                           'paper "Experiment Setup": 3000 steps'),
    'training steps': (configs.TOTAL_STEPS, 1_000_000,
                       'paper "Experiment Setup": 1e6 steps'),
    'evaluation interval': (configs.EVAL_EVERY, 10_000,
                            'paper "Experiment Setup": every 1e4 steps'),
    'radius': (dlo.RADIUS, 0.020, 'paper Table "DLO parameter": 20 mm'),
    'length': (dlo.LENGTH, 1.45, 'paper Table "DLO parameter": 1.45 m'),
    'mass': (dlo.MASS, 0.250, 'paper Table "DLO parameter": 250 g'),
    'friction': (dlo.FRICTION, 0.5, 'paper Table "DLO parameter": 0.5'),
    'stiffness': (dlo.STIFFNESS, {'soft': 0.020, 'medium': 0.2, 'stiff': 2.0},
                  'paper Table "DLO parameter", Nm/rad'),
    'hand base range': (randomization.PAPER_RANGES.hand_base_offset,
                        randomization.Range(0.0, 0.04),
                        'paper Table "Hand-DLO Placement": 0 +- 0.04 m'),
    'initial angle range': (randomization.PAPER_RANGES.dlo_joint_angle,
                            randomization.Range(0.0, 0.02),
                            'paper Table "Hand-DLO Placement": 0 +- 0.02'),
    'randomization start': (randomization.RANDOMIZATION_START, 10,
                            'paper: "after 10 successes"'),
    'full range': (randomization.FULL_RANGE_SUCCESSES, 100,
                   'paper: "the full range ... at 100 successes"'),
    'noise start': (randomization.NOISE_START_FRACTION, 0.01,
                    'paper "Noisy observation": from 1%'),
    'noise ramp': (randomization.NOISE_RAMP_SUCCESSES, 100,
                   'paper "Noisy observation": after another 100'),
    'weight start': (randomization.WEIGHT_START_MASS, 0.01,
                     'paper "Hand-DLO placement": 0.01kg'),
    'weight step': (randomization.WEIGHT_MASS_STEP, 0.01,
                    'paper "Hand-DLO placement": add 0.01kg'),
    'observation noise': (randomization.OBSERVATION_NOISE_SIGMA,
                          {'hand_joint_positions': 0.02,
                           'hand_joint_velocities': 0.02,
                           'dlo_keypoint_positions': 0.010,
                           'fingertip_positions': 0.003},
                          'paper Table "Std of Gaussian Noise"'),
    'action noise': (randomization.ACTION_NOISE_SIGMA, 0.1,
                     'paper Table "Std of Gaussian Noise": 0.1 rad'),
    'DLO start height': (placement.DLO_START_HEIGHT, 0.10,
                         'paper "Hand-DLO placement": 10cm above the palm'),
    'grab floor': (grab.FLOOR_HEIGHT, -0.12, 'paper: -0.12m in grabbing'),
    'end_tip floor': (end_tip_control.FLOOR_HEIGHT, -0.12,
                      'paper: -0.12m in end-tip position control'),
    'pull floor': (pull.FLOOR_HEIGHT, -0.6, 'paper: -0.6m in pulling'),
    'bend floor': (bend.FLOOR_HEIGHT, -0.6, 'paper: -0.6m in bending'),
    # Ours, stated in the docs.
    'pulley offset': (pull.PULLEY_OFFSET, 0.15, 'ours (pull.py)'),
    'hang depth': (pull.HANG_DEPTH, 0.50, 'ours (pull.py)'),
    'curtain height': (geometry.DISABLED_SURFACE_HEIGHT, 0.15,
                       'ours (geometry.py)'),
    'divergence speed': (divergence.MAX_STATE_SPEED, 1e3,
                         'ours (divergence.py)'),
    # The readings where the paper is open (docs/tasks.md), and the
    # Menagerie hand's contact class the 'hand' reading copies.
    'readings': ((geometry.DISABLED_SURFACES, dlo.CAPSULE_LAYOUTS,
                  dlo.CONTACT_SETTINGS, actions.TARGET_LIMITS,
                  actions.ACTIONS),
                 (('plane', 'vertical'), ('tip_to_tip', 'overlapping'),
                  ('mujoco_default', 'hand'),
                  ('previous_target', 'joint_angle'),
                  ('target', 'target_change')),
                 'ours (docs/tasks.md "Readings"); the first is the default'),
    'hand solref': (dlo.HAND_SOLREF, (0.005, 1.0),
                    'Menagerie right_hand.xml class "plastic"'),
    'hand solimp': (dlo.HAND_SOLIMP, (0.5, 0.99, 0.0001),
                    'Menagerie right_hand.xml class "plastic"'),
}


@pytest.mark.parametrize('name', sorted(PINS))
def test_the_number_is_the_papers(name):
  value, literal, where = PINS[name]
  assert value == literal, f'{name}: {value!r}, but {where} says {literal!r}'


def test_the_environment_steps_at_the_papers_rates():
  # Paper Fig. "Policy training": the policy at 100 Hz, the hand's
  # controller at 500 Hz.
  env = suite.load('dexdlo', 'grab_right')
  assert env.control_timestep() == pytest.approx(0.01)
  assert env.physics.timestep() == pytest.approx(0.002)


def _top_beneath(physics, point):
  """z of the highest surface beneath `point` (a ray cast down onto it)."""
  start = np.asarray(point, float) + [0.0, 0.0, 1.0]
  distance = mujoco.mj_ray(physics.model.ptr, physics.data.ptr, start,
                           np.array([0.0, 0.0, -1.0]), None, 1, -1,
                           np.array([-1], np.int32))
  return start[2] - distance


def test_a_dlo_lying_on_the_forearm_crosses_the_curtain():
  """The curtain's height (geometry.DISABLED_SURFACE_HEIGHT, ours: 0.15 m
  above the forearm's axis) is chosen so that a DLO lying on the forearm
  always crosses it: the forearm's top plus the DLO's radius is below the
  curtain's top all along it. Held across the forearm, resting on it, the
  DLO is disabled; held 1 cm above the curtain's top, it is not."""
  env = suite.load('dexdlo', 'grab_right',
                   environment_kwargs={'random_state': 0})
  env.reset()
  physics, task = env.physics, env.task
  wrist = physics.bind(task.hand.wrist_site).xpos.copy()
  hand_base = physics.bind(task.hand.base_site).xpos.copy()
  radius = task.dlo.radius
  root = physics.bind(mjcf.get_frame_freejoint(task.dlo.mjcf_model))
  root.qpos[2] += 2.0  # The DLO out of the rays' way.
  physics.forward()
  curtain_top = 0.15
  for fraction in np.linspace(0.1, 0.9, 5):
    axis = hand_base + fraction * (wrist - hand_base)
    assert _top_beneath(physics, axis) + radius < axis[2] + curtain_top
  middle = hand_base + 0.5 * (wrist - hand_base)
  resting = _top_beneath(physics, middle) + radius
  for height, disabled in ((resting, True),
                           (middle[2] + curtain_top + radius + 0.01, False)):
    env.reset()
    root = physics.bind(mjcf.get_frame_freejoint(task.dlo.mjcf_model))
    # The straight DLO moved (not turned) so that its middle keypoint is
    # at `height` above the forearm's middle.
    middle_keypoint = task.step_state.keypoints[task.dlo.root_index]
    root.qpos[:3] += np.array([middle[0], middle[1], height]) - middle_keypoint
    root.qvel = 0
    env.step(np.zeros(20))
    assert task.step_state.disabled == disabled, (height, disabled)


def test_each_readings_default_is_its_first_choice():
  """The tasks are built with the readings every committed run and shipped
  policy was made with: the first of each field's choices."""
  defaults_of = {field.name: field.default
                 for field in dataclasses.fields(config.TaskConfig)}
  assert {name: defaults_of[name] for name in config.CHOICES} == {
      name: choices[0] for name, choices in config.CHOICES.items()}
  assert set(config.CHOICES) == {'disabled_surface', 'dlo_capsules',
                                 'dlo_contact', 'target_limit', 'action'}
