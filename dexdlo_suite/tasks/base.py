"""The goal-conditioned DLO task that all five DexDLO tasks share.

A task moves one chosen keypoint X = P_i of the DLO to a goal G (paper Sec.
"Goal-conditioned DLO Manipulation"). A concrete task says only what differs
(`TaskConfig`, `_sample_goal`, optionally `goal_distance` and extra props);
everything else -- observation, action, reward, success and failure -- is
here and is the same for every task (paper Sec. "DexDLO Framework").

Conventions (the paper is silent on these; see README "Definitions"):
- G is fixed for the episode, drawn at reset.
- The DLO starts straight along +y (P_0 on the hand's right-hand side, -y),
  10 cm above the upper palm (`upper_palm_position`), positioned so that
  `TaskConfig.placement_keypoint` sits there; positions are taken with the
  hand at its default base, and the hand's base offset (randomization) then
  moves the hand, not the DLO.
- Action: 20 joint targets. Each target is clipped to its actuator's control
  range, then to within 0.4 rad of the target sent at the previous control
  step (the previous *executed* target; at reset, the initial target).
- "previous action" observation = the target executed at the previous step
  (with its action noise, clipped: what the hand was commanded).

Domain randomization (paper Sec. "Experiment Setup"; the pieces are in
`dexdlo_suite.randomization`): the task counts its own successes, and the
count sets how widely the DLO and the placement vary and how much noise the
observations and actions get. What changes the compiled model (the DLO's
radius, length and mass) is set in `initialize_episode_mjcf`, and
`mjcf_changed` tells the environment (`dexdlo_suite.environment`) to update
the compiled model in place (`update_model_in_place`) or recompile; the rest
(stiffness, friction, placement) is set at run time.
"""

import dataclasses
import logging
import math
from typing import Dict, Optional

from dm_control import composer
from dm_control import mjcf
from dm_control.composer.observation import observable
from dm_env import specs
import mujoco
import numpy as np

from dexdlo_suite import arena as arena_module
from dexdlo_suite import dlo as dlo_module
from dexdlo_suite import environment
from dexdlo_suite import geometry
from dexdlo_suite import props
from dexdlo_suite import randomization
from dexdlo_suite import reshape
from dexdlo_suite import rewards
from dexdlo_suite.hands import shadow_hand

PHYSICS_TIMESTEP = 0.002  # s: 500 Hz hand controller (paper Fig. "Policy training").
CONTROL_TIMESTEP = 0.01  # s: 100 Hz policy (same figure).
EPISODE_STEPS = 1500  # control steps (paper Sec. "Experiment Setup").
MAX_TARGET_CHANGE = 0.4  # rad per control step (paper "Action Space").
# Ours: a joint speed (rad/s) or body speed (m/s) above this is a blow-up,
# two orders of magnitude above anything the hand or the DLO does.
MAX_STATE_SPEED = 1e3
_DIVERGENCE_WARNINGS_NAMES = ('mjWARN_BADQACC', 'mjWARN_BADQVEL',
                              'mjWARN_BADQPOS', 'mjWARN_CONTACTFULL',
                              'mjWARN_CNSTRFULL')
_DIVERGENCE_WARNINGS = np.array([int(getattr(mujoco.mjtWarning, name))
                                 for name in _DIVERGENCE_WARNINGS_NAMES])
_DIVERGENCE_LOGGED = False
# The divergence test's fast path: a squared joint-speed norm below this
# (with margin for the dot product's rounding) means every speed is below
# MAX_STATE_SPEED.
_SAFE_SPEED_SQUARED = 0.999 * MAX_STATE_SPEED**2
DLO_START_HEIGHT = 0.10  # m above the palm (paper "Hand-DLO placement").

# Observation names, in the order of the paper's Table "Observation Space".
OBSERVATION_NAMES = (
    'hand_joint_positions',
    'hand_joint_velocities',
    'dlo_keypoint_positions',
    'fingertip_positions',
    'palm_position',
    'goal_position',
    'dlo_to_palm_vectors',
    'dlo_to_palm_distances',
    'dlo_to_fingertip_distances',
    'keypoint_to_goal_distance',
    'keypoint_to_goal_vector',
    'previous_action',
)

# Ablation switches (paper "Ablation Studies on Reward Function and
# Observations"), task kwargs `reward_ablations` and `observation_ablations`.
REWARD_ABLATIONS = (
    'no_controlled_gating',  # r_reach's positive part without 1_controlled.
    'no_disabled',  # no r_disabled and no disabled-state failure.
)
OBSERVATION_ABLATIONS = (
    'no_palm',  # no palm position, DLO-to-palm vectors and distances (103).
    'no_joint_velocities',  # no hand joint velocities (24).
    'nine_keypoints',  # 9 evenly spaced keypoints instead of 25 (192).
)
_REMOVED_OBSERVATIONS = {
    'no_palm': ('palm_position', 'dlo_to_palm_vectors',
                'dlo_to_palm_distances'),
    'no_joint_velocities': ('hand_joint_velocities',),
    'nine_keypoints': (),
}
NUM_ABLATION_KEYPOINTS = 9  # paper: "only 9 keypoints rather than ... 25".


@dataclasses.dataclass(frozen=True)
class TaskConfig:
  """What one task is (each field's source is in the task's module)."""
  controlled_keypoint: int  # i of X = P_i.
  success_distance: float  # d, m.
  floor_height: float  # m, world z.
  stiffness_type: str  # key of dlo.STIFFNESS.
  placement_keypoint: int  # the keypoint placed 10 cm above the upper palm.
  anchored_end: Optional[str] = None  # see dlo.ANCHORED_ENDS.
  episode_steps: int = EPISODE_STEPS
  # Whether a step counts towards success only in the controlled state
  # (the hand holds the DLO between thumb and index finger).
  success_needs_control: bool = False
  reward_weights: rewards.RewardWeights = rewards.PAPER_WEIGHTS


def configure(config, overrides=None):
  """`config` with `overrides` (field name -> value) replaced; a
  `reward_weights` override may be a dict of the weights it changes.

  Raises:
    ValueError: an override names no field of `TaskConfig` or of
      `rewards.RewardWeights`.
  """
  overrides = dict(overrides or {})
  _check_fields('config_overrides', overrides, TaskConfig)
  weights = overrides.get('reward_weights')
  if isinstance(weights, dict):
    _check_fields('reward_weights', weights, rewards.RewardWeights)
    overrides['reward_weights'] = dataclasses.replace(config.reward_weights,
                                                      **weights)
  return dataclasses.replace(config, **overrides)


def _check_fields(argument, overrides, cls):
  valid = [field.name for field in dataclasses.fields(cls)]
  unknown = sorted(set(overrides) - set(valid))
  if unknown:
    raise ValueError(f'Unknown {argument} {unknown}; valid names are '
                     f'{valid}.')


@dataclasses.dataclass
class StepState:
  """What the last control step measured: the true state, which the reward
  reads (`rewards.step_outcome`), and the observation values, as a robot
  would see them, which the observables return."""
  hand_qpos: np.ndarray
  hand_qvel: np.ndarray
  keypoints: np.ndarray
  fingertips: np.ndarray
  palm: np.ndarray
  distance: float  # ||X - G||, m (bend: the height difference).
  controlled: bool
  disabled: bool
  highest_keypoint: float  # z, m (the floor drop rule).
  nearest_palm: float  # nearest keypoint to the palm, m (the palm rule).
  # Observable name -> value; fresh arrays each step.
  observation: Dict[str, np.ndarray] = dataclasses.field(
      default_factory=dict)


@dataclasses.dataclass(frozen=True)
class _DataViews:
  """Arrays of one MjData that the task reads or writes every step."""
  data: object
  warnings: np.ndarray
  ctrl: np.ndarray
  site_xpos: np.ndarray
  qpos: np.ndarray
  qvel: np.ndarray


class InvalidActionError(ValueError):
  """An action that cannot be passed to the physics."""


class DLOGoalTask(composer.Task):
  """Base class: move keypoint X of a DLO to G with a fixed Shadow Hand."""

  def __init__(self, config, randomize=True, initial_successes=0,
               ranges=None, reward_ablations=(), observation_ablations=(),
               hand=None):
    """Builds the scene.

    Args:
      config: the `TaskConfig` of the concrete task.
      randomize: follow the paper's success-driven randomization and noise
        (`dexdlo_suite.randomization`); False turns all of it off.
      initial_successes: the success count the curriculum starts from (an
        evaluation at the full ranges: 1000).
      ranges: a `randomization.Ranges`; default the paper's tables.
      reward_ablations: names from `REWARD_ABLATIONS`, any combination.
      observation_ablations: names from `OBSERVATION_ABLATIONS`, any
        combination; removed observables are absent from the observation.
      hand: a `hands.base.Hand`; default a new `ShadowHand()`.

    Raises:
      ValueError: an unknown ablation name, a negative success count or a
        range outside physical limits.
    """
    self._config = config
    reward_ablations = _check_names('reward_ablations', reward_ablations,
                                    REWARD_ABLATIONS)
    self._observation_ablations = _check_names(
        'observation_ablations', observation_ablations, OBSERVATION_ABLATIONS)
    self._reach_gating = 'no_controlled_gating' not in reward_ablations
    self._disabled_terms = 'no_disabled' not in reward_ablations
    self._reward_ablations = reward_ablations
    self._randomize = bool(randomize)
    try:
      self._curriculum = randomization.CurriculumState(initial_successes)
    except ValueError as error:
      raise ValueError(f'initial_successes: {error}') from None
    self._ranges = randomization.PAPER_RANGES if ranges is None else ranges
    if not isinstance(self._ranges, randomization.Ranges):
      raise ValueError(f'ranges must be a randomization.Ranges, got '
                       f'{type(ranges).__name__}.')
    self._arena = arena_module.DLOArena(floor_height=config.floor_height)
    self._hand = shadow_hand.ShadowHand() if hand is None else hand
    self._arena.attach(self._hand)
    self._dlo = dlo_module.DLO(
        stiffness=dlo_module.STIFFNESS[config.stiffness_type],
        anchored_end=config.anchored_end)
    self._dlo_parameters = randomization.DLOParameters(
        radius=self._dlo.radius, length=self._dlo.length,
        mass=self._dlo.mass, friction=dlo_module.FRICTION,
        stiffness=dlo_module.STIFFNESS[config.stiffness_type])
    self._range_fraction = 0.0
    self._noise_fraction = 0.0
    self._episode_drawn = False
    self._hand_offset = np.zeros(3)
    keypoints = np.arange(self._dlo.num_segments)
    if 'nine_keypoints' in self._observation_ablations:
      keypoints = np.round(np.linspace(0, self._dlo.num_segments - 1,
                                       NUM_ABLATION_KEYPOINTS)).astype(int)
    self._observed_keypoints = keypoints
    if config.anchored_end is None:
      self._anchor = None
      self._arena.add_free_entity(self._dlo)
    else:
      self._anchor = props.Anchor()
      self._arena.attach(self._anchor)
      self._anchor.attach(self._dlo)
    self._goal_marker = props.GoalMarker(radius=config.success_distance)
    self._arena.attach(self._goal_marker)
    self._build_props()
    self.set_timesteps(control_timestep=CONTROL_TIMESTEP,
                       physics_timestep=PHYSICS_TIMESTEP)
    self._task_observables = self._build_task_observables()
    self._goal = np.zeros(3)
    self._step_state = None
    self._status = rewards.EpisodeStatus()
    self._reshaper = None  # See `keep_compiled_model`.

  # --- What a concrete task may add or override. ---

  def _build_props(self):
    """Adds task-specific props to the arena (default: none)."""

  def _initialize_props(self, physics, random_state):
    """Places task-specific props once the DLO is placed (default: none)."""

  def _sample_goal(self, physics, random_state):
    """Returns G for this episode; called after the DLO and hand are placed."""
    raise NotImplementedError

  def goal_distance(self, keypoint, goal):
    """The distance that r_reach and success use: ||X - G|| by default."""
    # np.linalg.norm of a vector is sqrt(x.dot(x)): the same number.
    difference = keypoint - goal
    return math.sqrt(difference.dot(difference))

  def palm_position(self, physics):
    """The palm site's position now (world frame, m)."""
    return physics.data.site_xpos[self._palm_id].copy()

  def step_keypoints(self, physics):
    """Keypoints P_0 .. P_{n-1} now, (n, 3), world frame, m."""
    return physics.data.site_xpos[self._keypoint_ids]

  # --- Properties. ---

  @property
  def root_entity(self):
    return self._arena

  @property
  def arena(self):
    return self._arena

  @property
  def hand(self):
    return self._hand

  @property
  def dlo(self):
    return self._dlo

  @property
  def anchor(self):
    return self._anchor

  @property
  def goal_marker(self):
    return self._goal_marker

  @property
  def config(self):
    return self._config

  @property
  def observables(self):
    return self._task_observables

  @property
  def goal(self):
    """G of the current episode (world frame, m)."""
    return self._goal.copy()

  @property
  def step_state(self):
    """The `StepState` of the last control step (or of the reset)."""
    return self._step_state

  # --- Curriculum, randomization and ablations. ---

  @property
  def randomize(self):
    return self._randomize

  @property
  def curriculum_state(self):
    """A copy of the curriculum's `randomization.CurriculumState`."""
    return randomization.CurriculumState(self._curriculum.successes)

  @curriculum_state.setter
  def curriculum_state(self, state):
    """Restores the curriculum (takes effect from the next episode)."""
    if not isinstance(state, randomization.CurriculumState):
      raise ValueError(f'curriculum_state must be a '
                       f'randomization.CurriculumState, got {state!r}.')
    self._curriculum = randomization.CurriculumState(state.successes)

  @property
  def successes(self):
    """Episodes of this task that ended in success (plus
    `initial_successes`)."""
    return self._curriculum.successes

  @property
  def range_fraction(self):
    """Fraction of the full ranges the current episode was drawn from."""
    return self._range_fraction

  @property
  def noise_fraction(self):
    """Fraction of the table's noise sigma in the current episode."""
    return self._noise_fraction

  @property
  def ranges(self):
    return self._ranges

  @property
  def dlo_parameters(self):
    """The `randomization.DLOParameters` of the current episode."""
    return self._dlo_parameters

  @property
  def hand_base_offset(self):
    """The hand base's offset from its default in this episode, m."""
    return self._hand_offset.copy()

  @property
  def reward_ablations(self):
    return self._reward_ablations

  @property
  def observation_ablations(self):
    return self._observation_ablations

  @property
  def observation_names(self):
    """The enabled observables, in the paper's table order."""
    return tuple(self._task_observables)

  @property
  def observed_keypoints(self):
    """Indices of the keypoints the observation shows."""
    return tuple(int(i) for i in self._observed_keypoints)

  @property
  def mjcf_changed(self):
    """Whether the DLO's MJCF changed since the physics was compiled."""
    return self._dlo_dimensions() != self._compiled_dimensions

  def _dlo_dimensions(self):
    return (self._dlo.length, self._dlo.radius, self._dlo.mass)

  # --- Compile-time bindings. ---

  def keep_compiled_model(self, physics):
    """Keeps a copy of the model just compiled (~6 ms), which
    `update_model_in_place` needs; the environment calls it right after a
    compile when it may update the model in place."""
    self._reshaper = reshape.Reshaper(physics, self._dlo,
                                      self.root_entity.mjcf_model)

  def update_model_in_place(self, physics):
    """Brings `physics`' model to a fresh compile of the current MJCF after
    the DLO's dimensions changed (`dexdlo_suite.reshape`); the environment
    then runs `after_compile` again. Returns whether it did: False (nothing
    changed) when `physics` is not the one `keep_compiled_model` last saw or
    the DLO's structure is not the compiled one: a recompile is needed."""
    reshaper = self._reshaper
    return (reshaper is not None and reshaper.model is physics.model.ptr
            and reshaper.update())

  def after_compile(self, physics, random_state):
    del random_state
    self._compiled_dimensions = self._dlo_dimensions()
    bind = physics.bind
    self._dlo_geom_ids = np.array(bind(self._dlo.capsules).element_id)
    self._dlo_joint_ids = np.array(bind(self._dlo.joints).element_id)
    self._actuator_ids = np.array(bind(self._hand.actuators).element_id)
    # The actuators' slice of ctrl when they are consecutive (they are: the
    # hand's are the model's only ones), which a write takes faster than the
    # index array; the same elements.
    ids = self._actuator_ids
    self._actuator_index = (
        slice(int(ids[0]), int(ids[-1]) + 1)
        if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[-1] + 1))
        else ids)
    self._ctrl_range = np.array(physics.model.actuator_ctrlrange[
        self._actuator_ids])
    joint_ids = np.array(bind(self._hand.joints).element_id)
    self._hand_qpos_ids = physics.model.jnt_qposadr[joint_ids]
    self._hand_dof_ids = physics.model.jnt_dofadr[joint_ids]
    self._keypoint_ids = np.array(bind(self._dlo.keypoint_sites).element_id)
    self._fingertip_ids = np.array(bind(self._hand.fingertip_sites).element_id)
    self._palm_id = int(bind(self._hand.palm_site).element_id)
    hand = self._hand
    self._thumb_ids = np.array(bind(hand.thumb_chain_sites).element_id)
    self._index_ids = np.array(bind(hand.index_chain_sites).element_id)
    self._thumb_tip_id = int(self._thumb_ids[-1])
    self._wrist_id = int(bind(hand.wrist_site).element_id)
    self._base_id = int(bind(hand.base_site).element_id)
    # The (10, 3) surface points of geometry.contact_states, in its order.
    self._surface_point_ids = np.concatenate(
        [self._thumb_ids, self._index_ids, [self._wrist_id, self._base_id]])
    # Every site `_measure` reads, gathered in one operation per step:
    # keypoints (n), fingertips (f), the palm, the surface points (10).
    n, f = len(self._keypoint_ids), len(self._fingertip_ids)
    self._measured_site_ids = np.concatenate(
        [self._keypoint_ids, self._fingertip_ids, [self._palm_id],
         self._surface_point_ids])
    self._num_keypoints, self._num_fingertips = n, f
    contact_rows = (np.arange(n), np.arange(n + f + 1, n + f + 11))
    # The compiled measurement (geometry.compiled_measure) and its fixed
    # arguments, or else NumPy's contact-state test.
    self._compiled_measure = geometry.compiled_measure()
    self._contact_states = (geometry.contact_state_test(*contact_rows)
                            if self._compiled_measure is None else None)
    self._measure_geometry = (
        self._measure_geometry_numpy if self._compiled_measure is None
        else self._measure_geometry_compiled)
    self._measure_arguments = (
        np.asarray(self._measured_site_ids, np.int64),
        np.array([n, f], np.int64),
        np.asarray(self._observed_keypoints, np.int64),
        np.concatenate(contact_rows).astype(np.int64),
        geometry.DISABLED_SURFACE_HEIGHT)
    k = len(self._observed_keypoints)
    self._measure_out_size = 4 * k + k * f
    self._ctrl_low = self._ctrl_range[:, 0].copy()
    self._ctrl_high = self._ctrl_range[:, 1].copy()
    self._action_spec = specs.BoundedArray(
        shape=(len(self._actuator_ids),), dtype=np.float64,
        minimum=self._ctrl_range[:, 0], maximum=self._ctrl_range[:, 1],
        name='\t'.join(self._hand.actuator_names))
    # Palm position with the hand at its default base and in its initial
    # pose: the reference of every task's DLO placement.
    physics.forward()
    self._nominal_palm = physics.data.site_xpos[self._palm_id].copy()
    self._nominal_knuckle = physics.data.site_xpos[self._index_ids[0]].copy()
    # The observation spec is read before the first episode: give the
    # observables a state of the right shapes.
    self._previous_target = physics.data.ctrl[self._actuator_ids].copy()
    self._step_state = self._measure(physics)

  def action_spec(self, physics):
    del physics
    return self._action_spec

  # --- Episode initialisation. ---

  def _hand_base_offset(self, random_state):
    """Offset of the hand base from its default (the origin), m: each axis
    uniform in the curriculum's share of +-0.04 m."""
    return np.asarray(self._ranges.hand_base_offset.sample(
        random_state, self._range_fraction, size=3), float)

  def _dlo_joint_rotations(self, random_state, num_joints):
    """Initial rotation vectors (rad) of the DLO's ball joints: each
    component uniform in the curriculum's share of +-0.02 rad."""
    return np.asarray(self._ranges.dlo_joint_angle.sample(
        random_state, self._range_fraction, size=(num_joints, 3)), float)

  def _draw_episode(self, random_state):
    """Sets this episode's range and noise fractions from the success
    count, and draws its DLO."""
    successes = self._curriculum.successes
    self._range_fraction = (randomization.range_fraction(successes)
                            if self._randomize else 0.0)
    self._noise_fraction = (randomization.noise_fraction(successes)
                            if self._randomize else 0.0)
    if self._randomize:
      self._dlo_parameters = self._ranges.sample_dlo(
          random_state, self._range_fraction, self._config.stiffness_type)
    self._episode_drawn = True

  def initialize_episode_mjcf(self, random_state):
    self._draw_episode(random_state)
    parameters = self._dlo_parameters
    self._dlo.set_dimensions(length=parameters.length,
                             radius=parameters.radius, mass=parameters.mass)

  def initialize_episode(self, physics, random_state):
    if not self._episode_drawn:
      # An environment that skipped `initialize_episode_mjcf` this episode.
      self._draw_episode(random_state)
      parameters = self._dlo_parameters
      if (parameters.length, parameters.radius,
          parameters.mass) != self._compiled_dimensions:
        raise RuntimeError(
            'This episode draws a new DLO length, radius or mass, which needs '
            'a recompile: use dexdlo_suite.suite.load (or '
            'dexdlo_suite.environment.Environment), which calls '
            'initialize_episode_mjcf and recompiles when the model changed.')
    self._episode_drawn = False
    if self._randomize:
      physics.model.jnt_stiffness[self._dlo_joint_ids] = (
          self._dlo_parameters.stiffness)
      physics.model.geom_friction[self._dlo_geom_ids, 0] = (
          self._dlo_parameters.friction)
    self._hand_offset = np.asarray(self._hand_base_offset(random_state),
                                   float)
    self._place_hand(physics, self._hand_offset)
    self._place_dlo(physics, random_state)
    self._initialize_props(physics, random_state)
    physics.forward()
    self._goal = np.asarray(self._sample_goal(physics, random_state), float)
    self._goal_marker.set_pose(physics, position=self._goal)
    physics.forward()
    self._previous_target = physics.data.ctrl[self._actuator_ids].copy()
    self._warning_bytes = self._warning_numbers(physics).tobytes()
    self._step_state = self._measure(physics, random_state)
    self._status = rewards.EpisodeStatus(
        palm_rule_armed=rewards.palm_rule_armed(
            False, self._step_state.nearest_palm))

  def _place_hand(self, physics, base_offset):
    self._hand.set_pose(physics, position=np.asarray(base_offset, float))
    physics.data.qpos[self._hand_qpos_ids] = 0.0
    physics.data.qvel[self._hand_dof_ids] = 0.0
    # Initial targets: the initial (open, all-zero) pose, inside every range.
    physics.data.ctrl[self._actuator_ids] = np.clip(
        0.0, self._ctrl_range[:, 0], self._ctrl_range[:, 1])

  def upper_palm_position(self):
    """Where the DLO's axis is placed over the hand, before the 10 cm
    lift: "the upper area of the hand palm" (paper "DLO Grabbing"), made
    precise as the palm site moved along the fingers to the index knuckle
    (the FFJ3 joint centre, the palm's upper edge) plus one DLO radius, so
    that the DLO comes to lie against the knuckles, over the web between the
    thumb and the index finger. Taken with the hand at its default base and
    in its initial pose (world frame, m)."""
    along_fingers = self._hand.finger_direction
    to_knuckle = (self._nominal_knuckle - self._nominal_palm).dot(
        along_fingers)
    return self._nominal_palm + (to_knuckle + self._dlo.radius) * along_fingers

  def dlo_start_tip(self):
    """World position of P_0's outer tip when the DLO is placed (straight)."""
    length = self._dlo.segment_length
    reference = self.upper_palm_position() + np.array(
        [0, 0, DLO_START_HEIGHT])
    along = -self._hand.right_side_direction  # P_0 -> P_{n-1}.
    return reference - (self._config.placement_keypoint + 0.5) * length * along

  def _place_dlo(self, physics, random_state):
    along = -self._hand.right_side_direction
    first_tip = self.dlo_start_tip()
    rotations = self._dlo_joint_rotations(random_state,
                                          len(self._dlo.joints))
    quats = np.array([_axis_angle_to_quat(r) for r in rotations])
    physics.bind(self._dlo.joints).qpos = quats.ravel()
    physics.bind(self._dlo.joints).qvel = 0.0
    # The root body's origin: the pinned tip of an anchored DLO, or the
    # joint before the middle segment of a free one (see dlo.DLO).
    root_origin = first_tip + self._dlo.root_offset * along
    root_quat = _quat_x_to(self._dlo.root_direction_sign * along)
    if self._anchor is None:
      self._dlo.set_pose(physics, position=root_origin, quaternion=root_quat)
      self._dlo.set_velocity(physics, velocity=np.zeros(3),
                             angular_velocity=np.zeros(3))
    else:
      self._anchor.set_pose(physics, position=root_origin)
      physics.bind(mjcf_attachment_frame(self._dlo)).quat = root_quat

  # --- Stepping. ---

  def before_step(self, physics, action, random_state):
    target = self._validated_target(action)
    # The warning counters before the step, as bytes: `_divergence` compares
    # them as they are, and decodes them only when they changed.
    self._warning_bytes = self._warning_numbers(physics).tobytes()
    action_noise = randomization.ACTION_NOISE_SIGMA * self._noise_fraction
    if action_noise > 0:
      target = target + random_state.normal(0.0, action_noise,
                                            size=target.shape)
    self._apply_target(physics, target)

  def _validated_target(self, action):
    names = self._hand.actuator_names
    try:
      action = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as error:
      raise InvalidActionError(
          f'The action must be numeric with shape ({len(names)},), got '
          f'{action!r}.') from error
    if action.shape != (len(names),):
      raise InvalidActionError(
          f'The action must have shape ({len(names)},) -- one joint target '
          f'(rad) per actuator {names} -- got shape {action.shape}.')
    # A finite sum of squares means finite elements (NaN and infinity
    # propagate); only an overflow or a bad action takes the full test.
    if not math.isfinite(action.dot(action)) and not np.all(
        np.isfinite(action)):
      bad = [names[i] for i in np.flatnonzero(~np.isfinite(action))]
      raise InvalidActionError(
          f'The action must be finite; NaN or infinite targets for {bad}.')
    return action

  def _apply_target(self, physics, target):
    """Clips a joint target to the control ranges and the 0.4 rad change
    limit, and sends it to the actuators."""
    # ndarray.clip is what np.clip calls, without its dispatch.
    previous = self._previous_target
    target = target.clip(self._ctrl_low, self._ctrl_high).clip(
        previous - MAX_TARGET_CHANGE, previous + MAX_TARGET_CHANGE)
    self._data_views(physics).ctrl[self._actuator_index] = target
    self._previous_target = target

  def after_step(self, physics, random_state):
    previous, status = self._step_state, self._status
    divergence = self._divergence(physics)
    if divergence:
      _log_divergence(divergence)
      self._status = rewards.diverged_outcome(status, divergence)
      return
    self._step_state = self._measure(physics, random_state)
    self._status = rewards.step_outcome(
        previous, self._step_state, status, self._config,
        gated=self._reach_gating, disabled_terms=self._disabled_terms)
    if self._status.success and not status.success:
      self._curriculum.successes += 1

  def _warning_numbers(self, physics):
    """physics.data.warning.number (see `_data_views`)."""
    return self._data_views(physics).warnings

  def _data_views(self, physics):
    """The arrays of physics.data that every step reads, looked up once
    per MjData (a recompile or a new data replaces them)."""
    data = physics.data
    views = getattr(self, '_views', None)
    if views is None or views.data is not data:
      views = self._views = _DataViews(
          data=data, warnings=data.warning.number, ctrl=data.ctrl,
          site_xpos=data.site_xpos, qpos=data.qpos, qvel=data.qvel)
    return views

  def _divergence(self, physics):
    """Why the physics of this step cannot be trusted, or None.

    MuJoCo answers a bad acceleration, velocity or position by resetting the
    state (and raising a warning); a full contact or constraint buffer
    drops contacts. Any of those warnings during the step, or a non-finite
    or huge state, ends the episode.
    """
    views = self._data_views(physics)
    numbers = views.warnings
    if numbers.tobytes() != self._warning_bytes:
      counts = numbers[_DIVERGENCE_WARNINGS]
      before = np.frombuffer(self._warning_bytes,
                             dtype=numbers.dtype)[_DIVERGENCE_WARNINGS]
      new = np.flatnonzero(counts > before)
      if new.size:
        return 'MuJoCo warning ' + ', '.join(
            _DIVERGENCE_WARNINGS_NAMES[i] for i in new)
    qpos, qvel = views.qpos, views.qvel
    # Fast path: a finite sum of squares means every element is finite (a
    # NaN or an infinity propagates), and one below _SAFE_SPEED_SQUARED
    # every speed below MAX_STATE_SPEED; anything else takes the full test.
    if (math.isfinite(qpos.dot(qpos))
        and qvel.dot(qvel) <= _SAFE_SPEED_SQUARED):
      return None
    speed = np.max(np.abs(qvel), initial=0.0)
    if np.isfinite(qpos.sum()) and speed <= MAX_STATE_SPEED:
      return None
    if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
      return 'non-finite state'
    if speed > MAX_STATE_SPEED:
      return f'speed above {MAX_STATE_SPEED:g}'
    return None

  def _measure(self, physics, random_state=None):
    """The `StepState` of now, every observable's value included (fresh
    arrays each step, which the observables return and composer copies).

    The state (reward, success, failure) is the true one. The observation
    is what a robot would see: when the episode has noise, the raw
    measurements of the paper's noise table get their Gaussian noise
    (`_noisy_measurements`, drawn from `random_state`), and every
    observation derived from keypoints and fingertips is computed from
    those noisy values (`_observations`)."""
    views = self._data_views(physics)
    n, f = self._num_keypoints, self._num_fingertips
    (sites, controlled, disabled, palm_vectors, palm_distances,
     fingertip_distances, highest_keypoint,
     nearest_palm) = self._measure_geometry(views.site_xpos)
    keypoints = sites[:n]
    controlled_keypoint = keypoints[self._config.controlled_keypoint]
    state = StepState(
        hand_qpos=views.qpos.take(self._hand_qpos_ids),
        hand_qvel=views.qvel.take(self._hand_dof_ids),
        keypoints=keypoints,
        fingertips=sites[n:n + f],
        palm=sites[n + f],
        distance=self.goal_distance(controlled_keypoint, self._goal),
        controlled=controlled,
        disabled=disabled,
        highest_keypoint=highest_keypoint,
        nearest_palm=nearest_palm)
    noisy = self._noisy_measurements(state, random_state)
    if noisy is None:  # The derived values `_measure_geometry` computed.
      measured = (state.hand_qpos, state.hand_qvel, keypoints,
                  state.fingertips)
      derived = (palm_vectors, palm_distances, fingertip_distances)
    else:
      measured = noisy
      derived = geometry.hand_keypoint_observations(
          noisy[2][self._observed_slice], noisy[3], state.palm)
    state.observation = self._observations(state, *measured, *derived)
    return state

  def _noisy_measurements(self, state, random_state):
    """(joint positions, joint velocities, keypoints, fingertips) with the
    episode's Gaussian noise (paper Table "Std of Gaussian Noise", scaled by
    `noise_fraction`), drawn in that order from `random_state`; None when
    the episode has no noise (nothing is drawn then)."""
    scale = self._noise_fraction
    if scale == 0.0 or random_state is None:
      return None
    sigma = randomization.OBSERVATION_NOISE_SIGMA
    noisy = lambda value, name: value + random_state.normal(
        0.0, sigma[name] * scale, size=value.shape)
    return (noisy(state.hand_qpos, 'hand_joint_positions'),
            noisy(state.hand_qvel, 'hand_joint_velocities'),
            noisy(state.keypoints, 'dlo_keypoint_positions'),
            noisy(state.fingertips, 'fingertip_positions'))

  def _observations(self, state, hand_qpos, hand_qvel, keypoints,
                    fingertips, palm_vectors, palm_distances,
                    fingertip_distances):
    """The observation values from measured joint positions and
    velocities, keypoints (n, 3) and fingertips (5, 3), and the DLO-to-hand
    observations derived from them (`geometry.hand_keypoint_observations`
    of the observed keypoints); X's distance and vector to G are computed
    from `keypoints` too. The palm and G are exact (the paper gives them no
    noise)."""
    measured_x = keypoints[self._config.controlled_keypoint]
    return {
        'hand_joint_positions': hand_qpos,
        'hand_joint_velocities': hand_qvel,
        'dlo_keypoint_positions': keypoints[self._observed_slice].ravel(),
        'fingertip_positions': fingertips.ravel(),
        'palm_position': state.palm,
        'dlo_to_palm_vectors': palm_vectors,
        'dlo_to_palm_distances': palm_distances,
        'dlo_to_fingertip_distances': fingertip_distances,
        'keypoint_to_goal_distance': np.array(
            [self.goal_distance(measured_x, self._goal)]),
        'keypoint_to_goal_vector': self._goal - measured_x,
    }

  def _measure_geometry_compiled(self, site_xpos):
    """`_measure_geometry_numpy`'s results, the same numbers, in one call
    to the compiled code (`geometry.compiled_measure`; tests/test_fast_step.py
    compares whole episodes)."""
    ids, layout, observed_rows, rows, height = self._measure_arguments
    sites = np.empty((len(ids), 3))
    out = np.empty(self._measure_out_size)
    (controlled, disabled, highest_keypoint,
     nearest_palm) = self._compiled_measure(
         site_xpos, ids, sites, layout, observed_rows, rows, height, out)
    k = len(observed_rows)
    return (sites, controlled, disabled, out[:3 * k], out[3 * k:4 * k],
            out[4 * k:], highest_keypoint, nearest_palm)

  def _measure_geometry_numpy(self, site_xpos):
    """Gathers every measured site (`_measured_site_ids`, one gather) and
    returns them with the contact states, the palm-to-keypoint vectors and
    distances and the fingertip-keypoint distances (keypoint-major) of the
    observed keypoints, and the two numbers of the drop rules (the highest
    keypoint's z and the nearest keypoint's distance to the palm).

    The arithmetic is elementwise, or reduces the same axes of arrays of the
    same layout, as in the plain formulas, so the values are the same, bit
    for bit."""
    n, f = self._num_keypoints, self._num_fingertips
    # `take` gathers what fancy indexing does, with less dispatch (2-3 us
    # less each, right after the physics).
    sites = site_xpos.take(self._measured_site_ids, axis=0)
    controlled, disabled = self._contact_states(sites)
    keypoints = sites[:n]
    palm = sites[n + f]
    palm_vectors, palm_distances, fingertip_distances = (
        geometry.hand_keypoint_observations(
            keypoints[self._observed_slice], sites[n:n + f], palm))
    # np.maximum.reduce is what ndarray.max calls (and so on), without the
    # Python wrapper.
    highest_keypoint = np.maximum.reduce(keypoints[:, 2])
    if self._observes_every_keypoint:
      nearest_palm = np.minimum.reduce(palm_distances)
    else:
      to_palm = keypoints - palm
      nearest_palm = np.minimum.reduce(np.sqrt(
          np.add.reduce(to_palm * to_palm, axis=-1)))
    return (sites, controlled, disabled, palm_vectors, palm_distances,
            fingertip_distances, highest_keypoint, nearest_palm)

  def get_reward(self, physics):
    del physics
    return self._status.reward

  def should_terminate_episode(self, physics):
    del physics
    status = self._status
    return (status.success or status.failure
            or status.steps >= self._config.episode_steps)

  def get_discount(self, physics):
    del physics
    return 0.0 if (self._status.success or self._status.failure) else 1.0

  # --- Episode status (for info dicts, rendering and tests). ---

  @property
  def status(self):
    """The episode's `rewards.EpisodeStatus` after the last step."""
    return self._status

  @property
  def success(self):
    return self._status.success

  @property
  def failure(self):
    return self._status.failure

  @property
  def failure_reason(self):
    """Why the episode failed: 'dropped', 'disabled_too_long',
    'physics_divergence', or None."""
    return self._status.failure_reason

  @property
  def divergence_cause(self):
    """For a 'physics_divergence' failure, what was detected."""
    return self._status.divergence_cause

  @property
  def step_count(self):
    return self._status.steps

  @property
  def reward_terms(self):
    """The four reward terms of the last step."""
    return dict(self._status.reward_terms)

  # --- Observables (paper Table "Observation Space"). ---

  def _build_task_observables(self):
    """The paper's observables less the ablated ones. Keypoint-dependent
    observables show `observed_keypoints` only; the reward and the success
    test always use every keypoint and the true state. The values, noise
    included, are computed by `_measure`."""
    self._observes_every_keypoint = (
        len(self._observed_keypoints) == self._dlo.num_segments)
    self._observed_slice = (slice(None) if self._observes_every_keypoint
                            else self._observed_keypoints)

    def measured(name):
      # The value `_measure` computed at the last control step. Composer
      # copies what an observable returns, so observations never share
      # memory with the task's state or with each other.
      return lambda physics: self._step_state.observation[name]

    callables = {name: measured(name) for name in OBSERVATION_NAMES}
    callables['goal_position'] = lambda physics: self._goal.copy()
    callables['previous_action'] = (
        lambda physics: self._previous_target.copy())
    removed = {name for ablation in self._observation_ablations
               for name in _REMOVED_OBSERVATIONS[ablation]}
    observables = {}
    for name in OBSERVATION_NAMES:
      if name in removed:
        continue
      obs = observable.Generic(callables[name])
      obs.enabled = True
      # Every value above is a new array (or a view of one that `_measure`
      # made this step): the environment's observation buffers keep it
      # uncopied (environment.FRESH_ARRAY).
      setattr(obs, environment.FRESH_ARRAY, True)
      observables[name] = obs
    return observables


def _log_divergence(cause):
  """Logs, once per process, that a diverged episode ends as a failure."""
  global _DIVERGENCE_LOGGED
  if not _DIVERGENCE_LOGGED:
    logging.warning('Physics diverged (%s): the episode ends as a failure '
                    "(failure_reason 'physics_divergence'); the next reset "
                    'starts a healthy episode. Logged once per process.',
                    cause)
    _DIVERGENCE_LOGGED = True


def _check_names(argument, names, valid):
  """The ablation names in `valid`'s order, or a ValueError."""
  if isinstance(names, str):
    names = (names,)
  names = tuple(names)
  unknown = [name for name in names if name not in valid]
  if unknown:
    raise ValueError(f'Unknown {argument} {unknown}; valid names are '
                     f'{list(valid)} (any combination).')
  return tuple(name for name in valid if name in names)


def mjcf_attachment_frame(entity):
  return mjcf.get_attachment_frame(entity.mjcf_model)


def _axis_angle_to_quat(rotation_vector):
  angle = np.linalg.norm(rotation_vector)
  if angle < 1e-12:
    return np.array([1.0, 0.0, 0.0, 0.0])
  axis = rotation_vector / angle
  return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def _quat_x_to(direction):
  """Quaternion of the rotation about z that maps +x onto `direction`."""
  yaw = np.arctan2(direction[1], direction[0])
  return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
