"""A new task on the shared base: lift the DLO's middle above the palm.

X = P_12, the middle keypoint; G is 0.15 m above the palm at reset. The DLO
starts as in grabbing (free, P_12 placed 10 cm above the upper palm) and
falls onto the hand; the hand must hold X up near G.

A task says only what differs from `dexdlo_suite.tasks.base.DLOGoalTask`:
its numbers (`default_config`) and where G comes from (`_sample_goal`).
Observation, action, reward, success, failure and the curriculum come from
the base. Run it from the repository root:

  python docs/examples/custom_task.py
"""

import numpy as np

from dexdlo_suite import environment
from dexdlo_suite.tasks import base
from dexdlo_suite.tasks import config

SUCCESS_DISTANCE = 0.05  # d, m.
FLOOR_HEIGHT = -0.12  # m, as the grabs.
STIFFNESS_TYPE = 'medium'  # a key of dlo.STIFFNESS.
CONTROLLED_KEYPOINT = 12  # X = P_12.
PLACEMENT_KEYPOINT = 12  # the keypoint placed 10 cm above the upper palm.
LIFT_HEIGHT = 0.15  # m, G above the palm.


class Lift(base.DLOGoalTask):
  """G is LIFT_HEIGHT above the palm's position at reset."""

  def _sample_goal(self, physics, random_state):
    del random_state
    return self.palm_position(physics) + np.array([0.0, 0.0, LIFT_HEIGHT])


def default_config():
  """Every number of the task (`config.TaskConfig`)."""
  return config.TaskConfig(
      controlled_keypoint=CONTROLLED_KEYPOINT,
      success_distance=SUCCESS_DISTANCE,
      floor_height=FLOOR_HEIGHT,
      stiffness_type=STIFFNESS_TYPE,
      placement_keypoint=PLACEMENT_KEYPOINT)


def load(config_overrides=None, environment_kwargs=None, **task_kwargs):
  """The task in the suite's environment, with the defaults `suite.load`
  uses. `task_kwargs` are `DLOGoalTask`'s (`randomize`, `hand`, ...)."""
  task = Lift(config.configure(default_config(), config_overrides),
              **task_kwargs)
  kwargs = dict(strip_singleton_obs_buffer_dim=True,
                raise_exception_on_physics_error=False)
  kwargs.update(environment_kwargs or {})
  return environment.Environment(task, **kwargs)


if __name__ == '__main__':
  env = load(environment_kwargs={'random_state': 0})
  time_step = env.reset()
  spec = env.action_spec()
  for _ in range(10):
    time_step = env.step((spec.minimum + spec.maximum) / 2)
  print(f'X to G after 10 steps: {env.task.step_state.distance:.3f} m, '
        f'reward {time_step.reward:.3f}')
