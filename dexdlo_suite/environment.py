"""A `composer.Environment` that steps without composer's per-substep Python
loop when it can.

Fast stepping (`fast_step=True`, the default): a control step is 5 physics
substeps, and composer runs each through Python -- the substep hooks, a
`physics.step()` with its warning-checking context manager, and an
observation update that, with the DexDLO observables (buffer size 1, no
delay, updated every substep), never computes anything until the last one.
`Environment.step` gives the same results, bit for bit, with the substeps'
MuJoCo calls (`mj_step2`, `mj_step1`, exactly what `physics.step()` runs
for a legacy step) in one tight loop, a check of the warning counters after
each substep, and one observation update at the end. It does so only when
every condition below holds at that step, and otherwise runs
`composer.Environment.step` itself:

- no substep hooks: the task's `before_substep` and `after_substep` are
  composer.Task's own no-ops, and no entity or extra hook (`add_extra_hook`)
  runs at substeps;
- the physics steps the way the loop does: dm_control's own `step` (not
  overridden by a subclass or patched on the instance, as a profiler would),
  `legacy_step=True`, an integrator other than RK4;
- every enabled observable has `update_interval=1`, `delay=0` and
  `buffer_size=1`, plain numbers (not `Variation`s), and there are at least
  2 substeps: then composer's updater schedules each observable exactly once,
  at the last substep, after `after_step` (fixed at each reset, when composer
  builds its buffers; see `_Updater`).

Divergence keeps composer's semantics: the substep whose MuJoCo warning
counters grew raises the same `PhysicsError` (through the physics' own
`check_invalid_state`), the remaining substeps are skipped, and the
observation updater then takes exactly the updates composer's loop would have
taken up to that substep -- which decides whether the observation (and its
noise draws from `random_state`) is taken at all. With
`raise_exception_on_physics_error=False` (the suite's choice) the episode
ends with reward 0 and discount 0, as in composer.

All of the above reads composer's private attributes. It is on only under
the dm_control releases it was verified against (`VERIFIED_DM_CONTROL`: the
tests compare every path with composer's own); under any other release this
class is composer.Environment, and says so once in the log.

(A new DLO length, radius or mass without a recompile is the task's own
work, through composer's public hooks: `reshape.CompiledModel`, which the
task's `initialize_episode` calls.)
"""

import importlib.metadata

from absl import logging
from dm_control import composer
from dm_control.composer.observation import obs_buffer
from dm_control.composer.observation import updater as updater_module
from dm_control.mujoco import engine
from dm_control.rl import control
import dm_env
import mujoco
import numpy as np

from dexdlo_suite.tasks import observations

_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)

# The attribute that marks an observable whose callable returns a new
# ndarray, or a view of one, that nobody writes into (see `_Updater.reset`).
FRESH_ARRAY = observations.FRESH_ARRAY

_SUBSTEP_HOOKS = ('before_substep', 'after_substep')

# The dm_control releases whose internals the fast paths were verified on.
VERIFIED_DM_CONTROL = ('1.0.52',)
_UNVERIFIED_LOGGED = False


def internals_verified(version=None):
  """Whether dm_control `version` (default: the installed one) is in
  `VERIFIED_DM_CONTROL`."""
  if version is None:
    try:
      version = importlib.metadata.version('dm_control')
    except importlib.metadata.PackageNotFoundError:
      return False
  return version in VERIFIED_DM_CONTROL


def _log_unverified():
  global _UNVERIFIED_LOGGED
  if not _UNVERIFIED_LOGGED:
    logging.warning(
        'dexdlo_suite.environment: this dm_control is not one of %s, which '
        'its fast step was verified on; it runs as composer.Environment.',
        VERIFIED_DM_CONTROL)
    _UNVERIFIED_LOGGED = True


class _Updater(updater_module.Updater):
  """composer's observation updater, plus one call that takes a whole
  control step's updates when they reduce to a single one.

  `fast_ready` (set at every `reset`, which is when the buffers and their
  schedules are built) says that every enabled observable is updated every
  substep, undelayed, into a buffer of one: composer's
  `prepare_for_next_control_step` then schedules each one once, at the
  control step's last substep, and the earlier `update` calls do nothing but
  count. `update_control_step` does exactly that bookkeeping: the step
  counter moves by a control step and each observable's value is computed
  once, in the same order, into the same buffers.

  With such buffers (delay 0: nothing is ever pending), `Buffer.insert` comes
  down to replacing the one arrived observation (timestamp and arrival the
  step counter, delay 0, a copy of the value) and `Buffer.read` to copying
  its value; when the buffers are dm_control's `obs_buffer.Buffer` in that
  state (`_lean`), this does exactly that on them -- rewriting the arrived
  item in place rather than allocating its replacement -- and
  `get_observation` reads them so for a plain dict without aggregators.
  Otherwise it calls `insert` and composer's `get_observation`.
  """

  fast_ready = False
  _lean = False

  def reset(self, physics, random_state):
    super().reset(physics, random_state)
    enabled_list = list(self._enabled_list)
    # `type(...) is int` rejects a Variation (a callable drawn anew) and a
    # bool; the updater's defaults are these very numbers.
    self.fast_ready = self._physics_steps_per_control_step >= 2 and all(
        type(enabled.update_interval) is int  # pylint: disable=unidiomatic-typecheck
        and enabled.update_interval == updater_module.DEFAULT_UPDATE_INTERVAL
        and type(enabled.delay) is int  # pylint: disable=unidiomatic-typecheck
        and enabled.delay == updater_module.DEFAULT_DELAY
        and type(enabled.buffer_size) is int  # pylint: disable=unidiomatic-typecheck
        and enabled.buffer_size == 1 and not enabled.update_schedule
        for enabled in enabled_list)
    # pylint: disable=protected-access
    self._lean = self.fast_ready and all(
        type(enabled.buffer) is obs_buffer.Buffer  # pylint: disable=unidiomatic-typecheck
        and len(getattr(enabled.buffer, '_arrived_deque', ())) == 1
        and enabled.buffer._arrived_deque.maxlen == 1
        and not enabled.buffer._pending_deque
        for enabled in enabled_list)
    self._lean_read = self._lean and (
        type(self._enabled_structure) is dict  # pylint: disable=unidiomatic-typecheck
        and all(not enabled.observable.aggregator
                and not enabled.buffer._has_buffer_dim
                for enabled in enabled_list))
    # What the lean paths touch, looked up once per reset: each observable's
    # callable and the deque of its (one) arrived observation.
    # An observable marked `fresh_array` (the task's) returns an ndarray
    # that nothing writes into afterwards: the buffer may keep it rather
    # than a copy, since every read copies it (`get_observation`,
    # `Buffer.read`) and the next update replaces it.
    self._lean_updates = tuple(
        (enabled.observation_callable, enabled.buffer._arrived_deque,
         getattr(enabled.observable, FRESH_ARRAY, False) is True)
        for enabled in enabled_list) if self._lean else ()
    self._lean_reads = tuple(
        (name, enabled.buffer._arrived_deque)
        for name, enabled in self._enabled_structure.items()
    ) if self._lean_read else ()
    # pylint: enable=protected-access

  def update_control_step(self):
    """The updates of one control step (see the class docstring)."""
    counter = self._step_counter + self._physics_steps_per_control_step
    self._step_counter = counter
    if self._lean:
      # The arrived observation, made anew as `insert` would make it:
      # timestamp and arrival the counter, delay 0, a copy of the value.
      for observation_callable, arrived, fresh in self._lean_updates:
        observation = arrived[0]
        value = observation_callable()
        observation.value = value if fresh else np.array(value)
        observation.timestamp = observation.arrival = counter
    else:
      for enabled in self._enabled_list:
        enabled.buffer.insert(counter, updater_module.DEFAULT_DELAY,
                              enabled.observation_callable())

  def get_observation(self):
    if not self._lean_read:
      return super().get_observation()
    # What Buffer.read returns for a buffer of one without a buffer
    # dimension and nothing pending: a copy of the arrived value.
    return {name: arrived[0].value.copy() for name, arrived in self._lean_reads}


class Environment(composer.Environment):
  """composer.Environment with a fast control step (see the module
  docstring)."""

  def __init__(self, task, *args, fast_step=True, **kwargs):
    """As composer.Environment; `fast_step=False` always steps through
    composer's own loop (the reference the fast path is tested against),
    and so does an unverified dm_control (module docstring)."""
    self._plain = not internals_verified()
    if self._plain:
      _log_unverified()
    self._fast_step = bool(fast_step) and not self._plain
    self._fast_physics = None
    self._checked_physics = None
    super().__init__(task, *args, **kwargs)

  @property
  def fast_step(self):
    """Whether `step` may take the fast path (when its conditions hold)."""
    return self._fast_step

  def _make_observation_updater(self):
    if self._plain:
      return super()._make_observation_updater()
    pad_with_initial_value = (self._delayed_observation_padding
                              == composer.ObservationPadding.INITIAL_VALUE)
    return _Updater(self._task.observables,
                    self._task.physics_steps_per_control_step,
                    self._strip_singleton_obs_buffer_dim,
                    pad_with_initial_value)

  # --- Fast stepping. ---

  def _can_step_fast(self):
    """Whether this step may take the fast path (module docstring)."""
    if not (self._fast_step and self._observation_updater.fast_ready
            and self._n_sub_steps
            == self._observation_updater._physics_steps_per_control_step):  # pylint: disable=protected-access
      return False
    hooks = self._hooks
    # pylint: disable=protected-access
    if (hooks._before_substep.entity_hooks or hooks._before_substep.extra_hooks
        or hooks._after_substep.entity_hooks
        or hooks._after_substep.extra_hooks):
      return False
    # pylint: enable=protected-access
    task = self._task
    for name in _SUBSTEP_HOOKS:
      if (getattr(getattr(task, name), '__func__', None)
          is not getattr(composer.Task, name)):
        return False
    physics = self._physics
    if physics is not self._checked_physics:
      physics_type = type(physics)
      self._checked_physics = physics
      self._physics_steps_plainly = (
          physics_type.step is engine.Physics.step
          and (physics_type._step_with_up_to_date_position_velocity  # pylint: disable=protected-access
               is engine.Physics._step_with_up_to_date_position_velocity))  # pylint: disable=protected-access
      self._physics_options = physics.model.ptr.opt
    return (self._physics_steps_plainly
            and 'step' not in physics.__dict__
            and physics.legacy_step
            and self._physics_options.integrator != _RK4)

  def _physics_substeps(self):
    """The control step's physics substeps: what composer's `_substep` loop
    runs when there are no substep hooks.

    Each `physics.step()` of a legacy, non-RK4 step is `mj_step2` then
    `mj_step1`, in a `check_invalid_state` context that raises a
    `PhysicsError` when a MuJoCo warning counter grew during that substep.
    Here the counters are compared (as bytes) after each substep; only when
    they changed does the physics' own `check_invalid_state` judge them,
    against their values before that substep, so the error (or, under
    `suppress_physics_errors`, the logged warning) is composer's own.

    Raises:
      control.PhysicsError: as the substep that raised it would; its index
        is in `self._failed_substep`.
    """
    physics = self._physics
    if physics is not self._fast_physics:
      self._fast_physics = physics
      self._fast_model = physics.model.ptr
      self._fast_data = physics.data.ptr
      self._fast_warnings = self._fast_data.warning.number
    model, data, warnings = (self._fast_model, self._fast_data,
                             self._fast_warnings)
    step1, step2 = mujoco.mj_step1, mujoco.mj_step2
    before = warnings.tobytes()
    for substep in range(self._n_sub_steps):
      step2(model, data)
      step1(model, data)
      if warnings.tobytes() != before:
        self._failed_substep = substep
        self._judge_warnings(physics, warnings, before)
        before = warnings.tobytes()

  @staticmethod
  def _judge_warnings(physics, warnings, before):
    """Runs the physics' `check_invalid_state` over counters that went from
    `before` (their bytes) to their current values."""
    now = warnings.copy()
    warnings[:] = np.frombuffer(before, dtype=warnings.dtype)
    with physics.check_invalid_state():
      warnings[:] = now

  def step(self, action):
    """Updates the environment using the action and returns a `TimeStep`:
    composer.Environment.step, through the fast path when it can (module
    docstring)."""
    if self._plain or not self._can_step_fast():
      return super().step(action)
    if self._reset_next_step:
      self._reset_next_step = False
      return self.reset()
    physics = self._physics_proxy
    random_state = self._random_state
    updater = self._observation_updater
    self._hooks.before_step(physics, action, random_state)
    try:
      self._physics_substeps()
      physics_is_divergent = False
    except control.PhysicsError as error:
      # composer's loop would have prepared the updater and updated it after
      # each substep before the one that failed.
      updater.prepare_for_next_control_step()
      for _ in range(self._failed_substep):
        updater.update()
      if self._raise_exception_on_physics_error:
        raise
      logging.warning(error)
      physics_is_divergent = True
    self._hooks.after_step(physics, random_state)
    if physics_is_divergent:
      updater.update()
      reward = 0.0
      discount = 0.0
      terminating = True
    else:
      updater.update_control_step()
      task = self._task
      reward = task.get_reward(physics)
      discount = task.get_discount(physics)
      # physics.time() is data.time, read from the MjData the substeps ran.
      terminating = (task.should_terminate_episode(physics)
                     or self._fast_data.time >= self._time_limit)
    observation = updater.get_observation()
    if not terminating:
      return dm_env.TimeStep(dm_env.StepType.MID, reward, discount,
                             observation)
    self._reset_next_step = True
    return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount,
                           observation)
