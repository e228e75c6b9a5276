"""Offscreen rendering of DexDLO episodes: MP4 videos and PNG snapshots.

No window and no viewer: frames come from dm_control's offscreen renderer
(`physics.render`) through EGL (GPU or Mesa) or OSMesa (software). MuJoCo
reads `MUJOCO_GL` once, when it is first imported, so a program calls
`select_backend()` before it imports mujoco, dm_control or the suite:

  from dexdlo_suite import rendering
  rendering.select_backend()  # Honours MUJOCO_GL; else egl, then osmesa.
  from dexdlo_suite import suite
  env = suite.load('dexdlo', 'grab_right', environment_kwargs={'random_state': 0})
  info = rendering.render_episode_video(env, policy, 'grab_right.mp4')

This module imports neither mujoco nor dm_control itself, so importing it
never fixes the backend. `import dexdlo_suite` has already made a first,
cheap choice when MUJOCO_GL was unset and there is no display (the package
doc); `select_backend` still checks it with a real context, and may replace
it, because the user did not choose it.

What a frame shows: the goal G (the task's green goal marker), the
controlled keypoint X (its capsule recoloured), and, with `overlay`, the
task, control step, ||X - G||, controlled/disabled state, cumulative reward
and success. Shadows are off by default: with software rendering they cost
more than the rest of the frame (BUILD_NOTES.md "Rendering" has the
measurements).
"""

import os
import subprocess
import sys

import numpy as np

import dexdlo_suite

BACKENDS = dexdlo_suite.GL_BACKENDS  # Tried in this order.
# The Debian packages that provide each backend's libraries.
DEBIAN_PACKAGES = {
    'egl': 'libegl1 libopengl0 libgl1-mesa-dri',
    'osmesa': 'libosmesa6',
}
# Named cameras of assets/arena.xml: front (the default) is close on the
# hand and the part of the DLO it works on, wide shows the whole scene.
SINGLE_CAMERAS = ('front', 'wide', 'top', 'side')
MULTI_CAMERA = 'multi'  # MULTI_TILES tiled 2x2 with an info panel.
MULTI_TILES = ('front', 'top', 'side')
CAMERAS = SINGLE_CAMERAS + (MULTI_CAMERA,)

# Colour of X's capsule: magenta stands out from the orange DLO, the green
# goal and the grey hand.
HIGHLIGHT_RGBA = (0.95, 0.1, 0.85, 1.0)
MIN_SIZE = 16  # pixels; smaller frames cannot hold the overlay.
_PANEL_COLOUR = (24, 28, 34)
_TEXT_COLOUR = (240, 240, 240)
_PROBE_TIMEOUT = 60  # s; a software context starts in about a second.
_PROBE_SCRIPT = ('import mujoco\n'
                 'context = mujoco.GLContext(16, 16)\n'
                 'context.make_current()\n'
                 'context.free()\n')


class RenderBackendError(RuntimeError):
  """No OpenGL backend for offscreen rendering works on this machine."""


def _install_hint():
  return ('Install the libraries of one backend: for EGL (GPU or Mesa) '
          f'`sudo apt-get install {DEBIAN_PACKAGES["egl"]}`, for OSMesa '
          f'(software) `sudo apt-get install {DEBIAN_PACKAGES["osmesa"]}`; '
          'then run with MUJOCO_GL=egl or MUJOCO_GL=osmesa.')


def backend_error_message(attempts):
  """The message for no working backend; `attempts` maps backend -> why."""
  tried = '; '.join(f'MUJOCO_GL={name}: {why}' for name, why in attempts.items())
  return (f'No OpenGL backend for offscreen rendering works ({tried}). '
          + _install_hint())


# The MUJOCO_GL values dm_control accepts (dm_control/_render/__init__.py;
# MuJoCo accepts them too): any other value fails their first import.
MUJOCO_GL_VALUES = ('', '0', '1', 'disable', 'disabled', 'enable', 'enabled',
                    'false', 'off', 'on', 'true', 'glfw') + BACKENDS


def environment_error(environ=None):
  """Why the first import of MuJoCo or dm_control would fail with the
  MUJOCO_GL and PYOPENGL_PLATFORM of `environ` (default: os.environ), or ''.

  Both read the two variables once, at import, and raise there: MUJOCO_GL
  must be one of `MUJOCO_GL_VALUES`, and an offscreen backend refuses a
  PYOPENGL_PLATFORM set to another platform. No GL library is loaded here.
  """
  environ = os.environ if environ is None else environ
  backend = environ.get('MUJOCO_GL')
  if backend is None:
    return ''
  if backend not in MUJOCO_GL_VALUES:
    return (f'MUJOCO_GL={backend}: not a value MuJoCo and dm_control accept '
            f'(offscreen: {" or ".join(BACKENDS)})')
  platform = environ.get('PYOPENGL_PLATFORM')
  if backend in BACKENDS and platform and platform != backend:
    return (f'MUJOCO_GL={backend} with PYOPENGL_PLATFORM={platform}: '
            f'PYOPENGL_PLATFORM must be unset or {backend}')
  return ''


def check_environment(environ=None):
  """Raises RenderBackendError, naming the Debian packages, when
  `environment_error` finds MUJOCO_GL or PYOPENGL_PLATFORM unusable: a
  clear message before MuJoCo's or dm_control's import fails with a
  traceback. Run it before they are imported, and again after
  `select_backend`, which may set MUJOCO_GL."""
  why = environment_error(environ)
  if why:
    raise RenderBackendError(
        f'MuJoCo cannot start its OpenGL backend ({why}). {_install_hint()}')


def probe_backend(name):
  """Whether an OpenGL context of backend `name` can be made: returns
  (True, '') or (False, reason). Runs in a subprocess, because a process
  fixes its backend when it first imports mujoco; a backend whose library
  does not load (the package's check) fails without one."""
  if name in dexdlo_suite.GL_LIBRARIES:
    missing = dexdlo_suite.gl_library_error(name)
    if missing:
      return False, missing
  env = dict(os.environ, MUJOCO_GL=name)
  env.pop('PYOPENGL_PLATFORM', None)  # mujoco sets it from MUJOCO_GL.
  try:
    result = subprocess.run([sys.executable, '-c', _PROBE_SCRIPT], env=env,
                            capture_output=True, text=True,
                            timeout=_PROBE_TIMEOUT, check=False)
  except subprocess.TimeoutExpired:
    return False, f'no context within {_PROBE_TIMEOUT} s'
  if result.returncode == 0:
    return True, ''
  lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
  return False, lines[-1].strip() if lines else f'exit {result.returncode}'


def select_backend(candidates=BACKENDS):
  """Sets MUJOCO_GL to a working offscreen backend and returns its name.

  A MUJOCO_GL the user set is honoured (and checked); otherwise the
  `candidates` are tried in order. The value `import dexdlo_suite` chose
  when MUJOCO_GL was unset (the package doc) is a first guess, not the
  user's: it is replaced like an unset one while mujoco is not imported.
  Must run before mujoco is imported.

  Raises:
    RenderBackendError: no backend works; the message names the Debian
      packages to install.
    RuntimeError: mujoco was imported before and MUJOCO_GL is unset, so
      the backend can no longer be chosen.
  """
  requested = os.environ.get('MUJOCO_GL')
  imported = 'mujoco' in sys.modules
  if requested and (requested != dexdlo_suite.AUTO_GL_BACKEND or imported):
    candidates = (requested,)  # The user's, or one mujoco has already read.
  elif imported:
    raise RuntimeError(
        'select_backend() must run before mujoco is imported (MuJoCo reads '
        'MUJOCO_GL once, at import); or set MUJOCO_GL=egl or '
        'MUJOCO_GL=osmesa in the environment.')
  attempts = {}
  for name in candidates:
    works, why = probe_backend(name)
    if works:
      os.environ['MUJOCO_GL'] = name
      return name
    attempts[name] = why
  raise RenderBackendError(backend_error_message(attempts))


def _render_view(physics, camera, width, height, shadows):
  try:
    return physics.render(height=height, width=width, camera_id=camera,
                          render_flag_overrides={'shadow': bool(shadows)})
  except (ValueError, KeyError):  # Bad size or camera: the caller's error.
    raise
  except Exception as error:  # pylint: disable=broad-except
    # A context that cannot be made surfaces here, as whatever the GL
    # binding raises (ImportError, RuntimeError, OpenGL errors).
    backend = os.environ.get('MUJOCO_GL', 'unset')
    raise RenderBackendError(backend_error_message(
        {backend: f'{type(error).__name__}: {error}'})) from error


def render_frame(physics, camera='front', width=480, height=480,
                 shadows=False, overlay_lines=None):
  """One RGB frame, (height, width, 3) uint8.

  Args:
    physics: a dm_control Physics of a DexDLO task.
    camera: one of `CAMERAS`; 'multi' tiles front, top and side 2x2, and
      the fourth tile holds the overlay text.
    width, height: frame size, pixels.
    shadows: whether the key light casts shadows (costly in software).
    overlay_lines: text lines drawn on the frame, or None for no text.
  """
  check_size(physics, width, height)
  if camera not in CAMERAS:
    raise ValueError(f'Unknown camera {camera!r}; valid cameras are '
                     f'{", ".join(CAMERAS)}.')
  if camera != MULTI_CAMERA:
    frame = np.ascontiguousarray(
        _render_view(physics, camera, width, height, shadows))
    if overlay_lines:
      frame = draw_text(frame, overlay_lines, panel=False)
    return frame
  tile_width, tile_height = width // 2, height // 2
  frame = np.empty((height, width, 3), np.uint8)
  frame[:] = _PANEL_COLOUR
  for index, view in enumerate(MULTI_TILES):
    row, column = divmod(index, 2)
    frame[row * tile_height:(row + 1) * tile_height,
          column * tile_width:(column + 1) * tile_width] = _render_view(
              physics, view, tile_width, tile_height, shadows)
  if overlay_lines:
    panel = frame[tile_height:, tile_width:]
    frame[tile_height:, tile_width:] = draw_text(panel, overlay_lines,
                                                 panel=True)
  return frame


def check_size(physics, width, height):
  """Raises ValueError unless the frame size fits the offscreen buffer."""
  max_width = int(physics.model.vis.global_.offwidth)
  max_height = int(physics.model.vis.global_.offheight)
  for label, value, largest in (('width', width, max_width),
                                ('height', height, max_height)):
    if not isinstance(value, (int, np.integer)) or not (
        MIN_SIZE <= value <= largest):
      raise ValueError(
          f'Frame {label} must be an integer from {MIN_SIZE} to {largest} '
          f'pixels (the offscreen buffer of assets/arena.xml), got {value!r}.')


def draw_text(frame, lines, panel=False):
  """Draws text lines on a frame (on a translucent box unless `panel`)."""
  from PIL import Image, ImageDraw, ImageFont  # pylint: disable=g-import-not-at-top
  height, width = frame.shape[:2]
  size = max(8, min(height // 9, width // 15) if panel
             else min(height // 26, width // 22))
  font = ImageFont.load_default(size=size)
  image = Image.fromarray(np.ascontiguousarray(frame))
  draw = ImageDraw.Draw(image, 'RGBA')
  margin, spacing = max(2, size // 3), max(1, size // 4)
  text = '\n'.join(lines)
  left, top, right, bottom = draw.multiline_textbbox(
      (margin, margin), text, font=font, spacing=spacing)
  if not panel:
    draw.rectangle((left - margin // 2, top - margin // 2,
                    right + margin // 2, bottom + margin // 2),
                   fill=(0, 0, 0, 140))
  draw.multiline_text((margin, margin), text, font=font, spacing=spacing,
                      fill=_TEXT_COLOUR)
  return np.asarray(image)


def status_lines(task, title, cumulative_reward):
  """The overlay: task, step, ||X - G||, states, return and success."""
  state = task.step_state
  flags = [name for name, on in (('controlled', state.controlled),
                                 ('disabled', state.disabled)) if on]
  outcome = ('success' if task.success else
             'failure' if task.failure else 'running')
  return [
      f'{title}  step {task.step_count}',
      f'|X-G| {100 * state.distance:.1f} cm (d {100 * task.config.success_distance:.0f})',
      f'state {"+".join(flags) if flags else "free"}',
      f'return {cumulative_reward:.2f}  {outcome}',
  ]


def _task_title(task):
  return f'{type(task).__name__} X=P{task.config.controlled_keypoint}'


class _Highlight:
  """Recolours X's capsule while rendering; restores it on exit. Geom
  colours are visual only: the physics is unchanged."""

  def __init__(self, physics, task):
    capsule = task.dlo.capsules[task.config.controlled_keypoint]
    self._binding = physics.bind(capsule)
    self._saved = np.array(self._binding.rgba)

  def __enter__(self):
    self._binding.rgba = HIGHLIGHT_RGBA
    return self

  def __exit__(self, *exc_info):
    self._binding.rgba = self._saved


def frame_steps(num_steps, control_timestep, fps):
  """Control steps (0 = the reset) at which frames are taken so that a
  video at `fps` plays in real time: frame k is the first step at or after
  time k / fps. Fractional timing accumulates: at 100 Hz and 30 fps the
  steps are 0, 4, 7, 10, 14, ..."""
  check_fps(fps, control_timestep)
  steps = []
  while _frame_step(len(steps), fps, control_timestep) <= num_steps:
    steps.append(_frame_step(len(steps), fps, control_timestep))
  return steps


def _frame_step(index, fps, control_timestep):
  """The control step of frame `index`: the first at or after index / fps s
  (the tolerance keeps exact multiples, e.g. 3 frames at 100/30 steps each,
  on their step despite rounding)."""
  return int(np.ceil(index / (fps * control_timestep) - 1e-9))


def check_fps(fps, control_timestep):
  rate = 1.0 / control_timestep
  if not isinstance(fps, (int, float, np.number)) or not 0 < fps <= rate + 1e-9:
    raise ValueError(f'fps must be in (0, {rate:g}] (one frame per control '
                     f'step at most; control runs at {rate:g} Hz), got {fps!r}.')


def _check_even(width, height):
  if width % 2 or height % 2:
    raise ValueError(f'H.264 with yuv420p needs an even width and height, got '
                     f'{width}x{height}.')


class _Recorder:
  """Runs episodes of a policy and collects frames at the video rate."""

  def __init__(self, env, camera, width, height, fps, shadows, overlay,
               title):
    self._env = env
    self._camera = camera
    self._width, self._height = width, height
    self._fps = fps
    self._shadows = shadows
    self._overlay = overlay
    self._title = title or _task_title(env.task)

  def frame(self, cumulative_reward):
    task = self._env.task
    lines = (status_lines(task, self._title, cumulative_reward)
             if self._overlay else None)
    with _Highlight(self._env.physics, task):
      return render_frame(self._env.physics, self._camera, self._width,
                          self._height, self._shadows, lines)

  def run_episode(self, policy, emit, max_steps=None):
    """Resets, runs `policy` to the episode's end (or `max_steps`) and
    calls `emit(frame)` at the video rate. Returns the episode's summary."""
    time_step = self._env.reset()
    check_size(self._env.physics, self._width, self._height)
    control_timestep = self._env.control_timestep()
    total, steps, frames = 0.0, 0, 0
    while True:
      if steps == _frame_step(frames, self._fps, control_timestep):
        emit(self.frame(total))
        frames += 1
      if time_step.last() or (max_steps is not None and steps >= max_steps):
        break
      time_step = self._env.step(policy(time_step))
      steps += 1
      total += float(time_step.reward or 0.0)
    task = self._env.task
    return dict(frames=frames, steps=steps, success=bool(task.success),
                failure=bool(task.failure), distance=float(task.step_state.distance),
                **{'return': total})


def render_episodes_video(env, policy, path, episodes=1, camera='front',
                          width=480, height=480, fps=30, shadows=False,
                          max_steps=None, overlay=True, title=None,
                          progress=None):
  """Renders `episodes` consecutive episodes into one MP4 (H.264, yuv420p).

  `progress`, if given, is called as `progress(frames_done, frames_total)`
  after each frame is written and at each episode's end. `frames_total`
  counts every episode as running to its step limit (or `max_steps`) and
  drops by the frames an episode did not need when it ends early, so it is
  exact once the last episode ends.

  Returns a dict: frames, fps, width, height, path, and `episodes` (one
  dict per episode: frames, steps, success, failure, distance, return).
  """
  import imageio_ffmpeg  # pylint: disable=g-import-not-at-top
  if camera not in CAMERAS:
    raise ValueError(f'Unknown camera {camera!r}; valid cameras are '
                     f'{", ".join(CAMERAS)}.')
  check_size(env.physics, width, height)
  _check_even(width, height)
  check_fps(fps, env.control_timestep())
  if not isinstance(episodes, int) or episodes < 1:
    raise ValueError(f'episodes must be a positive integer, got {episodes!r}.')
  if max_steps is not None and (not isinstance(max_steps, int) or max_steps < 0):
    raise ValueError(f'max_steps must be None or a non-negative integer, got '
                     f'{max_steps!r}.')
  directory = os.path.dirname(os.path.abspath(path))
  os.makedirs(directory, exist_ok=True)
  recorder = _Recorder(env, camera, width, height, fps, shadows, overlay, title)
  writer = imageio_ffmpeg.write_frames(
      path, (width, height), fps=fps, codec='libx264', pix_fmt_out='yuv420p',
      macro_block_size=1, quality=5, ffmpeg_log_level='error',
      # +faststart: the index first, so browsers start playing at once.
      output_params=['-movflags', '+faststart'])
  writer.send(None)  # Starts ffmpeg.
  limit = env.task.config.episode_steps
  if max_steps is not None:
    limit = min(limit, max_steps)
  frames_per_episode = len(frame_steps(limit, env.control_timestep(), fps))
  count = dict(done=0, total=episodes * frames_per_episode)

  def emit(frame):
    writer.send(frame)
    count['done'] += 1
    if progress is not None:
      progress(count['done'], count['total'])

  summaries = []
  try:
    for _ in range(episodes):
      summaries.append(recorder.run_episode(policy, emit, max_steps))
      count['total'] -= frames_per_episode - summaries[-1]['frames']
      if progress is not None:
        progress(count['done'], count['total'])
  finally:
    writer.close()
  return dict(path=path, fps=fps, width=width, height=height,
              frames=sum(s['frames'] for s in summaries), episodes=summaries)


def render_episode_video(env, policy, path, camera='front', width=480,
                         height=480, fps=30, shadows=False, max_steps=None,
                         overlay=True, title=None, progress=None):
  """Runs one episode of `policy` in `env` and writes it as an MP4.

  Args:
    env: a composer Environment from `dexdlo_suite.suite.load`.
    policy: callable, dm_env TimeStep -> action (joint targets, rad).
    path: the MP4 file to write.
    camera: one of `CAMERAS`.
    width, height: frame size, pixels (even, for H.264 yuv420p).
    fps: frame rate; frames are taken from the 100 Hz control steps at this
      rate, so the video plays in real time.
    shadows: whether the key light casts shadows.
    max_steps: stop after this many control steps (None: the episode's end).
    overlay: draw the status text.
    title: overlay's task label (default: the task class and X).
    progress: called as `progress(frames_done, frames_total)`; see
      `render_episodes_video`.

  Returns:
    dict with frames, fps, width, height, steps, success, failure,
    distance (final ||X - G||, m) and return (sum of rewards).
  """
  result = render_episodes_video(
      env, policy, path, episodes=1, camera=camera, width=width,
      height=height, fps=fps, shadows=shadows, max_steps=max_steps,
      overlay=overlay, title=title, progress=progress)
  episode = result.pop('episodes')[0]
  episode.pop('frames')
  result.update(episode)
  return result


def render_snapshot(env, path, camera='front', width=480, height=480,
                    shadows=False, overlay=True, policy=None, steps=0,
                    title=None):
  """Resets `env`, runs `policy` for `steps` control steps (no policy: hold
  the initial targets) and writes one PNG frame. Returns the frame."""
  from PIL import Image  # pylint: disable=g-import-not-at-top
  if not isinstance(steps, int) or steps < 0:
    raise ValueError(f'steps must be a non-negative integer, got {steps!r}.')
  time_step = env.reset()
  policy = policy or hold_initial_targets(env)
  total = 0.0
  for _ in range(steps):
    if time_step.last():
      break
    time_step = env.step(policy(time_step))
    total += float(time_step.reward or 0.0)
  recorder = _Recorder(env, camera, width, height, 1, shadows, overlay, title)
  frame = recorder.frame(total)
  directory = os.path.dirname(os.path.abspath(path))
  os.makedirs(directory, exist_ok=True)
  Image.fromarray(frame).save(path, optimize=True)
  return frame


def hold_initial_targets(env):
  """The 'zero' policy: all-zero joint targets clipped to the ranges (the
  initial, open pose)."""
  spec = env.action_spec()
  action = np.clip(np.zeros(spec.shape), spec.minimum, spec.maximum)
  return lambda time_step: action


def uniform_random_policy(env, seed):
  """Joint targets drawn uniformly from the control ranges each step."""
  spec = env.action_spec()
  random_state = np.random.RandomState(seed)
  return lambda time_step: random_state.uniform(spec.minimum, spec.maximum)
