r"""Renders episodes of a policy as an MP4, or one frame as a PNG, offscreen.

  python -m agents.render --task=grab_right --policy=random --output=grab.mp4
  python -m agents.render --task=pull --policy=zero --camera=multi \
      --snapshot=pull.png --snapshot_step=40
  python -m agents.render --task=bend --policy=runs/bend/model.zip \
      --episodes=3 --output=bend.mp4

No window and no viewer process: MUJOCO_GL is honoured when set, else EGL
and then OSMesa are tried. With none working the program exits with the
Debian packages to install. A video's frames are counted by a progress bar
when stdout and stderr are terminals (agents.progress).
"""

import os
import time

from absl import app
from absl import flags

from . import pretrained
from . import progress
from dexdlo_suite import rendering

_TASK = flags.DEFINE_string('task', 'grab_right', 'Task name.')
_POLICY = flags.DEFINE_string(
    'policy', 'zero', "'zero' (hold the initial open pose), 'random' "
    '(uniform joint targets) or the path of a trained checkpoint.')
_EPISODES = flags.DEFINE_integer('episodes', 1, 'Episodes in the video.')
_INITIAL_SUCCESSES = flags.DEFINE_integer(
    'initial_successes', None, 'The curriculum level the episodes start at '
    '(the task\'s initial_successes; 1000: full randomization). Default: the '
    'task\'s, 0, where the grab and pull tasks randomize nothing and every '
    'episode is the same.', lower_bound=0)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the environment and of '
                             'the random policy.')
_CAMERA = flags.DEFINE_string(
    'camera', 'front', f'One of {", ".join(rendering.CAMERAS)}; multi tiles '
    'front, top and side.')
_WIDTH = flags.DEFINE_integer('width', 480, 'Frame width, pixels (even).')
_HEIGHT = flags.DEFINE_integer('height', 480, 'Frame height, pixels (even).')
_FPS = flags.DEFINE_float('fps', 30.0, 'Video frame rate; frames are taken '
                          'from the 100 Hz control steps at this rate, so the '
                          'video plays in real time.')
_OUTPUT = flags.DEFINE_string('output', None, 'MP4 file to write.')
_SNAPSHOT = flags.DEFINE_string('snapshot', None, 'PNG file of one frame.')
_SNAPSHOT_STEP = flags.DEFINE_integer(
    'snapshot_step', 0, 'Control steps of the policy before the snapshot.')
_MAX_STEPS = flags.DEFINE_integer(
    'max_steps', None, 'Control steps per episode at most (default: to the '
    "episode's end).")
_SHADOWS = flags.DEFINE_bool('shadows', False, 'Cast shadows (slow in '
                             'software rendering).')
_OVERLAY = flags.DEFINE_bool('overlay', True, 'Draw the status text.')
_PROGRESS_BAR = flags.DEFINE_bool(
    'progress_bar', True, 'Show a progress bar of the video\'s frames (rich, '
    'as training\'s); never drawn unless stdout and stderr are terminals.')
_BENCHMARK_FRAMES = flags.DEFINE_integer(
    'benchmark_frames', 0, 'If > 0: render this many frames of the reset '
    'scene (--camera, --width, --height, --shadows; no physics, no video) '
    'and print the rendering frame rate instead of writing files.')

_BUILTIN_POLICIES = ('zero', 'random')


def _usage(message):
  raise app.UsageError(message)


def _validate_flags(task_names):
  if _TASK.value not in task_names:
    _usage(f'Unknown --task={_TASK.value!r}; valid tasks are '
           f'{", ".join(task_names)}.')
  if _CAMERA.value not in rendering.CAMERAS:
    _usage(f'Unknown --camera={_CAMERA.value!r}; valid cameras are '
           f'{", ".join(rendering.CAMERAS)}.')
  for name, value in (('width', _WIDTH.value), ('height', _HEIGHT.value)):
    if value < rendering.MIN_SIZE or value % 2:
      _usage(f'--{name} must be an even number of pixels >= '
             f'{rendering.MIN_SIZE} (H.264 yuv420p), got {value}.')
  if _BENCHMARK_FRAMES.value < 0:
    _usage(f'--benchmark_frames must be >= 0, got {_BENCHMARK_FRAMES.value}.')
  if (not _OUTPUT.value and not _SNAPSHOT.value
      and not _BENCHMARK_FRAMES.value):
    _usage('Nothing to write: give --output=VIDEO.mp4 and/or '
           '--snapshot=FRAME.png.')
  if _OUTPUT.value and not _OUTPUT.value.lower().endswith('.mp4'):
    _usage(f'--output must be an .mp4 file, got {_OUTPUT.value!r}.')
  if _SNAPSHOT.value and not _SNAPSHOT.value.lower().endswith('.png'):
    _usage(f'--snapshot must be a .png file, got {_SNAPSHOT.value!r}.')
  if _EPISODES.value < 1:
    _usage(f'--episodes must be >= 1, got {_EPISODES.value}.')
  if _SNAPSHOT_STEP.value < 0:
    _usage(f'--snapshot_step must be >= 0, got {_SNAPSHOT_STEP.value}.')
  if _MAX_STEPS.value is not None and _MAX_STEPS.value < 0:
    _usage(f'--max_steps must be >= 0, got {_MAX_STEPS.value}.')
  if not 0 < _FPS.value <= 100:
    _usage(f'--fps must be in (0, 100] (control runs at 100 Hz), got '
           f'{_FPS.value:g}.')
  if _POLICY.value.startswith(pretrained.PREFIX):
    try:
      policy = pretrained.load(_POLICY.value)
    except pretrained.UnknownPolicyError as error:
      _usage(f'--policy={_POLICY.value!r}: {error}')
    if policy.task != _TASK.value:
      _usage(f'--policy={_POLICY.value!r} was trained on {policy.task!r}, '
             f'not --task={_TASK.value!r}.')
  elif (_POLICY.value not in _BUILTIN_POLICIES
        and not os.path.exists(_POLICY.value)):
    _usage(f'--policy={_POLICY.value!r} is neither one of '
           f'{", ".join(_BUILTIN_POLICIES)}, pretrained:<task>, nor an '
           'existing checkpoint path.')


def make_policy(name, env, seed):
  """The policy callable (TimeStep -> joint targets) that --policy names."""
  if name == 'zero':
    return rendering.hold_initial_targets(env)
  if name == 'random':
    return rendering.uniform_random_policy(env, seed)
  if name.startswith(pretrained.PREFIX):
    from dexdlo_suite import gym_env  # pylint: disable=g-import-not-at-top
    return gym_env.DmEnvPolicy(env, pretrained.load(name))
  # pylint: disable=g-import-not-at-top
  from . import common
  from . import episodes
  # pylint: enable=g-import-not-at-top
  try:
    return episodes.policy_from_checkpoint(name, env)
  except common.UsageError as error:
    raise app.UsageError(f'--policy={name!r}: {error}') from error


def benchmark(env, backend):
  """Prints frames per second of `render_frame` on the reset scene."""
  env.reset()
  render = lambda: rendering.render_frame(
      env.physics, _CAMERA.value, _WIDTH.value, _HEIGHT.value, _SHADOWS.value)
  render()  # The first frame also creates the GL context.
  start = time.perf_counter()
  for _ in range(_BENCHMARK_FRAMES.value):
    render()
  fps = _BENCHMARK_FRAMES.value / (time.perf_counter() - start)
  print(f'{fps:.1f} frames/s: MUJOCO_GL={backend}, {_CAMERA.value}, '
        f'{_WIDTH.value}x{_HEIGHT.value}, shadows={_SHADOWS.value}, '
        f'{_BENCHMARK_FRAMES.value} frames.')


def main(argv):
  """Errors end in one line, `Error: ...` (agents.run_main)."""
  if len(argv) > 1:
    _usage(f'Unexpected arguments: {argv[1:]}.')
  # The suite imports MuJoCo only when it loads a task, and MuJoCo reads
  # MUJOCO_GL at import: the flags are checked first, then the backend is
  # chosen, then the task is loaded.
  from dexdlo_suite import suite  # pylint: disable=g-import-not-at-top
  _validate_flags(suite.TASK_NAMES)
  backend = rendering.select_backend()
  rendering.check_environment()  # PYOPENGL_PLATFORM must agree with it.
  task_kwargs = ({} if _INITIAL_SUCCESSES.value is None
                 else {'initial_successes': _INITIAL_SUCCESSES.value})
  env = suite.load('dexdlo', _TASK.value, task_kwargs=task_kwargs,
                   environment_kwargs={'random_state': _SEED.value})
  policy_seed = _SEED.value + 1  # Independent of the environment's draws.
  try:
    if _BENCHMARK_FRAMES.value:
      benchmark(env, backend)
      return
    if _SNAPSHOT.value:
      policy = make_policy(_POLICY.value, env, policy_seed)
      rendering.render_snapshot(
          env, _SNAPSHOT.value, camera=_CAMERA.value, width=_WIDTH.value,
          height=_HEIGHT.value, shadows=_SHADOWS.value,
          overlay=_OVERLAY.value, policy=policy, steps=_SNAPSHOT_STEP.value,
          title=_TASK.value)
      print(f'Wrote {_SNAPSHOT.value} ({_WIDTH.value}x{_HEIGHT.value}, '
            f'{_CAMERA.value}, MUJOCO_GL={backend}).')
    if _OUTPUT.value:
      policy = make_policy(_POLICY.value, env, policy_seed)
      fps = int(_FPS.value) if float(_FPS.value).is_integer() else _FPS.value
      with progress.bar('frames', total=None,
                        enabled=_PROGRESS_BAR.value) as bar:
        result = rendering.render_episodes_video(
            env, policy, _OUTPUT.value, episodes=_EPISODES.value,
            camera=_CAMERA.value, width=_WIDTH.value, height=_HEIGHT.value,
            fps=fps, shadows=_SHADOWS.value, max_steps=_MAX_STEPS.value,
            overlay=_OVERLAY.value, title=_TASK.value, progress=bar.update)
      print(f'Wrote {_OUTPUT.value}: {result["frames"]} frames at {fps} fps, '
            f'{_WIDTH.value}x{_HEIGHT.value}, {_CAMERA.value}, '
            f'MUJOCO_GL={backend}.')
      for index, episode in enumerate(result['episodes']):
        print(f'  episode {index}: {episode["steps"]} steps, return '
              f'{episode["return"]:.2f}, success {episode["success"]}, '
              f'failure {episode["failure"]}, final |X-G| '
              f'{episode["distance"]:.3f} m')
  finally:
    # Free the GL context now: at interpreter exit, dm_control's OSMesa
    # context frees itself after its executor is gone and prints tracebacks.
    env.close()


def run():
  """The `dexdlo-render` console script (setup.py) and `python -m
  agents.render`."""
  from . import run_main  # pylint: disable=g-import-not-at-top
  run_main(main)


if __name__ == '__main__':
  run()
