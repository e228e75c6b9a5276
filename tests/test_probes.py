"""agents.probes: what a reading does before training, on constructed
action sources whose outcome is known."""

import math

import numpy as np
import pytest

from agents import episodes
from agents import probes
from agents import vec_envs


def test_the_mid_pose_is_disabled_under_the_plane_reading_only():
  """SB3's initial mean action (every target mid-range, a half fist) lays
  the thumb over the palm: with the tilted plane (T, W, B) the DLO resting
  there is disabled and the episode fails after 50 disabled steps (paper
  Sec. "Reward Function": "staying in the disabled state for over 50
  timesteps"); the vertical surface stays clear of it."""
  plane = probes.probe('grab_left', 'paper', 'mid', episode_count=1,
                       max_steps=300)
  assert plane.failures == {'disabled_too_long': 1}
  assert plane.disabled_share > 0.3
  vertical = probes.probe('grab_left', 'vertical', 'mid', episode_count=1,
                          max_steps=300)
  assert vertical.failures == {} and vertical.disabled_share == 0.0
  assert vertical.steps == 300


def test_the_shipped_gait_holds_the_dlo_between_thumb_and_index():
  result = probes.probe('grab_left', 'paper', 'gait', episode_count=1,
                        max_steps=100)
  assert result.capture_rate == 1.0
  assert result.controlled_share > 0.9
  assert result.median_first_controlled_step < 20


def test_readings_are_the_experiments_and_unknown_ones_are_refused():
  assert probes.reading_overrides('paper') == {}
  assert probes.reading_overrides('joint_limit') == {
      'target_limit': 'joint_angle'}
  assert probes.reading_overrides('readings') == {
      'disabled_surface': 'vertical', 'dlo_capsules': 'overlapping',
      'dlo_contact': 'hand', 'target_limit': 'joint_angle'}
  assert probes.reading_overrides('vertical+change') == {
      'disabled_surface': 'vertical', 'action': 'target_change'}
  for unknown in ('smoother', 'vertical+smoother'):
    with pytest.raises(ValueError, match='Unknown reading'):
      probes.reading_overrides(unknown)
  with pytest.raises(ValueError, match='Unknown source'):
    probes.probe('grab_left', 'paper', 'noise', 1, 1)


def test_an_initial_policy_source_takes_a_noise_setting_only():
  assert probes.check_source('initial_policy+pink') == {'noise_color': 1.0}
  assert probes.check_source('initial_policy+std0.37') == {
      'log_std_init': -1.0}
  assert probes.check_source('gait') == {}
  # VecNormalize and the learning rate are not the actor's noise.
  for name in ('initial_policy+normalized', 'initial_policy+lr1e-4',
               'pink'):
    with pytest.raises(probes.common.UsageError, match='initial_policy\\+ '
                       'one of std0.37, std0.14, colored0.5, pink'):
      probes.check_source(name)
  white, pink = (probes.probe('grab_left', 'vertical', source, 1, 40)
                 for source in ('initial_policy', 'initial_policy+pink'))
  assert (white.steps, white.mean_distance_moved_m) != (
      pink.steps, pink.mean_distance_moved_m)


def test_a_random_source_without_capture_reports_no_first_step():
  result = probes.probe('grab_left', 'paper', 'random', episode_count=1,
                        max_steps=30)
  assert result.steps == 30 and result.capture_rate == 0.0
  assert math.isnan(result.median_first_controlled_step)


def test_the_overlapping_capsules_halve_the_force_to_slide_grab_lefts_dlo():
  """Held in the shipped gait's grasp, the chain of pills catches at its
  waists: 8.7 N slides it, the smooth DLO 4.2 N (agents.probe)."""
  pills = probes.slide_force('grab_left', 'paper')
  smooth = probes.slide_force('grab_left', 'smooth')
  assert 6.0 < pills < 12.0
  assert smooth < 0.6 * pills


def test_the_dlo_mask_covers_the_dlo_derived_observations_only():
  env = vec_envs.make_env('grab_left')
  mask = probes.dlo_observation_mask(env)
  # Paper Table "Observation Space": 393 values a frame, of which the DLO
  # gives 75 + 75 + 25 + 125 + 1 + 3 = 304; four frames are stacked.
  assert mask.shape == (4 * 393,)
  assert mask.sum() == 4 * 304
  env.close()


def test_the_frozen_pass_holds_the_dlo_observations_at_the_first_ones(
    monkeypatch):
  """The policy sees, in the frozen pass, the DLO-derived elements of each
  episode's first observation at every step, and the hand's as they are."""
  policy = episodes.load_policy('pretrained:grab_left')
  seen = []

  def recording(observation):
    seen.append(observation.copy())
    return policy.predict(observation)

  monkeypatch.setattr(episodes, 'load_policy',
                      lambda name: policy._replace(predict=recording))
  monkeypatch.setattr(episodes, 'run_episodes', _short_episodes)
  probes.closed_loop('pretrained:grab_left', 2, initial_successes=0)
  env = vec_envs.make_env('grab_left')
  mask = probes.dlo_observation_mask(env)
  env.close()
  as_is, frozen = seen[:2 * _STEPS], seen[2 * _STEPS:]
  assert len(frozen) == 2 * _STEPS
  for episode in (frozen[:_STEPS], frozen[_STEPS:]):
    for observation in episode[1:]:
      np.testing.assert_array_equal(observation[mask], episode[0][mask])
    assert not np.array_equal(episode[-1][~mask], episode[0][~mask])
  # As it is, the DLO's observations change.
  assert not np.array_equal(as_is[-1][mask], as_is[0][mask])


_STEPS = 20


def _short_episodes(env, predict, count, seed=None, on_episode=None):
  """`episodes.run_episodes` cut to `_STEPS` steps an episode."""
  results = []
  for index in range(count):
    observation, _ = env.reset(seed=seed if index == 0 else None)
    for _ in range(_STEPS):
      observation, *_ = env.step(predict(observation))
    results.append(dict(success=False))
    if on_episode is not None:
      on_episode(results[-1])
  return results
