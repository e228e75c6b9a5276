"""The public door: `suite.load("dexdlo", task_name)`.

  from dexdlo_suite import suite
  env = suite.load("dexdlo", "end_tip_control", task_kwargs={...},
                   environment_kwargs={"random_state": 0})
"""

# dm_control.utils.containers uses collections.abc without importing it.
import collections.abc  # pylint: disable=unused-import

from dm_control.utils import containers

# The task modules and `environment` are imported by the factories and by
# `load`, not here: `import dexdlo_suite` reads TASK_NAMES to register the
# Gymnasium ids, and must not import MuJoCo, which fixes its GL backend
# (MUJOCO_GL) when first imported.
# pylint: disable=g-import-not-at-top

DOMAIN = 'dexdlo'

# Each factory takes the task keyword arguments -- `config_overrides` (see
# `tasks.config.configure`) and those of the task's constructor -- and returns a
# composer Task built on the task module's `default_config`.
_REGISTRY = containers.TaggedTasks()


def _configured(module, config_overrides, *config_args):
  from dexdlo_suite.tasks import config
  return config.configure(module.default_config(*config_args),
                          config_overrides)


@_REGISTRY.add('grab')
def grab_right(config_overrides=None, **kwargs):
  from dexdlo_suite.tasks import grab
  return grab.Grab(_configured(grab, config_overrides, grab.RIGHT_KEYPOINT),
                   **kwargs)


@_REGISTRY.add('grab')
def grab_left(config_overrides=None, **kwargs):
  from dexdlo_suite.tasks import grab
  return grab.Grab(_configured(grab, config_overrides, grab.LEFT_KEYPOINT),
                   **kwargs)


@_REGISTRY.add('pull')
def pull(config_overrides=None, **kwargs):
  from dexdlo_suite.tasks import pull as pull_task
  return pull_task.Pull(_configured(pull_task, config_overrides), **kwargs)


@_REGISTRY.add('anchored')
def end_tip_control(config_overrides=None, **kwargs):
  from dexdlo_suite.tasks import end_tip_control as end_tip_control_task
  return end_tip_control_task.EndTipControl(
      _configured(end_tip_control_task, config_overrides), **kwargs)


@_REGISTRY.add('anchored')
def bend(config_overrides=None, **kwargs):
  from dexdlo_suite.tasks import bend as bend_task
  return bend_task.Bend(_configured(bend_task, config_overrides), **kwargs)


TASK_NAMES = tuple(_REGISTRY)
ALL_TASKS = tuple((DOMAIN, name) for name in TASK_NAMES)

# composer.Environment defaults we change, and why:
# - strip_singleton_obs_buffer_dim: observations of shape (k,), not (1, k).
# - recompile_mjcf_every_episode: composer compiles at the first reset only;
#   an episode that draws a new DLO length, radius or mass (the curriculum)
#   updates the compiled model in place (the task's `initialize_episode`),
#   to what a recompile would give. True recompiles every reset instead.
# - time_limit: the task ends the episode after its integer number of
#   control steps (discount 1); a float time limit can be off by one step.
# - raise_exception_on_physics_error: a blow-up ends the episode as a
#   failure (task.failure_reason == 'physics_divergence') instead of raising
#   in the middle of a training run.
_ENVIRONMENT_DEFAULTS = dict(
    raise_exception_on_physics_error=False,
    strip_singleton_obs_buffer_dim=True,
    recompile_mjcf_every_episode=False,
)


def load(domain, task, task_kwargs=None, environment_kwargs=None):
  """Builds a DexDLO task and returns its `environment.Environment`: a
  `composer.Environment` with a fast control step.

  Args:
    domain: must be "dexdlo".
    task: one of `TASK_NAMES`.
    task_kwargs: keyword arguments of the task's constructor, and
      `config_overrides`: `TaskConfig` fields to replace in the task's
      `default_config()`, e.g. `{"reward_weights": {"reach": 50.0}}`.
    environment_kwargs: keyword arguments of `composer.Environment`, for
      example `random_state` (a seed).

  Raises:
    ValueError: for an unknown domain, task or config field; the message
      lists valid names.
  """
  if domain != DOMAIN:
    raise ValueError(f'Unknown domain {domain!r}; the only domain is '
                     f'{DOMAIN!r}.')
  if task not in _REGISTRY:
    raise ValueError(f'Unknown task {task!r} in domain {DOMAIN!r}; valid '
                     f'tasks are {", ".join(TASK_NAMES)}.')
  from dexdlo_suite import environment
  task_instance = _REGISTRY[task](**(task_kwargs or {}))
  kwargs = dict(_ENVIRONMENT_DEFAULTS)
  kwargs.update(environment_kwargs or {})
  return environment.Environment(task_instance, **kwargs)
