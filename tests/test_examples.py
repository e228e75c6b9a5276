"""README's task skeleton, `docs/examples/custom_task.py`, is a working task:
it loads, resets and steps, with the goal and the keypoint it states."""

import importlib.util
import os

import numpy as np
import pytest

_EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__))), 'docs', 'examples', 'custom_task.py')


@pytest.fixture(name='example', scope='module')
def fixture_example():
  spec = importlib.util.spec_from_file_location('custom_task', _EXAMPLE)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


def test_the_custom_task_resets_and_steps(example):
  env = example.load(environment_kwargs={'random_state': 0})
  time_step = env.reset()
  task = env.task
  assert isinstance(task, example.base.DLOGoalTask)
  # G: 0.15 m straight above the palm at reset.
  np.testing.assert_allclose(
      task.goal, task.palm_position(env.physics) + [0.0, 0.0, 0.15])
  assert set(time_step.observation) == set(task.observation_names)
  spec = env.action_spec()
  for _ in range(5):
    time_step = env.step((spec.minimum + spec.maximum) / 2)
    assert np.isfinite(time_step.reward)
  assert task.step_count == 5
  # X is P_12: the distance the task measures is P_12's to G.
  keypoints = task.step_keypoints(env.physics)
  assert task.step_state.distance == pytest.approx(
      np.linalg.norm(keypoints[12] - task.goal))
  env.close()


def test_the_custom_task_takes_config_overrides(example):
  env = example.load(config_overrides={'success_distance': 0.1},
                     environment_kwargs={'random_state': 0})
  assert env.task.config.success_distance == 0.1
  assert env.task.config.controlled_keypoint == 12
  env.close()
