"""Offscreen rendering: MP4 videos, PNG snapshots, goal marker, highlight,
overlay, backend selection and its error message.

Tests that draw pixels are skipped, with the reason, only where the backend
in MUJOCO_GL (egl when unset, see conftest.py) cannot make a GL context.
"""

import os
import subprocess
import sys

import imageio_ffmpeg
import numpy as np
from PIL import Image
import pytest

from dexdlo_suite import rendering
# Needs no GL (dm_control loads it at the first render): an error here is a
# bug, which fails the module rather than skipping its pixel tests.
from dexdlo_suite import suite

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_BACKEND = os.environ.get('MUJOCO_GL', 'egl')
_GL_WORKS, _GL_WHY = rendering.probe_backend(_BACKEND)
needs_gl = pytest.mark.skipif(
    not _GL_WORKS,
    reason=f'no OpenGL context with MUJOCO_GL={_BACKEND} ({_GL_WHY}); '
    f'install {rendering.DEBIAN_PACKAGES["egl"]} (EGL) or '
    f'{rendering.DEBIAN_PACKAGES["osmesa"]} (MUJOCO_GL=osmesa)')
if not _GL_WORKS:
  print(f'test_render: skipping pixel tests: {needs_gl.kwargs["reason"]}',
        file=sys.stderr)

SMALL = 96  # pixels: most tests render tiny frames to stay fast.
MAGENTA_RGB = np.array(rendering.HIGHLIGHT_RGBA[:3]) * 255


@pytest.fixture(name='make_env')
def _make_env():
  envs = []

  def make(task, seed=0):
    env = suite.load('dexdlo', task, environment_kwargs={'random_state': seed})
    envs.append(env)
    return env

  yield make
  for env in envs:
    env.close()


def _read_video(path):
  reader = imageio_ffmpeg.read_frames(path)
  meta = next(reader)
  width, height = meta['size']
  frames = [np.frombuffer(raw, np.uint8).reshape(height, width, 3)
            for raw in reader]
  return meta, frames


# --- Frame timing: pure. ---


def test_frame_steps_play_in_real_time():
  # 100 Hz control, 30 fps: frame k is the first step at or after k / 30 s.
  steps = rendering.frame_steps(100, 0.01, 30)
  assert steps[:5] == [0, 4, 7, 10, 14]
  assert len(steps) == 31  # t = 0 and 30 frames over 1 s.
  times = np.array(steps) * 0.01
  assert np.all(np.abs(times - np.arange(31) / 30) < 0.01)
  assert rendering.frame_steps(5, 0.01, 100) == [0, 1, 2, 3, 4, 5]


@pytest.mark.parametrize('fps', [0, -5, 101])
def test_bad_fps_is_refused(fps):
  with pytest.raises(ValueError, match='fps must be in'):
    rendering.frame_steps(10, 0.01, fps)


# --- Backend selection and the missing-backend message: no GL needed. ---


def test_probe_reports_a_bogus_backend():
  works, why = rendering.probe_backend('no_such_backend')
  assert not works
  assert 'no_such_backend' in why


def test_select_backend_names_the_packages(monkeypatch):
  monkeypatch.setenv('MUJOCO_GL', 'no_such_backend')
  with pytest.raises(rendering.RenderBackendError) as error:
    rendering.select_backend()
  message = str(error.value)
  assert 'libegl1 libopengl0 libgl1-mesa-dri' in message
  assert 'libosmesa6' in message
  assert 'MUJOCO_GL=no_such_backend' in message


def test_select_backend_tries_candidates_in_order():
  # A fresh interpreter with MUJOCO_GL unset: every candidate is probed.
  script = ('from dexdlo_suite import rendering\n'
            'try:\n'
            '  rendering.select_backend(candidates=("bogus_a", "bogus_b"))\n'
            'except rendering.RenderBackendError as error:\n'
            '  print(error)\n')
  env = {k: v for k, v in os.environ.items() if k != 'MUJOCO_GL'}
  env['PYTHONPATH'] = _REPO
  result = subprocess.run([sys.executable, '-c', script], env=env, cwd=_REPO,
                          capture_output=True, text=True, timeout=120,
                          check=True)
  assert 'MUJOCO_GL=bogus_a' in result.stdout
  assert 'MUJOCO_GL=bogus_b' in result.stdout
  assert 'libosmesa6' in result.stdout


def test_binary_without_backend_exits_with_message(tmp_path):
  env = dict(os.environ, MUJOCO_GL='no_such_backend', PYTHONPATH=_REPO)
  result = subprocess.run(
      [sys.executable, '-m', 'agents.render', '--task=grab_right',
       f'--snapshot={tmp_path / "frame.png"}'],
      env=env, cwd=_REPO, capture_output=True, text=True, timeout=120,
      check=False)
  assert result.returncode != 0
  assert 'libegl1 libopengl0 libgl1-mesa-dri' in result.stderr
  assert 'libosmesa6' in result.stderr
  assert 'Traceback' not in result.stderr
  assert not (tmp_path / 'frame.png').exists()


# --- Videos. ---


@needs_gl
@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_video_has_the_requested_frames_size_and_fps(task, make_env, tmp_path):
  env = make_env(task)
  path = str(tmp_path / f'{task}.mp4')
  steps, fps = 10, 30
  policy = rendering.uniform_random_policy(env, seed=1)
  info = rendering.render_episode_video(
      env, policy, path, width=SMALL, height=SMALL + 32, fps=fps,
      max_steps=steps, overlay=False)
  expected_frames = len(rendering.frame_steps(steps, env.control_timestep(),
                                              fps))
  assert expected_frames == 4  # t = 0, 1/30, 2/30 and 3/30 s.
  assert info['frames'] == expected_frames
  assert info['steps'] == steps
  assert (info['width'], info['height'], info['fps']) == (SMALL, SMALL + 32,
                                                          fps)
  meta, frames = _read_video(path)
  assert meta['codec'] == 'h264'
  assert meta['pix_fmt'].startswith('yuv420p')
  assert meta['size'] == (SMALL, SMALL + 32)
  assert meta['fps'] == fps
  assert len(frames) == expected_frames
  for frame in frames:
    assert frame.std() > 10, 'blank frame'
  # The hand and the DLO move between the first and the last frame.
  change = np.abs(frames[-1].astype(float) - frames[0]).mean()
  assert change > 0.5


@needs_gl
def test_frames_are_taken_at_the_video_rate(make_env, tmp_path, monkeypatch):
  env = make_env('grab_right')
  captured_at = []

  def fake_render_frame(physics, camera, width, height, shadows, lines):
    del physics, camera, shadows, lines
    captured_at.append(env.task.step_count)
    return np.full((height, width, 3), 128, np.uint8)

  monkeypatch.setattr(rendering, 'render_frame', fake_render_frame)
  info = rendering.render_episode_video(
      env, rendering.hold_initial_targets(env), str(tmp_path / 'v.mp4'),
      width=32, height=32, fps=30, max_steps=20)
  # 100 Hz control, 30 fps: one frame every 3 1/3 steps, rounded up.
  assert captured_at == [0, 4, 7, 10, 14, 17, 20]
  assert info['frames'] == 7 and info['steps'] == 20


@needs_gl
def test_episode_runs_to_its_end_and_reports_it(make_env, tmp_path):
  env = make_env('bend')
  zero = rendering.hold_initial_targets(env)
  info = rendering.render_episode_video(
      env, zero, str(tmp_path / 'bend.mp4'), width=32, height=32, fps=10,
      max_steps=None, overlay=False)
  # Without max_steps the episode runs until the task ends it.
  assert env.task.step_count == info['steps']
  assert (env.task.success or env.task.failure
          or info['steps'] == env.task.config.episode_steps)
  assert info['success'] == env.task.success
  assert info['frames'] == len(rendering.frame_steps(info['steps'], 0.01, 10))


@needs_gl
def test_bad_video_arguments_are_refused(make_env, tmp_path):
  env = make_env('grab_right')
  zero = rendering.hold_initial_targets(env)
  path = str(tmp_path / 'x.mp4')
  with pytest.raises(ValueError, match='valid cameras are front, wide, top, side'):
    rendering.render_episode_video(env, zero, path, camera='fisheye')
  with pytest.raises(ValueError, match='even width and height'):
    rendering.render_episode_video(env, zero, path, width=97, height=96)
  with pytest.raises(ValueError, match='width must be an integer from'):
    rendering.render_episode_video(env, zero, path, width=4096, height=96)
  with pytest.raises(ValueError, match='fps must be in'):
    rendering.render_episode_video(env, zero, path, width=96, height=96,
                                   fps=500)
  assert not os.path.exists(path)


# --- What a frame shows. ---


def _goal_pixel(physics, camera, width, height, point):
  from dm_control.mujoco import engine  # pylint: disable=g-import-not-at-top
  matrix = engine.Camera(physics, height, width, camera).matrix
  u, v, w = matrix @ np.append(point, 1.0)
  return u / w, v / w


def _in_view(physics, camera, point, size=100, margin=2):
  u, v = _goal_pixel(physics, camera, size, size, point)
  return margin <= u <= size - margin and margin <= v <= size - margin


@needs_gl
@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_cameras_frame_x_goal_hand_and_props(task, make_env):
  env = make_env(task)
  for _ in range(2):
    env.reset()
    physics, task_instance = env.physics, env.task
    x = task_instance.step_state.keypoints[
        task_instance.config.controlled_keypoint]
    for camera in ('wide', 'top'):
      for label, point in (('X', x), ('G', task_instance.goal),
                           ('palm', task_instance.step_state.palm)):
        assert _in_view(physics, camera, point), f'{label} not in {camera}'
    if task == 'pull':
      for prop in (task_instance.pulley.string_site,
                   task_instance.weight.hook_site):
        for camera in ('top', 'side'):
          assert _in_view(physics, camera, physics.bind(prop).xpos), camera


# --- The default camera frames the manipulation (assets/arena.xml). ---

FRAME = 120  # pixels, square, as the README's pictures and the default video.
HAND_SHARE = 1 / 3  # of the frame's width, at least: the palm and fingertips.
SETTLE_STEPS = 30  # control steps: the DLO starts 10 cm up and lands by then.


def _project(physics, camera, points, size=FRAME):
  """Pixel (u, v) of world points, with the camera's intrinsics and
  extrinsics; asserts they are in front of it."""
  from dm_control.mujoco import engine  # pylint: disable=g-import-not-at-top
  matrix = engine.Camera(physics, size, size, camera).matrix
  u, v, w = (np.hstack([points, np.ones((len(points), 1))]) @ matrix.T).T
  assert np.all(w < 0), 'a point behind the camera'  # dm_control's sign.
  return np.stack([u / w, v / w], axis=1)


def _inside(pixels, size=FRAME, margin=1):
  return bool(np.all((pixels >= margin) & (pixels <= size - margin)))


@needs_gl
@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_front_camera_frames_hand_goal_and_x(task):
  """At every randomization level: the palm and fingertip sites span at
  least a third of the width, inside the frame, and G is in view. X is in
  view once the DLO has fallen onto the hand, when it starts on the -y
  side, where the camera looks (every task but grab_left, whose X starts
  beneath the camera: `wide` shows it)."""
  for initial_successes in (0, 1000):
    env = suite.load('dexdlo', task,
                     task_kwargs={'initial_successes': initial_successes},
                     environment_kwargs={'random_state': 0})
    zero = rendering.hold_initial_targets(env)(None)
    try:
      for _ in range(3):
        env.reset()
        physics, state = env.physics, env.task.step_state
        hand = _project(physics, 'front',
                        np.vstack([state.palm[None], state.fingertips]))
        assert _inside(hand), hand
        span = hand[:, 0].max() - hand[:, 0].min()
        assert span >= HAND_SHARE * FRAME, (span, initial_successes)
        goal = _project(physics, 'front', env.task.goal[None])
        assert _inside(goal), (goal, initial_successes)
        keypoint = env.task.config.controlled_keypoint
        if state.keypoints[keypoint][1] > state.palm[1]:
          continue
        for _ in range(SETTLE_STEPS):
          if env.step(zero).last():
            break
        x = env.task.step_state.keypoints[keypoint]
        assert _inside(_project(physics, 'front', x[None])), x
    finally:
      env.close()


def _segmentation(physics, camera, size=FRAME):
  import mujoco  # pylint: disable=g-import-not-at-top
  seg = physics.render(size, size, camera_id=camera, segmentation=True)
  return np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)


@needs_gl
@pytest.mark.parametrize('task', suite.TASK_NAMES)
def test_front_camera_shows_the_hand_and_a_plain_light_floor(task, make_env):
  """Rendered pixels: the palm and finger geoms are visible across at
  least a third of the width (the goal marker moved away, as it covers the
  palm), and the floor is one light, even colour (no checkerboard)."""
  env = make_env(task)
  env.reset()
  physics, task_instance = env.physics, env.task
  frame = rendering.render_frame(physics, 'front', FRAME, FRAME)
  geoms = _segmentation(physics, 'front')
  floor = geoms == physics.model.name2id('floor', 'geom')
  assert floor.mean() > 0.3
  assert frame[floor].mean() > 170, 'the floor is not light'
  assert frame[floor].std(axis=0).max() < 12, 'the floor is not plain'
  task_instance.goal_marker.set_pose(physics, position=[50.0, 50.0, -50.0])
  physics.forward()
  hand_geoms = physics.bind(
      task_instance.hand.palm_site.parent.find_all('geom')).element_id
  columns = np.nonzero(np.isin(_segmentation(physics, 'front'),
                               hand_geoms).any(axis=0))[0]
  assert columns.max() - columns.min() + 1 >= HAND_SHARE * FRAME


@needs_gl
def test_goal_marker_appears_at_the_goal(make_env):
  env = make_env('end_tip_control')
  env.reset()
  physics, task = env.physics, env.task
  size = 160
  shown = rendering.render_frame(physics, 'front', size, size).astype(float)
  task.goal_marker.set_pose(physics, position=[50.0, 50.0, -50.0])
  physics.forward()
  hidden = rendering.render_frame(physics, 'front', size, size).astype(float)
  changed = np.abs(shown - hidden).sum(-1) > 30
  assert changed.sum() > 10, 'the goal marker is not in the frame'
  rows, columns = np.nonzero(changed)
  u, v = _goal_pixel(physics, 'front', size, size, task.goal)
  assert abs(np.median(columns) - u) < 8 and abs(np.median(rows) - v) < 8
  # Where the marker is, the frame is greener than without it.
  green_gain = (shown - hidden)[changed].mean(0)
  assert green_gain[1] > green_gain[0] and green_gain[1] > green_gain[2]


@needs_gl
def test_snapshot_highlights_x_and_restores_colours(make_env, tmp_path):
  env = make_env('end_tip_control')
  task = env.task
  path = str(tmp_path / 'snap.png')
  capsule = task.dlo.capsules[task.config.controlled_keypoint]
  frame = rendering.render_snapshot(env, path, camera='front', width=160,
                                    height=160, overlay=False)
  original = np.array(env.physics.bind(capsule).rgba)
  assert not np.allclose(original, rendering.HIGHLIGHT_RGBA)  # restored
  image = np.asarray(Image.open(path))
  assert image.shape == (160, 160, 3)
  np.testing.assert_array_equal(image, frame)
  magenta = np.abs(frame.astype(float) - MAGENTA_RGB).max(-1) < 60
  assert magenta.sum() >= 3, 'X is not highlighted'
  # Without the highlight (a frame rendered directly) there is no magenta.
  plain = rendering.render_frame(env.physics, 'front', 160, 160)
  assert (np.abs(plain.astype(float) - MAGENTA_RGB).max(-1) < 60).sum() == 0


@needs_gl
def test_overlay_and_multi_camera(make_env, tmp_path):
  env = make_env('pull')
  path = str(tmp_path / 'multi.png')
  with_text = rendering.render_snapshot(env, path, camera='multi', width=SMALL,
                                        height=SMALL)
  without = rendering.render_snapshot(env, path, camera='multi', width=SMALL,
                                      height=SMALL, overlay=False)
  assert with_text.shape == (SMALL, SMALL, 3)
  half = SMALL // 2
  tiles = [without[:half, :half], without[:half, half:], without[half:, :half]]
  for tile in tiles:
    assert tile.std() > 10, 'blank camera tile'
  # The three views differ from each other; text goes in the fourth tile.
  assert np.abs(tiles[0].astype(float) - tiles[1]).mean() > 5
  assert np.abs(tiles[0].astype(float) - tiles[2]).mean() > 5
  panel_diff = np.abs(with_text[half:, half:].astype(float) -
                      without[half:, half:]).mean()
  assert panel_diff > 1
  np.testing.assert_array_equal(with_text[:half], without[:half])


@needs_gl
def test_shadows_flag_changes_the_frame(make_env):
  env = make_env('grab_right')
  env.reset()
  plain = rendering.render_frame(env.physics, 'front', SMALL, SMALL)
  shadowed = rendering.render_frame(env.physics, 'front', SMALL, SMALL,
                                    shadows=True)
  # (MuJoCo's shadow pass also relights the scene: frames differ widely.)
  assert np.abs(shadowed.astype(float) - plain).mean() > 5


# --- The binary. ---


@needs_gl
def test_binary_writes_video_and_snapshot(tmp_path):
  video, snapshot = tmp_path / 'v.mp4', tmp_path / 's.png'
  env = dict(os.environ, PYTHONPATH=_REPO)
  result = subprocess.run(
      [sys.executable, '-m', 'agents.render', '--task=grab_left',
       '--policy=random', '--camera=multi', '--width=64', '--height=48',
       '--fps=50', '--max_steps=6', '--episodes=2', f'--output={video}',
       f'--snapshot={snapshot}'],
      env=env, cwd=_REPO, capture_output=True, text=True, timeout=300,
      check=False)
  assert result.returncode == 0, result.stderr
  meta, frames = _read_video(str(video))
  assert meta['size'] == (64, 48) and meta['fps'] == 50
  assert len(frames) == 2 * 4  # Two episodes of steps 0, 2, 4, 6.
  assert Image.open(snapshot).size == (64, 48)


def _rendered_episodes(tmp_path, *flags):
  """The per-episode lines `agents.render` prints for two zero-policy
  episodes of grab_right."""
  env = dict(os.environ, PYTHONPATH=_REPO)
  result = subprocess.run(
      [sys.executable, '-m', 'agents.render', '--task=grab_right',
       '--policy=zero', '--width=32', '--height=32', '--fps=10',
       '--max_steps=3', '--episodes=2', f'--output={tmp_path / "v.mp4"}',
       *flags],
      env=env, cwd=_REPO, capture_output=True, text=True, timeout=300,
      check=False)
  assert result.returncode == 0, result.stderr
  lines = [line.split(':', 1)[1] for line in result.stdout.splitlines()
           if line.strip().startswith('episode ')]
  assert len(lines) == 2
  return lines


@needs_gl
def test_binary_renders_at_the_curriculum_level_asked_for(tmp_path):
  # At 0 successes grab_right randomizes nothing: both episodes are one.
  first, second = _rendered_episodes(tmp_path)
  assert first == second
  first, second = _rendered_episodes(tmp_path, '--initial_successes=1000')
  assert first != second


@needs_gl
@pytest.mark.parametrize('flag, message', [
    ('--camera=fisheye', 'valid cameras are front, wide, top, side, multi'),
    ('--task=fold', 'valid tasks are grab_right'),
    ('--width=81', 'even number of pixels'),
    ('--policy=no/such/checkpoint.zip', 'neither one of zero, random'),
])
def test_binary_refuses_bad_flags(flag, message, tmp_path):
  env = dict(os.environ, PYTHONPATH=_REPO)
  result = subprocess.run(
      [sys.executable, '-m', 'agents.render', flag,
       f'--snapshot={tmp_path / "s.png"}'],
      env=env, cwd=_REPO, capture_output=True, text=True, timeout=300,
      check=False)
  assert result.returncode != 0
  assert message in result.stderr
