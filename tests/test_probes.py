"""agents.probes: what a reading does before training, on constructed
action sources whose outcome is known."""

import math

import pytest

from agents import probes


def test_the_mid_pose_is_disabled_under_the_plane_reading_only():
  """SB3's initial mean action (every target mid-range, a half fist) lays
  the thumb over the palm: with the tilted plane (T, W, B) the DLO resting
  there is disabled and the episode fails after 50 disabled steps (paper
  Sec. "Reward Function": "staying in the disabled state for over 50
  timesteps"); the vertical surface stays clear of it."""
  plane = probes.probe('grab_left', 'paper', 'mid', episodes=1,
                       max_steps=300)
  assert plane.failures == {'disabled_too_long': 1}
  assert plane.disabled_share > 0.3
  vertical = probes.probe('grab_left', 'vertical', 'mid', episodes=1,
                          max_steps=300)
  assert vertical.failures == {} and vertical.disabled_share == 0.0
  assert vertical.steps == 300


def test_the_shipped_gait_holds_the_dlo_between_thumb_and_index():
  result = probes.probe('grab_left', 'paper', 'gait', episodes=1,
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
  with pytest.raises(ValueError, match='Unknown reading'):
    probes.reading_overrides('smoother')
  with pytest.raises(ValueError, match='Unknown source'):
    probes.probe('grab_left', 'paper', 'noise', 1, 1)


def test_a_random_source_without_capture_reports_no_first_step():
  result = probes.probe('grab_left', 'paper', 'random', episodes=1,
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
