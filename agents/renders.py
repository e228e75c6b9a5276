"""Rendering episodes of a policy as an MP4, or one frame as a PNG,
offscreen (the library part of `agents.render`).

A `Render` holds what to render: the task, the policy ('zero', 'random',
`pretrained:<task>` or a checkpoint path), the camera and frame size, and
the files to write (`output`, an MP4; `snapshot`, a PNG) or the number of
frames to time (`benchmark_frames`). `check` refuses what cannot be
rendered before the GL backend is started; `run` renders.
"""

import dataclasses
import os
import time
import typing

from dexdlo_suite import gym_env
from dexdlo_suite import rendering
from dexdlo_suite import suite

from . import common
from . import episodes
from . import policies
from . import progress

BUILTIN_POLICIES = ('zero', 'random')


@dataclasses.dataclass(frozen=True)
class Render:
  """What agents.render renders (its flags of the same names say what
  each field is)."""
  task: str
  policy: str
  episodes: int
  initial_successes: typing.Optional[int]
  seed: int
  camera: str
  width: int
  height: int
  fps: float
  output: typing.Optional[str]
  snapshot: typing.Optional[str]
  snapshot_step: int
  max_steps: typing.Optional[int]
  shadows: bool
  overlay: bool
  progress_bar: bool
  benchmark_frames: int

  def check(self):
    """A UsageError, naming the flag, for what cannot be rendered."""
    if self.task not in suite.TASK_NAMES:
      _refuse(f'Unknown --task={self.task!r}; valid tasks are '
              f'{", ".join(suite.TASK_NAMES)}.')
    if self.camera not in rendering.CAMERAS:
      _refuse(f'Unknown --camera={self.camera!r}; valid cameras are '
              f'{", ".join(rendering.CAMERAS)}.')
    for name, value in (('width', self.width), ('height', self.height)):
      if value < rendering.MIN_SIZE or value % 2:
        _refuse(f'--{name} must be an even number of pixels >= '
                f'{rendering.MIN_SIZE} (H.264 yuv420p), got {value}.')
    if self.benchmark_frames < 0:
      _refuse(f'--benchmark_frames must be >= 0, got '
              f'{self.benchmark_frames}.')
    if not self.output and not self.snapshot and not self.benchmark_frames:
      _refuse('Nothing to write: give --output=VIDEO.mp4 and/or '
              '--snapshot=FRAME.png.')
    if self.output and not self.output.lower().endswith('.mp4'):
      _refuse(f'--output must be an .mp4 file, got {self.output!r}.')
    if self.snapshot and not self.snapshot.lower().endswith('.png'):
      _refuse(f'--snapshot must be a .png file, got {self.snapshot!r}.')
    if self.episodes < 1:
      _refuse(f'--episodes must be >= 1, got {self.episodes}.')
    if self.snapshot_step < 0:
      _refuse(f'--snapshot_step must be >= 0, got {self.snapshot_step}.')
    if self.max_steps is not None and self.max_steps < 0:
      _refuse(f'--max_steps must be >= 0, got {self.max_steps}.')
    if not 0 < self.fps <= 100:
      _refuse(f'--fps must be in (0, 100] (control runs at 100 Hz), got '
              f'{self.fps:g}.')
    if self.policy.startswith(policies.PREFIX):
      try:
        policy = policies.load(self.policy)
      except policies.UnknownPolicyError as error:
        _refuse(f'--policy={self.policy!r}: {error}')
      if policy.task != self.task:
        _refuse(f'--policy={self.policy!r} was trained on {policy.task!r}, '
                f'not --task={self.task!r}.')
    elif (self.policy not in BUILTIN_POLICIES
          and not os.path.exists(self.policy)):
      _refuse(f'--policy={self.policy!r} is neither one of '
              f'{", ".join(BUILTIN_POLICIES)}, pretrained:<task>, nor an '
              'existing checkpoint path.')

  def run(self, backend):
    """Renders with the GL backend `backend` (MUJOCO_GL, already chosen)."""
    task_kwargs = ({} if self.initial_successes is None
                   else {'initial_successes': self.initial_successes})
    env = suite.load('dexdlo', self.task, task_kwargs=task_kwargs,
                     environment_kwargs={'random_state': self.seed})
    try:
      if self.benchmark_frames:
        self._benchmark(env, backend)
        return
      if self.snapshot:
        self._snapshot(env, backend)
      if self.output:
        self._video(env, backend)
    finally:
      # Free the GL context now: at interpreter exit, dm_control's OSMesa
      # context frees itself after its executor is gone and prints
      # tracebacks.
      env.close()

  def _policy(self, env):
    """The policy callable (TimeStep -> joint targets) that --policy names,
    seeded independently of the environment's draws."""
    if self.policy == 'zero':
      return rendering.hold_initial_targets(env)
    if self.policy == 'random':
      return rendering.uniform_random_policy(env, self.seed + 1)
    if self.policy.startswith(policies.PREFIX):
      return gym_env.DmEnvPolicy(env, policies.load(self.policy))
    try:
      return episodes.policy_from_checkpoint(self.policy, env)
    except common.UsageError as error:
      raise common.UsageError(f'--policy={self.policy!r}: {error}') from error

  def _snapshot(self, env, backend):
    rendering.render_snapshot(
        env, self.snapshot, camera=self.camera, width=self.width,
        height=self.height, shadows=self.shadows, overlay=self.overlay,
        policy=self._policy(env), steps=self.snapshot_step, title=self.task)
    print(f'Wrote {self.snapshot} ({self.width}x{self.height}, '
          f'{self.camera}, MUJOCO_GL={backend}).')

  def _video(self, env, backend):
    policy = self._policy(env)
    fps = int(self.fps) if float(self.fps).is_integer() else self.fps
    with progress.bar('frames', total=None,
                      enabled=self.progress_bar) as bar:
      result = rendering.render_episodes_video(
          env, policy, self.output, episodes=self.episodes,
          camera=self.camera, width=self.width, height=self.height, fps=fps,
          shadows=self.shadows, max_steps=self.max_steps,
          overlay=self.overlay, title=self.task, progress=bar.update)
    print(f'Wrote {self.output}: {result["frames"]} frames at {fps} fps, '
          f'{self.width}x{self.height}, {self.camera}, MUJOCO_GL={backend}.')
    for index, episode in enumerate(result['episodes']):
      print(f'  episode {index}: {episode["steps"]} steps, return '
            f'{episode["return"]:.2f}, success {episode["success"]}, '
            f'failure {episode["failure"]}, final |X-G| '
            f'{episode["distance"]:.3f} m')

  def _benchmark(self, env, backend):
    """Prints frames per second of `render_frame` on the reset scene."""
    env.reset()
    render = lambda: rendering.render_frame(
        env.physics, self.camera, self.width, self.height, self.shadows)
    render()  # The first frame also creates the GL context.
    start = time.perf_counter()
    for _ in range(self.benchmark_frames):
      render()
    fps = self.benchmark_frames / (time.perf_counter() - start)
    print(f'{fps:.1f} frames/s: MUJOCO_GL={backend}, {self.camera}, '
          f'{self.width}x{self.height}, shadows={self.shadows}, '
          f'{self.benchmark_frames} frames.')


def _refuse(message):
  raise common.UsageError(message)
