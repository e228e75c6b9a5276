"""Gymnasium adapter: the DexDLO composer tasks as `gymnasium.Env`s.

  import gymnasium
  import dexdlo_suite  # registers the ids: dexdlo_suite.gym_id(task name)
  gymnasium.register_envs(dexdlo_suite)
  env = gymnasium.make('dexdlo_suite/GrabRight-v0')
  obs, info = env.reset(seed=0)

The ids' entry point is `make_env` here, named by a string, so that
`import dexdlo_suite` does not import this module (nor Shimmy).

Layers, inside out:
1. `suite.load(...)`: the composer environment (dict observation, native
   joint-target actions in rad, discount 0 at success/failure).
2. `shimmy.DmControlCompatibilityV0`: dm_env -> Gymnasium API. Shimmy maps a
   LAST step with discount 0 to `terminated` and a LAST step with discount
   > 0 to `truncated` (shimmy/utils/dm_env.py, `dm_env_step2gym_step`); our
   tasks end with discount 0 exactly at success or failure and with discount
   1 at their step limit, so this mapping is already the one we want (a test
   checks it on constructed successes, failures and step limits).
   `reset(seed=s)` replaces the composer environment's `random_state` with
   `np.random.RandomState(s)`, which every composer hook draws from: the
   same seed gives the same episode.
3. `DexDLOEnv` (here): what the policy sees (paper Sec. "DexDLO Framework"):
   - the observation dict flattened to one float32 vector O_t: the task's
     `observation_names`, in the paper's table order (so an ablation that
     removes observables shrinks O_t without code changes here);
   - a 4-frame stack [O_t, O_{t-1}, O_{t-2}, O_{t-3}], newest first (paper:
     "A four-frame stack with {O_t, O_{t-1}, O_{t-2}, O_{t-3}}"); 4 x 393 =
     1572 inputs with the full observation. At reset there is no history:
     the stack is filled with copies of O_0 (our choice; the paper is silent);
   - actions in [-1, 1]^20, mapped affinely onto the actuators' control
     ranges (-1 -> lower limit, +1 -> upper limit); the task then applies
     its 0.4 rad change limit;
   - `info`: `is_success`, `is_failure`, `failure_reason`, `reward_terms`,
     `step_count` and `curriculum_successes`.
"""


import gymnasium
from gymnasium import spaces
import numpy as np
import shimmy

import dexdlo_suite
from dexdlo_suite import randomization
from dexdlo_suite import suite

FRAME_STACK = 4  # frames O_t .. O_{t-3} (paper Sec. "DexDLO Framework").

def gym_id(task_name):
  """The registered Gymnasium id of a suite task name (`dexdlo_suite.gym_id`,
  which `import dexdlo_suite` registers), checked against the suite."""
  if task_name not in suite.TASK_NAMES:
    raise ValueError(f'Unknown task {task_name!r}; valid tasks are '
                     f'{", ".join(suite.TASK_NAMES)}.')
  return dexdlo_suite.gym_id(task_name)


# --- Pure pieces, shared by the Gymnasium env and the dm_env policy. ---


def policy_observation_names(dm_env):
  """The observables the policy sees: the task's `observation_names` (the
  paper's table order), each of which must be in the observation spec;
  other observables an environment adds are not seen."""
  names = tuple(dm_env.task.observation_names)
  spec = dm_env.observation_spec()
  missing = [name for name in names if name not in spec]
  if missing:
    raise ValueError(f'The observation spec lacks the policy observables '
                     f'{missing}; it has {tuple(spec)}.')
  return names


def flatten_observation(observation, names):
  """Concatenates `observation[name]` for `names`, as float32 (O_t)."""
  return np.concatenate(
      [np.asarray(observation[n], np.float32).ravel() for n in names])


def to_native_action(action, low, high):
  """Maps a normalized action in [-1, 1] (clipped) to [low, high]."""
  action = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
  return low + (action + 1.0) * 0.5 * (high - low)


def to_normalized_action(native, low, high):
  """The inverse of `to_native_action` on [low, high]."""
  return 2.0 * (np.asarray(native, np.float64) - low) / (high - low) - 1.0


class FrameStack:
  """Keeps [O_t, O_{t-1}, ..., O_{t-k+1}] (newest first) as one vector."""

  def __init__(self, frame_size, num_frames=FRAME_STACK):
    self._frames = np.zeros((num_frames, frame_size), np.float32)

  def reset(self, frame):
    """Starts an episode: every slot is a copy of O_0."""
    self._frames[:] = frame
    return self.stacked()

  def push(self, frame):
    self._frames[1:] = self._frames[:-1]
    self._frames[0] = frame
    return self.stacked()

  def stacked(self):
    return self._frames.ravel().copy()


# --- Curriculum state (the success count that sets randomization), optional. ---


def curriculum_state(task):
  """The task's curriculum state as a JSON-safe dict, or None."""
  state = getattr(task, 'curriculum_state', None)
  return None if state is None else state.to_dict()


def set_curriculum_state(task, state):
  """Restores a dict from `curriculum_state`; False if unsupported."""
  if state is None or not hasattr(task, 'curriculum_state'):
    return False
  task.curriculum_state = randomization.CurriculumState.from_dict(state)
  return True


def curriculum_success_count(task):
  """The success count driving the task's curriculum, or None."""
  return getattr(task, 'successes', None)


class DexDLOEnv(gymnasium.Env):
  """Flat float32 frame-stacked observations and [-1, 1] actions.

  A `gymnasium.Env` that owns the Shimmy environment (rather than a
  `gymnasium.Wrapper` of it), so that `env.unwrapped` is this class and
  Gymnasium's checker sees our spaces and our seeding.
  """

  metadata = {'render_modes': ['rgb_array', 'depth_array']}

  def __init__(self, env, frame_stack=FRAME_STACK, max_episode_steps=None):
    """Wraps a Shimmy-wrapped DexDLO composer environment.

    Args:
      env: a `shimmy.DmControlCompatibilityV0` around a DexDLO environment.
      frame_stack: number of frames in the policy input (paper: 4).
      max_episode_steps: an extra limit (control steps) below the task's
        own; reaching it is a truncation. None (default, paper): only the
        task's limit.
    """
    self._shimmy_env = env
    self.render_mode = env.render_mode
    self.metadata = dict(self.metadata, render_fps=1.0 / env.dt)
    self._closed = False
    if int(frame_stack) < 1:
      raise ValueError(f'frame_stack must be >= 1, got {frame_stack}.')
    if max_episode_steps is not None and int(max_episode_steps) < 1:
      raise ValueError(
          f'max_episode_steps must be None or >= 1, got {max_episode_steps}.')
    self._max_episode_steps = (None if max_episode_steps is None
                               else int(max_episode_steps))
    spec = self.dm_env.observation_spec()
    self._names = policy_observation_names(self.dm_env)
    frame_size = sum(int(np.prod(spec[n].shape)) for n in self._names)
    self._stack = FrameStack(frame_size, int(frame_stack))
    self.observation_space = spaces.Box(
        -np.inf, np.inf, (frame_size * int(frame_stack),), np.float32)
    action_spec = self.dm_env.action_spec()
    self._low = np.asarray(action_spec.minimum, np.float64)
    self._high = np.asarray(action_spec.maximum, np.float64)
    self.action_space = spaces.Box(-1.0, 1.0, action_spec.shape, np.float32)
    self._elapsed = 0

  @property
  def dm_env(self):
    """The composer environment."""
    return self._shimmy_env._env  # pylint: disable=protected-access

  @property
  def task(self):
    return self.dm_env.task

  @property
  def observation_names(self):
    return self._names

  @property
  def frame_size(self):
    return self.observation_space.shape[0] // self._stack._frames.shape[0]  # pylint: disable=protected-access

  def to_native_action(self, action):
    return to_native_action(action, self._low, self._high)

  def to_normalized_action(self, native):
    return to_normalized_action(native, self._low, self._high)

  def reset(self, *, seed=None, options=None):
    super().reset(seed=seed)
    observation, info = self._shimmy_env.reset(seed=seed, options=options)
    self._elapsed = 0
    frame = flatten_observation(observation, self._names)
    return self._stack.reset(frame), self._info(info)

  def step(self, action):
    observation, reward, terminated, truncated, info = self._shimmy_env.step(
        self.to_native_action(action))
    self._elapsed += 1
    if (self._max_episode_steps is not None and not terminated
        and self._elapsed >= self._max_episode_steps):
      truncated = True
    frame = flatten_observation(observation, self._names)
    return (self._stack.push(frame), float(reward), bool(terminated),
            bool(truncated), self._info(info))

  def render(self):
    return self._shimmy_env.render()

  def close(self):
    if not self._closed:
      self._closed = True
      self._shimmy_env.close()

  def _info(self, shimmy_info):
    task = self.task
    info = dict(shimmy_info)
    info['is_success'] = bool(task.success)
    info['is_failure'] = bool(task.failure)
    # Why it failed: 'dropped', 'disabled_too_long', 'physics_divergence'.
    info['failure_reason'] = task.failure_reason
    info['reward_terms'] = task.reward_terms
    info['step_count'] = int(task.step_count)
    # The true ||X - G|| (bend: |z(X) - z(G)|) now, m.
    info['goal_distance'] = float(task.step_state.distance)
    # 1_controlled and 1_disabled of the state now.
    info['controlled'] = bool(task.step_state.controlled)
    info['disabled'] = bool(task.step_state.disabled)
    count = curriculum_success_count(task)
    if count is not None:
      info['curriculum_successes'] = count
    return info

  # Called through `VecEnv.env_method` by agents/train.py for checkpoints.

  def get_rng_state(self):
    return self.dm_env.random_state.get_state()

  def set_rng_state(self, state):
    self.dm_env.random_state.set_state(state)

  def get_curriculum_state(self):
    return curriculum_state(self.task)

  def set_curriculum_state(self, state):
    return set_curriculum_state(self.task, state)

  def get_curriculum_success_count(self):
    return curriculum_success_count(self.task)


def make_env(task, task_kwargs=None, environment_kwargs=None,
             max_episode_steps=None, frame_stack=FRAME_STACK,
             render_mode=None, render_kwargs=None):
  """Builds the Gymnasium environment of a suite task (see module doc).

  Args:
    task: one of `suite.TASK_NAMES`.
    task_kwargs: keyword arguments of the task (ablations, curriculum).
    environment_kwargs: keyword arguments of `composer.Environment`.
    max_episode_steps: see `DexDLOEnv`.
    frame_stack: see `DexDLOEnv`.
    render_mode, render_kwargs: passed to Shimmy.
  """
  dm_env = suite.load('dexdlo', task, task_kwargs=task_kwargs,
                      environment_kwargs=environment_kwargs)
  shimmy_env = shimmy.DmControlCompatibilityV0(
      dm_env, render_mode=render_mode, render_kwargs=render_kwargs)
  return DexDLOEnv(shimmy_env, frame_stack=frame_stack,
                   max_episode_steps=max_episode_steps)


class DmEnvPolicy:
  """Runs a Gymnasium-space policy on dm_env TimeSteps of a DexDLO env.

  `policy(timestep)` returns the action in the env's native units (rad),
  keeping the frame stack from the TimeSteps it is shown (restarted at each
  FIRST step) -- the same observation processing as `DexDLOEnv`.
  """

  def __init__(self, dm_env, predict, frame_stack=FRAME_STACK):
    """Args:
      dm_env: the composer environment the TimeSteps come from.
      predict: maps the stacked float32 observation to a normalized action
        in [-1, 1], e.g. `lambda o: model.predict(o, deterministic=True)[0]`.
      frame_stack: as in `DexDLOEnv`.
    """
    spec = dm_env.observation_spec()
    self._names = policy_observation_names(dm_env)
    self._stack = FrameStack(
        sum(int(np.prod(spec[n].shape)) for n in self._names),
        int(frame_stack))
    action_spec = dm_env.action_spec()
    self._low = np.asarray(action_spec.minimum, np.float64)
    self._high = np.asarray(action_spec.maximum, np.float64)
    self._predict = predict

  def __call__(self, timestep):
    frame = flatten_observation(timestep.observation, self._names)
    stacked = (self._stack.reset(frame) if timestep.first()
               else self._stack.push(frame))
    return to_native_action(self._predict(stacked), self._low, self._high)
