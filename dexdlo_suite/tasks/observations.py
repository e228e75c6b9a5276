"""The task's observables (paper Table "Observation Space") and the
observation ablations (paper "Ablation Studies on Reward Function and
Observations")."""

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


def build(task, ablations):
  """The observables of `task` (a `tasks.base.DLOGoalTask`) enabled under
  `ablations`, name -> observable. The measured values, noise included,
  come from `task.step_state.observation` (computed once per control step
  by `measurement.Measurement.measure`); G and the previous action are the
  task's own."""

  def measured(name):
    # The value measured at the last control step. Composer copies what an
    # observable returns, so observations never share memory with the
    # task's state or with each other.
    return lambda physics: task.step_state.observation[name]

  callables = {name: measured(name) for name in OBSERVATION_NAMES}
  callables['goal_position'] = lambda physics: task.goal
  callables['previous_action'] = lambda physics: task.previous_action
  observables = {}
  for name in enabled_names(ablations):
    obs = observable.Generic(callables[name])
    obs.enabled = True
    # Every value above is a new array (or a view of one made this step).
    setattr(obs, FRESH_ARRAY, True)
    observables[name] = obs
  return observables
