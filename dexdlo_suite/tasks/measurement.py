"""What a control step measures: the true state the reward reads and the
observation a robot would see (paper Sec. "DexDLO Framework" and Table "Std
of Gaussian Noise").

`Measurement` is bound to one compiled model (its site and joint indices);
`Measurement.measure` turns the state of an MjData into a `StepState`.
"""

import dataclasses
import math
from typing import Dict

import numpy as np

from dexdlo_suite import geometry
from dexdlo_suite import randomization


@dataclasses.dataclass
class StepState:
  """What the last control step measured: the true state, which the reward
  reads (`rewards.step_outcome`), and what a robot would see: the noise its
  raw measurements get and the task's observations derived from them."""
  keypoints: np.ndarray
  fingertips: np.ndarray
  palm: np.ndarray
  distance: float  # ||X - G||, m (bend: the height difference).
  controlled: bool
  disabled: bool
  highest_keypoint: float  # z, m (the floor drop rule).
  nearest_palm: float  # nearest keypoint to the palm, m (the palm rule).
  # The task's observables' values, name -> value; fresh arrays each step.
  observation: Dict[str, np.ndarray] = dataclasses.field(
      default_factory=dict)
  # The noise of the raw measurements (the hand's and the DLO's observables,
  # observed keypoints only), name -> array; empty without noise.
  noise: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class DataViews:
  """Arrays of one MjData that the task reads or writes every step."""
  data: object
  warnings: np.ndarray
  ctrl: np.ndarray
  site_xpos: np.ndarray
  qpos: np.ndarray
  qvel: np.ndarray


def data_views(physics, views=None):
  """`views` when it is `physics.data`'s, else new ones (a recompile or a
  new MjData replaces the arrays)."""
  data = physics.data
  if views is None or views.data is not data:
    views = DataViews(data=data, warnings=data.warning.number,
                      ctrl=data.ctrl, site_xpos=data.site_xpos,
                      qpos=data.qpos, qvel=data.qvel)
  return views


def euclidean_distance(keypoint, goal):
  """||keypoint - goal|| (np.linalg.norm of a vector is sqrt(x.dot(x)): the
  same number)."""
  difference = keypoint - goal
  return math.sqrt(difference.dot(difference))


class Measurement:
  """The per-step measurement of one compiled model.

  Args:
    physics: the compiled physics.
    hand: the `hands.base.Hand`.
    dlo: the `dlo.DLO`.
    controlled_keypoint: i of X = P_i.
    observed_keypoints: indices of the keypoints the observation shows.
    disabled_surface: the disabled surface's reading
      (`geometry.DISABLED_SURFACES`).
  """

  def __init__(self, physics, hand, dlo, controlled_keypoint,
               observed_keypoints, disabled_surface='plane'):
    bind = physics.bind
    self.controlled_keypoint = controlled_keypoint
    joint_ids = np.array(bind(hand.joints).element_id)
    self.hand_qpos_ids = physics.model.jnt_qposadr[joint_ids]
    self.hand_dof_ids = physics.model.jnt_dofadr[joint_ids]
    self.keypoint_ids = keypoint_ids = np.array(
        bind(dlo.keypoint_sites).element_id)
    fingertip_ids = np.array(bind(hand.fingertip_sites).element_id)
    self.palm_id = int(bind(hand.palm_site).element_id)
    thumb_ids = np.array(bind(hand.thumb_chain_sites).element_id)
    self.index_ids = np.array(bind(hand.index_chain_sites).element_id)
    wrist_id = int(bind(hand.wrist_site).element_id)
    base_id = int(bind(hand.base_site).element_id)
    # The (10, 3) surface points of geometry.contact_states, in its order.
    surface_point_ids = np.concatenate(
        [thumb_ids, self.index_ids, [wrist_id, base_id]])
    # Every site `measure` reads, gathered in one operation per step:
    # keypoints (n), fingertips (f), the palm, the surface points (10).
    n, f = len(keypoint_ids), len(fingertip_ids)
    self._site_ids = np.concatenate(
        [keypoint_ids, fingertip_ids, [self.palm_id], surface_point_ids])
    self._num_keypoints, self._num_fingertips = n, f
    self.observes_every_keypoint = len(observed_keypoints) == n
    self.observed_slice = (slice(None) if self.observes_every_keypoint
                           else np.asarray(observed_keypoints))
    self.contact_states = geometry.contact_state_test(
        np.arange(n), np.arange(n + f + 1, n + f + 11),
        surface=disabled_surface)

  def measure(self, views, goal, goal_distance, noise_fraction,
              random_state=None):
    """The `StepState` of now, the task's observation values included
    (fresh arrays each step, which the observables return and composer
    copies).

    The state (reward, success, failure) is the true one. The observation
    is what a robot would see: when `noise_fraction` > 0 and a
    `random_state` is given, the raw measurements of the paper's noise table
    get their Gaussian noise (`measurement_noise`), and every observation
    derived from keypoints and fingertips is computed from those noisy
    values (`observations`).

    Args:
      views: the `DataViews` of the physics' MjData.
      goal: G (world frame, m).
      goal_distance: the task's distance of X to G, (X, G) -> m.
      noise_fraction: the share of the table's noise sigma.
      random_state: where the noise is drawn from.
    """
    n, f = self._num_keypoints, self._num_fingertips
    (sites, controlled, disabled, palm_vectors, palm_distances,
     fingertip_distances, highest_keypoint,
     nearest_palm) = self._geometry(views.site_xpos)
    keypoints = sites[:n]
    state = StepState(
        keypoints=keypoints,
        fingertips=sites[n:n + f],
        palm=sites[n + f],
        distance=goal_distance(keypoints[self.controlled_keypoint], goal),
        controlled=controlled,
        disabled=disabled,
        highest_keypoint=highest_keypoint,
        nearest_palm=nearest_palm)
    noise = measurement_noise(state, len(self.hand_qpos_ids), noise_fraction,
                              random_state)
    if noise is None:  # The derived values `_geometry` computed.
      measured_keypoints = keypoints
      derived = (palm_vectors, palm_distances, fingertip_distances)
    else:
      measured_keypoints = keypoints + noise['dlo_keypoint_positions']
      derived = geometry.hand_keypoint_observations(
          measured_keypoints[self.observed_slice],
          state.fingertips + noise['fingertip_positions'], state.palm)
      noise['dlo_keypoint_positions'] = noise['dlo_keypoint_positions'][
          self.observed_slice]
      state.noise = noise
    state.observation = self.observations(goal, goal_distance,
                                          measured_keypoints, *derived)
    return state

  def observations(self, goal, goal_distance, keypoints, palm_vectors,
                   palm_distances, fingertip_distances):
    """The task's observation values: the DLO-to-hand observations
    (`geometry.hand_keypoint_observations` of the measured keypoints and
    fingertips), and X's distance and vector to G from the measured
    `keypoints` (n, 3). G is exact (the paper gives it no noise)."""
    measured_x = keypoints[self.controlled_keypoint]
    return {
        'dlo_to_palm_vectors': palm_vectors,
        'dlo_to_palm_distances': palm_distances,
        'dlo_to_fingertip_distances': fingertip_distances,
        'keypoint_to_goal_distance': np.array(
            [goal_distance(measured_x, goal)]),
        'keypoint_to_goal_vector': goal - measured_x,
    }

  def _geometry(self, site_xpos):
    """Gathers every measured site (one gather) and returns them with the
    contact states (`geometry.contact_state_test`), the palm-to-keypoint vectors and distances and the
    fingertip-keypoint distances (keypoint-major) of the observed
    keypoints, and the two numbers of the drop rules (the highest keypoint's
    z and the nearest keypoint's distance to the palm).

    The arithmetic is elementwise, or reduces the same axes of arrays of the
    same layout, as in the plain formulas, so the values are the same, bit
    for bit."""
    n, f = self._num_keypoints, self._num_fingertips
    # `take` gathers what fancy indexing does, with less dispatch.
    sites = site_xpos.take(self._site_ids, axis=0)
    controlled, disabled = self.contact_states(sites)
    keypoints = sites[:n]
    palm = sites[n + f]
    palm_vectors, palm_distances, fingertip_distances = (
        geometry.hand_keypoint_observations(
            keypoints[self.observed_slice], sites[n:n + f], palm))
    # np.maximum.reduce is what ndarray.max calls (and so on), without the
    # Python wrapper.
    highest_keypoint = np.maximum.reduce(keypoints[:, 2])
    if self.observes_every_keypoint:
      nearest_palm = np.minimum.reduce(palm_distances)
    else:
      to_palm = keypoints - palm
      nearest_palm = np.minimum.reduce(np.sqrt(
          np.add.reduce(to_palm * to_palm, axis=-1)))
    return (sites, controlled, disabled, palm_vectors, palm_distances,
            fingertip_distances, highest_keypoint, nearest_palm)


def measurement_noise(state, num_joints, noise_fraction, random_state):
  """The Gaussian noise of the `num_joints` joint positions and velocities
  and of the keypoints (all of them) and fingertips of `state` (paper Table
  "Std of Gaussian Noise", scaled by `noise_fraction`), drawn in that order
  from `random_state`, name -> array of the value's shape; None when the
  episode has no noise (nothing is drawn then)."""
  if noise_fraction == 0.0 or random_state is None:
    return None
  sigma = randomization.OBSERVATION_NOISE_SIGMA
  shapes = (('hand_joint_positions', (num_joints,)),
            ('hand_joint_velocities', (num_joints,)),
            ('dlo_keypoint_positions', state.keypoints.shape),
            ('fingertip_positions', state.fingertips.shape))
  return {name: random_state.normal(0.0, sigma[name] * noise_fraction,
                                    size=shape)
          for name, shape in shapes}
