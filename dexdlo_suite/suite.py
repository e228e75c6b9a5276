"""The public door: `suite.load("dexdlo", task_name)`.

  from dexdlo_suite import suite
  env = suite.load("dexdlo", "end_tip_control", task_kwargs={...},
                   environment_kwargs={"random_state": 0})
"""

from dm_control import composer

from dexdlo_suite import environment as _environment
from dexdlo_suite import tasks as _tasks

DOMAIN = 'dexdlo'
ALL_TASKS = tuple((DOMAIN, name) for name in _tasks.REGISTRY)
TASK_NAMES = tuple(_tasks.REGISTRY)

# composer.Environment defaults we change, and why:
# - strip_singleton_obs_buffer_dim: observations of shape (k,), not (1, k).
# - recompile_mjcf_every_episode: the model is the same every episode unless
#   the task says otherwise (`environment.Environment` asks it: the
#   curriculum changes the DLO's length, radius and mass); a recompile costs
#   ~0.05 s.
# - time_limit: the task ends the episode after its integer number of
#   control steps (discount 1); a float time limit can be off by one step.
_ENVIRONMENT_DEFAULTS = dict(
    strip_singleton_obs_buffer_dim=True,
    recompile_mjcf_every_episode=False,
)


def load(domain, task, task_kwargs=None, environment_kwargs=None):
  """Builds a DexDLO task and returns its `environment.Environment`: a
  `composer.Environment` that recompiles when the task changed the model.

  Args:
    domain: must be "dexdlo".
    task: one of `TASK_NAMES`.
    task_kwargs: keyword arguments of the task's constructor.
    environment_kwargs: keyword arguments of `composer.Environment`, for
      example `random_state` (a seed).

  Raises:
    ValueError: for an unknown domain or task; the message lists valid names.
  """
  if domain != DOMAIN:
    raise ValueError(f'Unknown domain {domain!r}; the only domain is '
                     f'{DOMAIN!r}.')
  if task not in _tasks.REGISTRY:
    raise ValueError(f'Unknown task {task!r} in domain {DOMAIN!r}; valid '
                     f'tasks are {", ".join(TASK_NAMES)}.')
  task_instance = _tasks.REGISTRY[task](**(task_kwargs or {}))
  kwargs = dict(_ENVIRONMENT_DEFAULTS)
  kwargs.update(environment_kwargs or {})
  return _environment.Environment(task_instance, **kwargs)
