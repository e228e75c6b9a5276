"""The distribution: `python -m build` makes an sdist and a wheel without a
warning, they hold what they must, and the wheel, installed into a fresh
virtual environment, runs every task and the console scripts outside the
checkout with the assets it carries.

The build runs with PYTHONDONTWRITEBYTECODE removed from its environment:
with it set, setuptools prints "byte-compiling is disabled, skipping" for
any project (a wheel carries no bytecode either way).
"""

import glob
import os
import re
import subprocess
import sys
import tarfile
import textwrap
import zipfile

import imageio_ffmpeg
import pytest

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_AGENTS_PACKAGE = 'dexdlo_suite_agents'
_BUILD_TIMEOUT = 300  # s
_INSTALL_TIMEOUT = 1200  # s; torch and dm_control from the registry.
_RUN_TIMEOUT = 600  # s


def _build_env():
  env = dict(os.environ)
  env.pop('PYTHONDONTWRITEBYTECODE', None)
  env.pop('PYTHONPATH', None)
  return env


def _build(outdir, isolated):
  """Runs `python -m build` on the checkout; returns its output."""
  try:
    import build  # pylint: disable=g-import-not-at-top,unused-import
  except ImportError:
    pytest.fail("No module named 'build': install the test extra, "
                "pip install -e '.[test]' (make test does).")
  args = [sys.executable, '-m', 'build', '--outdir', str(outdir)]
  if not isolated:
    args.append('--no-isolation')  # The venv's setuptools: no download.
  result = subprocess.run(args + [_REPO], cwd=_REPO, env=_build_env(),
                          capture_output=True, text=True,
                          timeout=_BUILD_TIMEOUT, check=False)
  output = result.stdout + result.stderr
  assert result.returncode == 0, output[-5000:]
  return output


def _warnings(output):
  return [line for line in output.splitlines()
          if re.search(r'warn|deprecat', line, re.IGNORECASE)]


def _tracked_files(env=None):
  """The checkout's files under git, or None outside a git checkout (a
  test run from the unpacked sdist). Any other refusal -- git missing, or
  git not trusting a checkout that another user owns -- fails, saying so:
  it is not the absence of a checkout."""
  try:
    result = subprocess.run(['git', 'ls-files'], cwd=_REPO, env=env,
                            capture_output=True, text=True, timeout=60,
                            check=False)
  except OSError as error:
    pytest.fail(f'git cannot run to list the tracked files: {error}')
  if result.returncode == 0:
    return result.stdout.split()
  if 'dubious ownership' in result.stderr:
    pytest.fail('git refuses to read this checkout, which another user '
                f'owns; trust it with `git config --global --add '
                f'safe.directory {_REPO}`. git said: {result.stderr.strip()}')
  if 'not a git repository' in result.stderr:
    return None
  pytest.fail(f'git ls-files failed: {result.stderr.strip()}')


def _fake_git(tmp_path, status, stderr):
  """An environment whose `git` exits with `status` after printing
  `stderr`."""
  folder = tmp_path / 'bin'
  folder.mkdir(parents=True)
  git = folder / 'git'
  git.write_text(f'#!/bin/sh\necho "{stderr}" >&2\nexit {status}\n')
  git.chmod(0o755)
  return dict(os.environ, PATH=f'{folder}{os.pathsep}{os.environ["PATH"]}')


def test_git_refusals_are_told_apart(tmp_path):
  assert 'setup.py' in _tracked_files()
  outside = _fake_git(tmp_path, 128, 'fatal: not a git repository (or any '
                      'of the parent directories): .git')
  assert _tracked_files(outside) is None
  distrusted = _fake_git(tmp_path / 'a', 128, 'fatal: detected dubious '
                         f'ownership in repository at {_REPO}')
  with pytest.raises(pytest.fail.Exception, match='safe.directory'):
    _tracked_files(distrusted)
  broken = _fake_git(tmp_path / 'b', 1, 'fatal: index file corrupt')
  with pytest.raises(pytest.fail.Exception, match='index file corrupt'):
    _tracked_files(broken)


def _asset_files():
  """The files setup.py's package_data ships from assets/."""
  names = glob.glob(os.path.join(_REPO, 'assets', '*.xml'))
  names += glob.glob(os.path.join(_REPO, 'assets', 'gaits.json'))
  for pattern in ('*.npz', '*.json'):
    names += glob.glob(os.path.join(_REPO, 'assets', 'policies', pattern))
  return sorted(os.path.relpath(name, os.path.join(_REPO, 'assets'))
                for name in names)


@pytest.fixture(name='distribution', scope='module')
def fixture_distribution(tmp_path_factory):
  outdir = tmp_path_factory.mktemp('dist')
  output = _build(outdir, isolated=False)
  (sdist,) = glob.glob(str(outdir / '*.tar.gz'))
  (wheel,) = glob.glob(str(outdir / '*.whl'))
  return output, sdist, wheel


def test_build_makes_an_sdist_and_a_wheel_without_warnings(distribution):
  output, sdist, wheel = distribution
  assert not _warnings(output), _warnings(output)
  assert 'Successfully built' in output
  assert os.path.basename(sdist) == 'dexdlo_suite-0.1.0.tar.gz'
  assert os.path.basename(wheel).startswith('dexdlo_suite-0.1.0-')


def test_wheel_holds_the_packages_and_their_assets(distribution):
  _, _, wheel = distribution
  with zipfile.ZipFile(wheel) as archive:
    names = set(archive.namelist())
    metadata = archive.read(next(n for n in names
                                 if n.endswith('.dist-info/METADATA')))
  assert 'dexdlo_suite/assets/arena.xml' in names
  for asset in _asset_files():
    assert f'dexdlo_suite/assets/{asset}' in names, asset
  for path in glob.glob(os.path.join(_REPO, 'dexdlo_suite', '**', '*.py'),
                        recursive=True):
    module = os.path.relpath(path, _REPO).replace(os.sep, '/')
    assert module in names, module
  for path in glob.glob(os.path.join(_REPO, 'agents', '*.py')):
    assert f'{_AGENTS_PACKAGE}/{os.path.basename(path)}' in names, path
  assert not any(name.startswith(('agents/', 'tests/', 'assets/'))
                 for name in names)
  assert b'Description-Content-Type: text/markdown' in metadata
  assert b'License-Expression: Apache-2.0' in metadata
  assert b'Project-URL: Paper, https://arxiv.org/abs/2312.15204' in metadata
  assert any(name.endswith('.dist-info/licenses/LICENSE') for name in names)


def test_sdist_holds_every_tracked_source_and_test_file(distribution):
  _, sdist, _ = distribution
  tracked = _tracked_files()
  if tracked is None:
    pytest.skip('not a git checkout: no list of tracked files')
  with tarfile.open(sdist) as archive:
    root = archive.getnames()[0].split('/')[0]
    names = {name[len(root) + 1:] for name in archive.getnames()}
  needed = [path for path in tracked
            if path.startswith(('dexdlo_suite/', 'agents/', 'assets/',
                                'tests/', 'docs/examples/'))
            or re.fullmatch(r'docs/[^/]+\.md', path)
            or path in ('setup.py', 'pyproject.toml', 'MANIFEST.in',
                        'README.md', 'BUILD_NOTES.md', 'Makefile',
                        'pytest.ini', 'LICENSE', 'CITATION.cff')]
  missing = [path for path in needed if path not in names]
  assert not missing, f'not in the sdist (MANIFEST.in): {missing}'


_INSTALLED_CHECK = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    import dexdlo_suite
    from dexdlo_suite import arena, suite
    from dexdlo_suite_agents import policies
    prefix = sys.argv[1]
    for path in (dexdlo_suite.__file__, arena._ARENA_XML,
                 policies.__file__, policies.policy_dir()):
      assert os.path.realpath(path).startswith(prefix), path
    try:
      import agents
      raise AssertionError(f'the checkout is importable: {agents.__file__}')
    except ImportError:
      pass
    steps = {}
    for name in suite.TASK_NAMES:
      env = suite.load('dexdlo', name, environment_kwargs={'random_state': 0})
      env.reset()
      spec = env.action_spec()
      time_step = env.step(np.clip(np.zeros(spec.shape), spec.minimum,
                                   spec.maximum))
      assert np.isfinite(time_step.reward), name
      steps[name] = env.task.step_count
      env.close()
    print(json.dumps(dict(steps=steps,
                          policies=list(policies.shipped_tasks()))))
""")


@pytest.mark.long
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
  """The isolated build (what `pip install .` does), a fresh venv without
  the system's packages, then from an empty folder: every task loads,
  resets and steps; dexdlo-train trains 2048 steps; dexdlo-evaluate runs
  its checkpoint and every shipped policy; dexdlo-render writes a video and
  a frame."""
  dist = tmp_path / 'dist'
  output = _build(dist, isolated=True)
  assert not _warnings(output), _warnings(output)
  (wheel,) = glob.glob(str(dist / '*.whl'))
  venv = tmp_path / 'venv'
  subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True,
                 timeout=_BUILD_TIMEOUT)
  python, scripts = str(venv / 'bin' / 'python'), venv / 'bin'
  with open(os.path.join(_REPO, 'setup.py')) as file:
    (torch,) = set(re.findall(r"'(torch==[^']+)'", file.read()))
  env = _build_env()
  for requirement in (torch, f'{wheel}[train,render]'):
    # torch first, pinned: an unpinned resolution pulls a CUDA build.
    result = subprocess.run(
        [python, '-m', 'pip', 'install', '-q', requirement], env=env,
        capture_output=True, text=True, timeout=_INSTALL_TIMEOUT, check=False)
    assert result.returncode == 0, result.stderr[-5000:]
  elsewhere = tmp_path / 'elsewhere'
  elsewhere.mkdir()

  def run(*args):
    result = subprocess.run([str(arg) for arg in args], cwd=elsewhere,
                            env=env, capture_output=True, text=True,
                            timeout=_RUN_TIMEOUT, check=False)
    assert result.returncode == 0, (result.stdout + result.stderr)[-5000:]
    return result.stdout

  import json  # pylint: disable=g-import-not-at-top
  from dexdlo_suite import suite  # pylint: disable=g-import-not-at-top
  checked = json.loads(run(python, '-c', _INSTALLED_CHECK,
                           os.path.realpath(venv)).splitlines()[-1])
  assert checked['steps'] == {name: 1 for name in suite.TASK_NAMES}
  shipped = sorted(os.path.basename(name)[:-len('.json')] for name in
                   glob.glob(os.path.join(_REPO, 'assets', 'policies',
                                          '*.json')))
  assert checked['policies'] == shipped

  run(scripts / 'dexdlo-train', '--task=grab_right', '--total_steps=2048',
      '--eval_episodes=1', '--eval_every=2048', '--max_episode_steps=100',
      '--ppo_n_epochs=1', '--update_threads=1', '--progress_bar=false',
      '--logdir=run')
  assert glob.glob(str(elsewhere / 'run' / 'checkpoints' / '*2048*.zip'))
  evaluated = run(scripts / 'dexdlo-evaluate', '--checkpoint=run',
                  '--episodes=1', '--max_episode_steps=20',
                  *[f'--policy=pretrained:{task}' for task in shipped])
  assert evaluated.count('grab_right') >= 1
  for task in shipped:
    assert task in evaluated

  run(scripts / 'dexdlo-render', '--task=pull', '--policy=random',
      '--max_steps=10', '--width=64', '--height=64', '--output=pull.mp4',
      '--snapshot=pull.png')
  reader = imageio_ffmpeg.read_frames(str(elsewhere / 'pull.mp4'))
  assert next(reader)['size'] == (64, 64)
  assert len(list(reader)) == 4  # Steps 0, 4, 7 and 10 at 30 fps.
  assert (elsewhere / 'pull.png').stat().st_size > 0
