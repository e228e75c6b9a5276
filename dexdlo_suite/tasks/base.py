"""The goal-conditioned DLO task that all five DexDLO tasks share.

A task moves one chosen keypoint X = P_i of the DLO to a goal G (paper Sec.
"Goal-conditioned DLO Manipulation"). A concrete task says only what differs
(`config.TaskConfig`, `_sample_goal`, optionally `goal_distance` and extra
props); everything else -- observation, action, reward, success and failure
-- is here and is the same for every task (paper Sec. "DexDLO Framework").
The pieces: `config` (the numbers), `placement` (where the DLO starts),
`measurement` (what a step measures), `observations`, `rewards` (the pure
step outcome), `divergence` and `dexdlo_suite.randomization`.

Conventions (the paper is silent on these; see README "Definitions"):
- G is fixed for the episode, drawn at reset.
- Action: 20 joint targets (`actions`).
- "previous action" observation = the target executed at the previous step
  (with its action noise, clipped: what the hand was commanded).

Domain randomization: the task counts its own successes, and the count sets
how widely the DLO and the placement vary and how much noise the
observations and actions get. What changes the compiled model (the DLO's
radius, length and mass) is set in the MJCF: by `initialize_episode_mjcf`
when composer compiles before the episode, and otherwise by
`initialize_episode`, which then updates the compiled model in place to what a
compile would give (`dexdlo_suite.reshape`). The rest (stiffness, friction,
placement) is set at run time.
"""

from dm_control import composer
import numpy as np

from dexdlo_suite import arena as arena_module
from dexdlo_suite import dlo as dlo_module
from dexdlo_suite import props
from dexdlo_suite import randomization
from dexdlo_suite import reshape
from dexdlo_suite import rewards
from dexdlo_suite.hands import shadow_hand
from dexdlo_suite.tasks import actions
from dexdlo_suite.tasks import config as config_module
from dexdlo_suite.tasks import divergence
from dexdlo_suite.tasks import measurement
from dexdlo_suite.tasks import observations
from dexdlo_suite.tasks import placement

PHYSICS_TIMESTEP = 0.002  # s: 500 Hz hand controller (paper Fig. "Policy training").
CONTROL_TIMESTEP = 0.01  # s: 100 Hz policy (same figure).


class DLOGoalTask(composer.Task):
  """Base class: move keypoint X of a DLO to G with a fixed Shadow Hand."""

  def __init__(self, config, randomize=True, initial_successes=0,
               ranges=None, reward_ablations=(), observation_ablations=(),
               hand=None):
    """Builds the scene.

    Args:
      config: the `config.TaskConfig` of the concrete task.
      randomize: follow the paper's success-driven randomization and noise
        (`dexdlo_suite.randomization`); False turns all of it off.
      initial_successes: the success count the curriculum starts from (an
        evaluation at the full ranges: 1000).
      ranges: a `randomization.Ranges`; default the paper's tables.
      reward_ablations: names from `rewards.REWARD_ABLATIONS`, any
        combination.
      observation_ablations: names from
        `observations.OBSERVATION_ABLATIONS`, any
        combination; removed observables are absent from the observation.
      hand: a `hands.base.Hand`; default a new `ShadowHand()`.

    Raises:
      ValueError: an unknown ablation name, a negative success count or a
        range outside physical limits.
    """
    self._config = config_module.check(config)
    reward_ablations = config_module.ablation_names(
        'reward_ablations', reward_ablations, rewards.REWARD_ABLATIONS)
    self._observation_ablations = config_module.ablation_names(
        'observation_ablations', observation_ablations,
        observations.OBSERVATION_ABLATIONS)
    self._reach_gating = 'no_controlled_gating' not in reward_ablations
    self._disabled_terms = 'no_disabled' not in reward_ablations
    self._reward_ablations = reward_ablations
    self._arena = arena_module.DLOArena(floor_height=config.floor_height)
    self._hand = shadow_hand.ShadowHand() if hand is None else hand
    self._arena.attach(self._hand)
    self._observed_keypoints = observations.observed_keypoints(
        dlo_module.NUM_KEYPOINTS, self._observation_ablations)
    self._dlo = dlo_module.DLO(
        stiffness=dlo_module.STIFFNESS[config.stiffness_type],
        anchored_end=config.anchored_end, capsules=config.dlo_capsules,
        contact=config.dlo_contact,
        observed_keypoints=self._observed_keypoints)
    self._randomizer = randomization.Randomizer(
        config.stiffness_type, randomization.DLOParameters(
            radius=self._dlo.radius, length=self._dlo.length,
            mass=self._dlo.mass, friction=dlo_module.FRICTION,
            stiffness=dlo_module.STIFFNESS[config.stiffness_type]),
        randomize, initial_successes, ranges)
    self._hand_offset = np.zeros(3)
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
    self._task_observables = observations.build(
        self, self._observation_ablations)
    self._goal = np.zeros(3)
    self._step_state = None
    self._status = rewards.EpisodeStatus()
    self._views = None  # See `_data_views`.

  # --- What a concrete task may add or override. ---

  def _build_props(self):
    """Adds task-specific props to the arena (default: none)."""

  def _initialize_props(self, physics, random_state):
    """Places task-specific props once the DLO is placed (default: none)."""

  def _hand_base_offset(self, random_state):
    """The hand base's offset from its default this episode, m (default:
    the randomization's draw)."""
    return self._randomizer.hand_base_offset(random_state)

  def _sample_goal(self, physics, random_state):
    """Returns G for this episode; called after the DLO and hand are placed."""
    raise NotImplementedError

  def goal_distance(self, keypoint, goal):
    """The distance that r_reach and success use: ||X - G|| by default."""
    return measurement.euclidean_distance(keypoint, goal)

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
  def task_observables(self):
    return self._task_observables

  @property
  def goal(self):
    """G of the current episode (world frame, m)."""
    return self._goal.copy()

  @property
  def step_state(self):
    """The `measurement.StepState` of the last control step (or of the
    reset)."""
    return self._step_state

  @property
  def previous_action(self):
    """The joint targets executed at the last control step (rad)."""
    return self._previous_target.copy()

  # --- Curriculum, randomization and ablations. ---

  @property
  def randomize(self):
    return self._randomizer.randomize

  @property
  def curriculum_state(self):
    """A copy of the curriculum's `randomization.CurriculumState`."""
    return randomization.CurriculumState(self.successes)

  @curriculum_state.setter
  def curriculum_state(self, state):
    """Restores the curriculum (takes effect from the next episode)."""
    if not isinstance(state, randomization.CurriculumState):
      raise ValueError(f'curriculum_state must be a '
                       f'randomization.CurriculumState, got {state!r}.')
    self._randomizer.curriculum = randomization.CurriculumState(
        state.successes)

  @property
  def successes(self):
    """Episodes of this task that ended in success (plus
    `initial_successes`)."""
    return self._randomizer.curriculum.successes

  @property
  def range_fraction(self):
    """Fraction of the full ranges the current episode was drawn from."""
    return self._randomizer.range_fraction

  @property
  def noise_fraction(self):
    """Fraction of the table's noise sigma in the current episode."""
    return self._randomizer.noise_fraction

  @property
  def ranges(self):
    return self._randomizer.ranges

  @property
  def dlo_parameters(self):
    """The `randomization.DLOParameters` of the current episode."""
    return self._randomizer.dlo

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
    """The enabled observations' keys in the observation dict, in the
    paper's table order (`observations.observation_key`): what the policy
    sees, in this order."""
    return tuple(observations.observation_key(self, name) for name in
                 observations.enabled_names(self._observation_ablations))

  @property
  def observed_keypoints(self):
    """Indices of the keypoints the observation shows."""
    return tuple(int(i) for i in self._observed_keypoints)

  def _dlo_dimensions(self):
    return (self._dlo.length, self._dlo.radius, self._dlo.mass)

  # --- Compile-time bindings. ---

  def after_compile(self, physics, random_state):
    del random_state
    # The model as compiled, which an episode without a compile updates in
    # place when it draws new DLO dimensions.
    self._compiled = reshape.CompiledModel(
        physics, self._dlo, self.root_entity.mjcf_model, self._dlo_dimensions())
    bind = physics.bind
    self._dlo_geom_ids = np.array(bind(self._dlo.capsules).element_id)
    self._dlo_joint_ids = np.array(bind(self._dlo.joints).element_id)
    self._actuators = actions.Actuators(physics, self._hand,
                                        self._config.target_limit,
                                        self._config.action)
    self._measurement = measurement.Measurement(
        physics, self._hand, self._dlo, self._config.controlled_keypoint,
        self._observed_keypoints, self._config.disabled_surface)
    self._keypoint_ids = self._measurement.keypoint_ids
    self._palm_id = self._measurement.palm_id
    # Palm and knuckle with the hand at its default base and in its initial
    # pose: with the episode's base offset added, the reference of every
    # task's DLO placement (`upper_palm_position`).
    physics.forward()
    self._nominal_palm = physics.data.site_xpos[self._palm_id].copy()
    self._nominal_knuckle = physics.data.site_xpos[
        self._measurement.index_ids[0]].copy()
    # The observation spec is read before the first episode: give the
    # observables a state of the right shapes.
    self._previous_target = physics.data.ctrl[self._actuators.ids].copy()
    self._step_state = self._measure(physics)

  def action_spec(self, physics):
    del physics
    return self._actuators.spec

  # --- Episode initialisation. ---

  def initialize_episode_mjcf(self, random_state):
    self._randomizer.draw(random_state)
    parameters = self._randomizer.dlo
    self._dlo.set_dimensions(length=parameters.length,
                             radius=parameters.radius, mass=parameters.mass)

  def initialize_episode(self, physics, random_state):
    randomizer = self._randomizer
    if not randomizer.drawn:
      # No compile before this episode (composer compiles at the first reset
      # and, with `recompile_mjcf_every_episode`, at every reset).
      self.initialize_episode_mjcf(random_state)
      self._compiled.update(physics, self._dlo_dimensions())
    randomizer.drawn = False
    if randomizer.randomize:
      physics.model.jnt_stiffness[self._dlo_joint_ids] = (
          randomizer.dlo.stiffness)
      physics.model.geom_friction[self._dlo_geom_ids, 0] = (
          randomizer.dlo.friction)
    self._hand_offset = self._hand_base_offset(random_state)
    self._place_hand(physics, self._hand_offset)
    self._place_dlo(physics, random_state)
    self._initialize_props(physics, random_state)
    physics.forward()
    self._goal = np.asarray(self._sample_goal(physics, random_state), float)
    self._goal_marker.set_pose(physics, position=self._goal)
    physics.forward()
    self._previous_target = physics.data.ctrl[self._actuators.ids].copy()
    self._warning_bytes = divergence.warning_snapshot(
        self._data_views(physics))
    self._step_state = self._measure(physics, random_state)
    self._status = rewards.EpisodeStatus(
        palm_rule_armed=rewards.palm_rule_armed(
            False, self._step_state.nearest_palm))

  def _place_hand(self, physics, base_offset):
    self._hand.set_pose(physics, position=np.asarray(base_offset, float))
    physics.data.qpos[self._measurement.hand_qpos_ids] = 0.0
    physics.data.qvel[self._measurement.hand_dof_ids] = 0.0
    physics.data.ctrl[self._actuators.ids] = self._actuators.initial_targets()

  def upper_palm_position(self):
    """Where the DLO's axis is placed over the hand, before the lift
    (`placement.upper_palm_position`; world frame, m). It moves with this
    episode's hand-base offset: the DLO starts at the same place on the
    hand in every episode, and the shift moves the hand and everything
    placed from it (DLO, anchor, pulley, weight, goal) against the floor
    and the world frame of the observations (README "Definitions")."""
    return placement.upper_palm_position(
        self._nominal_palm + self._hand_offset,
        self._nominal_knuckle + self._hand_offset,
        self._hand.finger_direction, self._dlo.radius)

  def dlo_start_tip(self):
    """World position of P_0's outer tip when the DLO is placed (straight)."""
    return placement.start_tip(
        self.upper_palm_position(), self._config.placement_keypoint,
        self._dlo.segment_length, self._hand.right_side_direction)

  def _place_dlo(self, physics, random_state):
    rotations = self._randomizer.dlo_joint_rotations(
        random_state, len(self._dlo.joints))
    placement.place_dlo(physics, self._dlo, self._anchor,
                        self.dlo_start_tip(),
                        self._hand.right_side_direction, rotations)

  # --- Stepping. ---

  def before_step(self, physics, action, random_state):
    action = actions.validated(action, self._hand.actuator_names)
    # The warning counters before the step (`divergence.cause`).
    self._warning_bytes = divergence.warning_snapshot(
        self._data_views(physics))
    action_noise = (randomization.ACTION_NOISE_SIGMA
                    * self._randomizer.noise_fraction)
    if action_noise > 0:
      action = action + random_state.normal(0.0, action_noise,
                                            size=action.shape)
    self._previous_target = self._actuators.send(
        self._data_views(physics), action, self._previous_target)

  def after_step(self, physics, random_state):
    previous, status = self._step_state, self._status
    cause = divergence.cause(self._data_views(physics), self._warning_bytes)
    if cause:
      divergence.log_once(cause)
      self._status = rewards.diverged_outcome(status, cause)
      return
    self._step_state = self._measure(physics, random_state)
    self._status = rewards.step_outcome(
        previous, self._step_state, status, self._config,
        gated=self._reach_gating, disabled_terms=self._disabled_terms)
    if self._status.success and not status.success:
      self._randomizer.curriculum.successes += 1

  def _data_views(self, physics):
    """The arrays of physics.data that every step reads, looked up once
    per MjData."""
    self._views = measurement.data_views(physics, self._views)
    return self._views

  def _measure(self, physics, random_state=None):
    """The `measurement.StepState` of now, with this episode's noise."""
    return self._measurement.measure(
        self._data_views(physics), self._goal, self.goal_distance,
        self._randomizer.noise_fraction, random_state)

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

