"""The observations (paper Table "Observation Space") and the observation
ablations (paper "Ablation Studies on Reward Function and Observations").

The hand's and the DLO's own observations are their entities' observables
(`hands.base.HandObservables`, `dlo.DLOObservables`); the goal, the
DLO-to-hand and X-to-goal observations and the previous action are the
task's. `OBSERVATION_NAMES` names them all as the paper's table does;
`observation_key` gives each one's key in the observation dict."""

import os

from dm_control.composer.observation import observable
import numpy as np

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

OBSERVATION_ABLATIONS = (
    'no_palm',  # no palm position, DLO-to-palm vectors and distances (103).
    'no_joint_velocities',  # no hand joint velocities (24).
    'nine_keypoints',  # 9 evenly spaced keypoints instead of 25 (192).
)
# The observables each ablation leaves enabled; a combination enables what
# every one of its ablations does.
ENABLED_OBSERVATIONS = {
    'no_palm': tuple(name for name in OBSERVATION_NAMES if name not in (
        'palm_position', 'dlo_to_palm_vectors', 'dlo_to_palm_distances')),
    'no_joint_velocities': tuple(name for name in OBSERVATION_NAMES
                                 if name != 'hand_joint_velocities'),
    'nine_keypoints': OBSERVATION_NAMES,
}
NUM_ABLATION_KEYPOINTS = 9  # paper: "only 9 keypoints rather than ... 25".

# The paper's observations that belong to an entity: name -> (the task's
# property that gives the entity, the entity's observable). The others are
# the task's.
ENTITY_OBSERVATIONS = {
    'hand_joint_positions': ('hand', 'joint_positions'),
    'hand_joint_velocities': ('hand', 'joint_velocities'),
    'dlo_keypoint_positions': ('dlo', 'keypoint_positions'),
    'fingertip_positions': ('hand', 'fingertip_positions'),
    'palm_position': ('hand', 'palm_position'),
}

# The attribute that marks an observable whose callable returns a new
# ndarray, or a view of one, that nobody writes into: the environment's
# observation buffers may keep it uncopied (`dexdlo_suite.environment`).
FRESH_ARRAY = 'fresh_array'


def enabled_names(ablations):
  """The observables enabled under `ablations`, in the paper's order."""
  return tuple(name for name in OBSERVATION_NAMES
               if all(name in ENABLED_OBSERVATIONS[a] for a in ablations))


def observed_keypoints(num_keypoints, ablations):
  """Indices of the keypoints the observation shows under `ablations`:
  all of them, or `NUM_ABLATION_KEYPOINTS` evenly spaced ones."""
  if 'nine_keypoints' in ablations:
    return np.round(np.linspace(0, num_keypoints - 1,
                                NUM_ABLATION_KEYPOINTS)).astype(int)
  return np.arange(num_keypoints)


def observation_key(task, name):
  """The observation dict's key of the paper's observation `name` in
  `task`: an entity's observable is named by composer, under the entity's
  model (e.g. 'shadow_hand/joint_positions'); a task observable by itself."""
  if name not in ENTITY_OBSERVATIONS:
    return name
  entity, observable_name = ENTITY_OBSERVATIONS[name]
  identifier = getattr(task, entity).mjcf_model.full_identifier
  return os.path.join(identifier, observable_name)


def build(task, ablations):
  """Enables the entity observables kept under `ablations` and returns the
  task's own, name -> observable.

  The entities' observables give the true state; each gets the noise that
  the step's measurement drew for it (`measurement.StepState.noise`) as its
  corruptor, so that they show what the derived observations were computed
  from. The task's measured values come from `task.step_state.observation`
  (computed once per control step by `measurement.Measurement.measure`); G
  and the previous action are the task's own."""

  def measured(name):
    # The value measured at the last control step. Composer copies what an
    # observable returns, so observations never share memory with the
    # task's state or with each other.
    return lambda physics: task.step_state.observation[name]

  def noisy(name):
    def corrupt(value, random_state):
      del random_state  # The measurement drew the noise.
      noise = task.step_state.noise.get(name)
      return value if noise is None else value + noise
    return corrupt

  callables = {name: measured(name) for name in OBSERVATION_NAMES
               if name not in ENTITY_OBSERVATIONS}
  callables['goal_position'] = lambda physics: task.goal
  callables['previous_action'] = lambda physics: task.previous_action
  observables = {}
  for name in enabled_names(ablations):
    if name in ENTITY_OBSERVATIONS:
      entity, observable_name = ENTITY_OBSERVATIONS[name]
      obs = getattr(getattr(task, entity).observables, observable_name)
      obs.corruptor = noisy(name)
      obs.enabled = True
      continue
    obs = observable.Generic(callables[name])
    obs.enabled = True
    # Every value above is a new array (or a view of one made this step).
    setattr(obs, FRESH_ARRAY, True)
    observables[name] = obs
  return observables


def by_name(task, observation):
  """`observation` (an observation dict of `task`, or its spec) keyed by
  the paper's names, in the table's order: the enabled observations only."""
  return {name: observation[observation_key(task, name)]
          for name in enabled_names(task.observation_ablations)}
