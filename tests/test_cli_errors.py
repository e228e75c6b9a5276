"""The binaries' errors: one line, `Error: ...` (or absl's own one-line flag
error), a non-zero exit and no traceback; `--debug_traceback` shows it.

Each case is a quick failure in a subprocess (no training, no episodes).
`agents.binaries.run_main` is the one place that turns the errors into
messages.
"""

import os
import subprocess
import sys
import zipfile

import pytest

from agents import checkpoints
from dexdlo_suite import rendering

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_TIMEOUT = 120  # s; most cases fail within a few seconds.
_BINARIES = ('train', 'evaluate', 'render', 'plot', 'benchmark', 'pretrained')
_PACKAGES = ('libegl1', 'libosmesa6')  # rendering.DEBIAN_PACKAGES.


def _run(module, *args, **env_changes):
  """`python -m agents.<module> args` from the repository root; an env
  value of None removes the variable."""
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  for name, value in env_changes.items():
    if value is None:
      env.pop(name, None)
    else:
      env[name] = value
  return subprocess.run([sys.executable, '-m', f'agents.{module}', *args],
                        cwd=REPO, env=env, capture_output=True, text=True,
                        timeout=_TIMEOUT, check=False)


def _assert_one_message(result, *words):
  assert result.returncode != 0, result.stdout + result.stderr
  assert 'Traceback' not in result.stderr, result.stderr
  for word in words:
    assert word in result.stderr, result.stderr


@pytest.fixture(name='needs_gl', scope='module')
def fixture_needs_gl():
  """Render cases that get past the backend choice need a GL context."""
  backend = os.environ.get('MUJOCO_GL', 'egl')
  works, why = rendering.probe_backend(backend)
  if not works:
    pytest.skip(f'no OpenGL context with MUJOCO_GL={backend}: {why}')


@pytest.fixture(name='paths', scope='module')
def fixture_paths(tmp_path_factory):
  """A regular file, a log directory whose checkpoint is a text file, a
  zip whose training state is garbage and a log directory holding it."""
  root = tmp_path_factory.mktemp('cli_errors')
  a_file = root / 'a_file'
  a_file.write_text('not a directory\n')
  text_run = root / 'text_run'
  os.makedirs(checkpoints.checkpoint_dir(str(text_run)))
  with open(checkpoints.checkpoint_path(str(text_run), 100), 'w') as file:
    file.write('not a zip\n')
  garbage_run = root / 'garbage_run'
  os.makedirs(checkpoints.checkpoint_dir(str(garbage_run)))
  garbage_zip = checkpoints.checkpoint_path(str(garbage_run), 100)
  with zipfile.ZipFile(garbage_zip, 'w') as archive:
    archive.writestr(checkpoints.TRAINING_STATE_ENTRY, b'garbage bytes')
    archive.writestr('data', 'not json')
  return dict(root=str(root), file=str(a_file), text_run=str(text_run),
              garbage_run=str(garbage_run), garbage_zip=garbage_zip,
              missing=str(root / 'no_such_run'))


# --- A missing hand model. ---


@pytest.mark.parametrize('module, args', [
    ('train', ('--task=grab_right', '--logdir={tmp}/run')),
    ('benchmark', ('--tasks=grab_right', '--steps=10', '--nomemory')),
    ('render', ('--snapshot={tmp}/s.png',)),
])
def test_missing_hand_model_names_menagerie_root(module, args, request,
                                                 tmp_path):
  if module == 'render':
    request.getfixturevalue('needs_gl')  # The backend is chosen first.
  empty = tmp_path / 'menagerie'
  empty.mkdir()
  result = _run(module, *(a.format(tmp=tmp_path) for a in args),
                MENAGERIE_ROOT=str(empty))
  _assert_one_message(result, 'Error: ', 'MENAGERIE_ROOT', str(empty))
  assert not (tmp_path / 's.png').exists()


# --- An unknown task. ---


@pytest.mark.parametrize('module, args', [
    ('train', ('--task=grab_middle',)),  # absl's enum: its own one line.
    ('render', ('--task=grab_middle', '--snapshot=/tmp/never.png')),
    ('benchmark', ('--tasks=grab_middle',)),
])
def test_unknown_task_lists_the_valid_ones(module, args):
  _assert_one_message(_run(module, *args), 'grab_middle', 'grab_right')


# --- Bad flag values. ---


@pytest.mark.parametrize('module, args, message', [
    ('train', ('--task=grab_right', '--total_steps=-5'), '--total_steps=-5'),
    ('train', ('--task=grab_left', '--condition=fast'),
     "--condition='fast' is not a condition of the from_scratch experiment"),
    ('train', ('--task=grab_left', '--condition=vertical+joint_limit+lr1e-4',
               '--ppo_learning_rate=3e-4'),
     'sets --ppo_learning_rate; give either'),
    ('probe', ('--task=grab_left', '--policy=pretrained:grab_left'),
     '--policy is the policy that --closed_loop_output checks'),
    ('render', ('--fps=0', '--snapshot=/tmp/never.png'), '--fps must be'),
    ('render', ('--width=7', '--snapshot=/tmp/never.png'), '--width must be'),
    ('evaluate', ('--checkpoint=x', '--episodes=0'), '--episodes=0'),
    ('evaluate', ('--episodes=1',), 'Error: give --checkpoint'),
    ('plot', ('--logdirs=x', 'extra'), "Unexpected arguments ['extra']"),
    ('gait_search', ('--task=pull', '--task_kwargs={"randomize": true}'),
     "may not set 'randomize'"),
    ('gait_search', ('--task=pull', '--task_kwargs={"weight_mass": 5}'),
     'weight mass must be in (0, 0.4] kg'),
    ('gait_search', ('--task=pull', '--start=end_tip_control'),
     "--start: the shipped gaits file has no gait for 'end_tip_control'; it "
     'has: grab_left, grab_right, pull'),
])
def test_bad_flag_values_are_one_message(module, args, message):
  _assert_one_message(_run(module, *args), message)


# --- Missing and corrupt checkpoints. ---


@pytest.mark.parametrize('case', ['missing', 'text_run', 'garbage_zip'])
def test_evaluate_refuses_a_missing_or_corrupt_checkpoint(case, paths):
  result = _run('evaluate', f'--checkpoint={paths[case]}', '--episodes=1')
  _assert_one_message(result, 'Error: ', paths[case])


def test_render_refuses_a_missing_policy_path(paths):
  result = _run('render', f'--policy={paths["missing"]}',
                '--snapshot=/tmp/never.png')
  _assert_one_message(result, 'Error: ', paths['missing'])


def test_probe_refuses_a_missing_closed_loop_policy(paths, tmp_path):
  output = tmp_path / 'closed_loop.csv'
  result = _run('probe', '--task=grab_left', f'--policy={paths["missing"]}',
                f'--closed_loop_output={output}')
  _assert_one_message(result, 'Error: ', paths['missing'])
  assert not output.exists()


@pytest.mark.parametrize('case', ['text_run', 'garbage_zip'])
def test_render_refuses_a_corrupt_policy(case, paths, needs_gl, tmp_path):
  del needs_gl
  result = _run('render', f'--policy={paths[case]}',
                f'--snapshot={tmp_path / "s.png"}')
  _assert_one_message(result, 'Error: ', paths[case],
                      'is not a PPO checkpoint')
  assert not (tmp_path / 's.png').exists()


@pytest.mark.parametrize('case', ['text_run', 'garbage_run'])
def test_train_resume_refuses_a_corrupt_checkpoint(case, paths):
  result = _run('train', '--task=grab_right', '--resume',
                f'--logdir={paths[case]}')
  _assert_one_message(result, 'Error: ', 'ckpt_0000000100.zip',
                      'is not a dexdlo training checkpoint')


# --- Paths that cannot be written. ---


def test_train_refuses_a_logdir_under_a_file(paths):
  logdir = os.path.join(paths['file'], 'run')
  result = _run('train', '--task=grab_right', f'--logdir={logdir}')
  _assert_one_message(result, 'Error: --logdir', logdir,
                      f'{paths["file"]!r} is a file')


@pytest.mark.parametrize('module, args', [
    ('evaluate', ('--checkpoint=x',)),  # Checked before the checkpoints.
    ('plot', ('--logdirs=x',)),
])
def test_an_output_under_a_file_is_refused(module, args, paths):
  output = os.path.join(paths['file'], 'out', 'result')
  result = _run(module, *args, f'--output={output}')
  _assert_one_message(result, 'Error: --output', paths['file'])


# --- A GL backend that cannot start. ---


@pytest.mark.parametrize('module, args, env', [
    ('render', ('--snapshot={tmp}/s.png',),
     dict(MUJOCO_GL='osmesa', PYOPENGL_PLATFORM='bogus')),
    ('render', ('--snapshot={tmp}/s.png',),  # select_backend sets MUJOCO_GL.
     dict(MUJOCO_GL=None, PYOPENGL_PLATFORM='bogus')),
    ('evaluate', ('--checkpoint=x', '--video={tmp}/v.mp4'),
     dict(MUJOCO_GL='nonexistent')),
    ('train', ('--task=grab_right', '--logdir={tmp}/run'),
     dict(MUJOCO_GL='nonexistent')),
    ('benchmark', ('--tasks=grab_right',), dict(MUJOCO_GL='nonexistent')),
])
def test_a_gl_backend_that_cannot_start_names_the_packages(module, args, env,
                                                           tmp_path):
  result = _run(module, *(a.format(tmp=tmp_path) for a in args), **env)
  _assert_one_message(result, 'Error: ', *_PACKAGES)
  assert not os.listdir(tmp_path)


def test_environment_error_names_what_mujoco_refuses():
  assert rendering.environment_error({}) == ''
  assert rendering.environment_error({'MUJOCO_GL': 'egl'}) == ''
  assert rendering.environment_error(
      {'MUJOCO_GL': 'osmesa', 'PYOPENGL_PLATFORM': 'osmesa'}) == ''
  assert 'MUJOCO_GL=EGL' in rendering.environment_error({'MUJOCO_GL': 'EGL'})
  assert 'PYOPENGL_PLATFORM=bogus' in rendering.environment_error(
      {'MUJOCO_GL': 'egl', 'PYOPENGL_PLATFORM': 'bogus'})
  with pytest.raises(rendering.RenderBackendError, match='libosmesa6'):
    rendering.check_environment({'MUJOCO_GL': 'nonexistent'})


# --- The debug switch and --help. ---


def test_debug_traceback_shows_the_traceback(paths):
  result = _run('evaluate', f'--checkpoint={paths["missing"]}',
                '--debug_traceback')
  assert result.returncode != 0
  assert 'Traceback' in result.stderr
  assert 'UsageError' in result.stderr


@pytest.mark.parametrize('module', _BINARIES)
def test_help_documents_debug_traceback(module):
  result = _run(module, '--help')
  assert '  --[no]debug_traceback:' in result.stdout, result.stdout[-2000:]
