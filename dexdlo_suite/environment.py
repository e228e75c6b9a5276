"""A `composer.Environment` that recompiles only when the task changed the
model.

composer.Environment either recompiles the MJCF before every episode
(`recompile_mjcf_every_episode=True`, ~0.05 s each, and it calls
`initialize_episode_mjcf` only then) or never after the first reset. The
DexDLO curriculum changes the DLO's length, radius and mass -- compiled
quantities -- in some episodes only (none below 10 successes). This
environment calls the task's `initialize_episode_mjcf` before every episode
and recompiles only when the task's `mjcf_changed` says the model differs
from the compiled one; with `recompile_mjcf_every_episode=True`, or a task
without `mjcf_changed`, it behaves exactly as composer.Environment.

A recompile replaces `env.physics`: never keep a reference to it across
resets (composer's own rule).
"""

from dm_control import composer


class Environment(composer.Environment):
  """composer.Environment with per-episode model changes, compiled on need."""

  def _reset_attempt(self):
    changed = getattr(self._task, 'mjcf_changed', None)
    if not self._recompile_mjcf_every_episode and changed is not None:
      if self._fixed_initial_state:
        self._random_state.set_state(self._fixed_random_state)
      self._hooks.initialize_episode_mjcf(self._random_state)
      # The physics built in __init__ is from the same model unless the
      # task changed it: the first reset needs no second compile either.
      if self._task.mjcf_changed:
        self._recompile_physics_and_update_observables()
      self._mjcf_never_compiled = False
    return super()._reset_attempt()
