"""`tasks.measurement`: what a control step measures, checked against the
quantities computed here from the physics' sites, and the noise against
the paper's table (Table "Std of Gaussian Noise") written as literals."""

import types

import numpy as np
import pytest

from dexdlo_suite import geometry
from dexdlo_suite import suite
from dexdlo_suite.tasks import measurement

# Paper Table "Std of Gaussian Noise": rad, rad/s, m (10 mm), m (3 mm).
PAPER_NOISE = (('hand_joint_positions', 0.02), ('hand_joint_velocities', 0.02),
               ('dlo_keypoint_positions', 0.010),
               ('fingertip_positions', 0.003))


@pytest.fixture(name='env', scope='module')
def fixture_env():
  env = suite.load('dexdlo', 'grab_right',
                   environment_kwargs={'random_state': 0})
  env.reset()
  spec = env.action_spec()
  rng = np.random.RandomState(0)
  for _ in range(30):  # The DLO on the hand, the fingers moving.
    env.step(rng.uniform(spec.minimum, spec.maximum))
  return env


def _sites(physics, sites):
  return np.array(physics.bind(sites).xpos)


def _measure(env, observed_keypoints=None, goal=None, noise_fraction=0.0,
             random_state=None, goal_distance=measurement.euclidean_distance):
  task, physics = env.task, env.physics
  observed = (tuple(range(task.dlo.num_segments))
              if observed_keypoints is None else observed_keypoints)
  measure = measurement.Measurement(physics, task.hand, task.dlo, 2, observed)
  goal = np.array([0.3, -0.1, 0.05]) if goal is None else goal
  return measure.measure(measurement.data_views(physics), goal, goal_distance,
                         noise_fraction, random_state), goal


def test_euclidean_distance():
  assert measurement.euclidean_distance(np.array([1.0, 2.0, 3.0]),
                                        np.array([4.0, 6.0, 3.0])) == 5.0


def test_the_data_views_are_the_data_and_kept_per_mjdata(env):
  physics = env.physics
  views = measurement.data_views(physics)
  assert measurement.data_views(physics, views) is views
  for name in ('ctrl', 'site_xpos', 'qpos', 'qvel'):
    assert np.shares_memory(getattr(views, name), getattr(physics.data, name))
  assert np.shares_memory(views.warnings, physics.data.warning.number)
  stale = measurement.DataViews(data=object(), warnings=None, ctrl=None,
                                site_xpos=None, qpos=None, qvel=None)
  assert measurement.data_views(physics, stale).data is physics.data


def test_the_true_state_is_the_sites(env):
  task, physics = env.task, env.physics
  state, goal = _measure(env)
  keypoints = _sites(physics, task.dlo.keypoint_sites)
  fingertips = _sites(physics, task.hand.fingertip_sites)
  palm = _sites(physics, task.hand.palm_site)
  np.testing.assert_array_equal(state.keypoints, keypoints)
  np.testing.assert_array_equal(state.fingertips, fingertips)
  np.testing.assert_array_equal(state.palm, palm)
  assert state.distance == pytest.approx(np.linalg.norm(keypoints[2] - goal),
                                         abs=1e-15)
  assert state.highest_keypoint == keypoints[:, 2].max()
  assert state.nearest_palm == pytest.approx(
      np.linalg.norm(keypoints - palm, axis=1).min(), abs=1e-15)
  surface = np.concatenate([
      _sites(physics, task.hand.thumb_chain_sites),
      _sites(physics, task.hand.index_chain_sites),
      _sites(physics, [task.hand.wrist_site, task.hand.base_site])])
  assert (state.controlled, state.disabled) == geometry.contact_states(
      keypoints, surface)
  assert state.noise == {}


def test_the_observations_are_the_papers_hand_and_goal_terms(env):
  state, goal = _measure(env)
  keypoints, fingertips, palm = state.keypoints, state.fingertips, state.palm
  observation = state.observation
  np.testing.assert_allclose(observation['dlo_to_palm_vectors'],
                             (palm - keypoints).ravel(), atol=1e-15)
  np.testing.assert_allclose(observation['dlo_to_palm_distances'],
                             np.linalg.norm(palm - keypoints, axis=1),
                             atol=1e-15)
  # Keypoint-major: P_0 to F_0 .. F_4, then P_1 ...
  np.testing.assert_allclose(
      observation['dlo_to_fingertip_distances'],
      [np.linalg.norm(f - k) for k in keypoints for f in fingertips],
      atol=1e-15)
  np.testing.assert_allclose(observation['keypoint_to_goal_vector'],
                             goal - keypoints[2], atol=1e-15)
  np.testing.assert_allclose(observation['keypoint_to_goal_distance'],
                             [np.linalg.norm(goal - keypoints[2])],
                             atol=1e-15)


def test_the_task_goal_distance_is_used(env):
  height = lambda keypoint, goal: float(abs(keypoint[2] - goal[2]))
  state, goal = _measure(env, goal_distance=height)
  assert state.distance == abs(state.keypoints[2, 2] - goal[2])
  assert state.observation['keypoint_to_goal_distance'][0] == state.distance


def test_observed_keypoints_select_the_observations(env):
  nine = (0, 3, 6, 9, 12, 15, 18, 21, 24)
  state, _ = _measure(env, observed_keypoints=nine)
  full, _ = _measure(env)
  assert state.observation['dlo_to_palm_distances'].shape == (9,)
  np.testing.assert_array_equal(state.observation['dlo_to_palm_distances'],
                                full.observation['dlo_to_palm_distances'][
                                    list(nine)])
  assert state.observation['dlo_to_fingertip_distances'].shape == (45,)
  # The drop rule still reads every keypoint.
  assert state.nearest_palm == full.nearest_palm
  assert state.highest_keypoint == full.highest_keypoint


@pytest.mark.parametrize('fraction', [1.0, 0.25])
def test_the_noise_is_the_papers_table_scaled(fraction):
  state = types.SimpleNamespace(keypoints=np.zeros((25, 3)),
                                fingertips=np.zeros((5, 3)))
  noise = measurement.measurement_noise(state, 24, fraction,
                                        np.random.RandomState(7))
  # Drawn in the table's order, each with its sigma times the fraction.
  expected = np.random.RandomState(7)
  shapes = {'hand_joint_positions': (24,), 'hand_joint_velocities': (24,),
            'dlo_keypoint_positions': (25, 3), 'fingertip_positions': (5, 3)}
  assert list(noise) == [name for name, _ in PAPER_NOISE]
  for name, sigma in PAPER_NOISE:
    np.testing.assert_array_equal(
        noise[name], expected.normal(0.0, sigma * fraction, size=shapes[name]))


def test_no_noise_is_drawn_without_a_fraction_or_a_random_state():
  state = types.SimpleNamespace(keypoints=np.zeros((25, 3)),
                                fingertips=np.zeros((5, 3)))
  random_state = np.random.RandomState(0)
  before = random_state.get_state()[1].copy()
  assert measurement.measurement_noise(state, 24, 0.0, random_state) is None
  assert measurement.measurement_noise(state, 24, 1.0, None) is None
  np.testing.assert_array_equal(random_state.get_state()[1], before)


def test_noisy_measurements_keep_the_true_state(env):
  truth, goal = _measure(env)
  noisy, _ = _measure(env, noise_fraction=1.0,
                      random_state=np.random.RandomState(3))
  for field in ('keypoints', 'fingertips', 'palm'):
    np.testing.assert_array_equal(getattr(noisy, field), getattr(truth, field))
  assert (noisy.distance, noisy.controlled, noisy.disabled) == (
      truth.distance, truth.controlled, truth.disabled)
  # The observations are computed from the noisy keypoints.
  measured = truth.keypoints + noisy.noise['dlo_keypoint_positions']
  np.testing.assert_allclose(noisy.observation['keypoint_to_goal_vector'],
                             goal - measured[2], atol=1e-15)
  assert not np.allclose(noisy.observation['dlo_to_palm_vectors'],
                         truth.observation['dlo_to_palm_vectors'])
