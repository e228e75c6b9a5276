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

# First: prepares MuJoCo's GL backend before the imports below load MuJoCo.
from . import binaries

from absl import flags

from dexdlo_suite import rendering

from . import renders

_TASK = flags.DEFINE_string('task', 'grab_right', 'Task name.')
_POLICY = flags.DEFINE_string(
    'policy', 'zero', "'zero' (hold the initial open pose), 'random' "
    '(uniform joint targets) or the path of a trained checkpoint.')
_EPISODES = binaries.define_episodes(1, 'in the video')
_INITIAL_SUCCESSES = binaries.define_initial_successes(
    'the task\'s, 0, where the grab and pull tasks randomize nothing and '
    'every episode is the same')
_SEED = binaries.define_seed('the environment and of the random policy')
_CAMERA = flags.DEFINE_string(
    'camera', 'front', f'One of {", ".join(rendering.CAMERAS)}; multi tiles '
    'front, top and side.')
_WIDTH = flags.DEFINE_integer('width', 480, 'Frame width, pixels (even).')
_HEIGHT = flags.DEFINE_integer('height', 480, 'Frame height, pixels (even).')
_FPS = flags.DEFINE_float('fps', 30.0, 'Video frame rate; frames are taken '
                          'from the 100 Hz control steps at this rate, so the '
                          'video plays in real time.')
_OUTPUT = binaries.define_output(None, 'MP4 file to write.')
_SNAPSHOT = flags.DEFINE_string('snapshot', None, 'PNG file of one frame.')
_SNAPSHOT_STEP = flags.DEFINE_integer(
    'snapshot_step', 0, 'Control steps of the policy before the snapshot.')
_MAX_STEPS = flags.DEFINE_integer(
    'max_steps', None, 'Control steps per episode at most (default: to the '
    "episode's end).")
_SHADOWS = flags.DEFINE_bool('shadows', False, 'Cast shadows (slow in '
                             'software rendering).')
_OVERLAY = flags.DEFINE_bool('overlay', True, 'Draw the status text.')
_PROGRESS_BAR = binaries.define_progress_bar('the video\'s frames')
_BENCHMARK_FRAMES = flags.DEFINE_integer(
    'benchmark_frames', 0, 'If > 0: render this many frames of the reset '
    'scene (--camera, --width, --height, --shadows; no physics, no video) '
    'and print the rendering frame rate instead of writing files.')


def main(argv):
  """Errors end in one line, `Error: ...` (binaries.run_main)."""
  del argv  # run_main refuses arguments that are not flags.
  render = renders.Render(
      task=_TASK.value, policy=_POLICY.value, episodes=_EPISODES.value,
      initial_successes=_INITIAL_SUCCESSES.value, seed=_SEED.value,
      camera=_CAMERA.value, width=_WIDTH.value, height=_HEIGHT.value,
      fps=_FPS.value, output=_OUTPUT.value, snapshot=_SNAPSHOT.value,
      snapshot_step=_SNAPSHOT_STEP.value, max_steps=_MAX_STEPS.value,
      shadows=_SHADOWS.value, overlay=_OVERLAY.value,
      progress_bar=_PROGRESS_BAR.value,
      benchmark_frames=_BENCHMARK_FRAMES.value)
  render.check()
  render.run(binaries.offscreen_backend())


def run():
  """The `dexdlo-render` console script (setup.py) and `python -m
  agents.render`."""
  binaries.run_main(main)


if __name__ == '__main__':
  run()
