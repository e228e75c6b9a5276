"""Headless by default: `import dexdlo_suite` picks an offscreen GL backend
when MUJOCO_GL is unset and there is no display, and never changes a value
the user set."""

import os
import subprocess
import sys

import pytest

import dexdlo_suite
from dexdlo_suite import rendering

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# What a user's shell without a display and without MUJOCO_GL looks like.
_GL_VARIABLES = ('MUJOCO_GL', 'PYOPENGL_PLATFORM', 'DISPLAY',
                 'WAYLAND_DISPLAY')
_TIMEOUT = 300  # s; the render loads the hand and makes a GL context.


def _choose(environ, installed=('egl', 'osmesa')):
  """`_choose_gl_backend` with a fake environment and fake libraries;
  also checks that the environment is left as it was."""
  before = dict(environ)
  choice = dexdlo_suite._choose_gl_backend(  # pylint: disable=protected-access
      environ, probe=lambda backend: backend in installed)
  assert environ == before
  return choice


def test_a_user_value_is_kept():
  assert _choose({'MUJOCO_GL': 'glfw'}) is None
  assert _choose({'MUJOCO_GL': 'osmesa'}) is None
  assert _choose({'MUJOCO_GL': ''}) is None  # Set, even if empty.


@pytest.mark.parametrize('variable', ['DISPLAY', 'WAYLAND_DISPLAY'])
def test_a_display_leaves_mujoco_gl_unset(variable):
  assert _choose({variable: ':0'}) is None
  assert _choose({variable: ''}) == 'egl'  # An empty one is no display.


def test_no_display_chooses_egl():
  assert _choose({}) == 'egl'
  assert _choose({'HOME': '/root'}, installed=('egl',)) == 'egl'


def test_without_egl_chooses_osmesa():
  assert _choose({}, installed=('osmesa',)) == 'osmesa'


def test_without_any_backend_chooses_nothing():
  assert _choose({}, installed=()) is None


def test_mujoco_gl_follows_pyopengl_platform():
  # MuJoCo refuses a MUJOCO_GL unlike PYOPENGL_PLATFORM.
  assert _choose({'PYOPENGL_PLATFORM': 'osmesa'}) == 'osmesa'
  assert _choose({'PYOPENGL_PLATFORM': 'osmesa', 'DISPLAY': ':0'}) == 'osmesa'
  assert _choose({'PYOPENGL_PLATFORM': 'glx'}) is None


def test_library_probe_names_the_missing_library(monkeypatch):
  # A library no machine has, through the real probe: rendering's check
  # fails at once, naming it, without starting a process.
  monkeypatch.setitem(dexdlo_suite.GL_LIBRARIES, 'osmesa',
                      ('libNoSuchGL.so.1',))
  assert 'libNoSuchGL.so.1' in dexdlo_suite.gl_library_error('osmesa')
  works, why = rendering.probe_backend('osmesa')
  assert not works and 'libNoSuchGL.so.1' in why


def _probe_results(monkeypatch, results):
  tried = []

  def probe(name):
    tried.append(name)
    return results[name], '' if results[name] else 'no context'
  monkeypatch.setattr(rendering, 'probe_backend', probe)
  monkeypatch.delitem(sys.modules, 'mujoco', raising=False)
  return tried


def test_select_backend_replaces_the_package_choice_that_fails(monkeypatch):
  monkeypatch.setattr(dexdlo_suite, 'AUTO_GL_BACKEND', 'egl')
  monkeypatch.setenv('MUJOCO_GL', 'egl')
  tried = _probe_results(monkeypatch, {'egl': False, 'osmesa': True})
  assert rendering.select_backend() == 'osmesa'
  assert tried == ['egl', 'osmesa']
  assert os.environ['MUJOCO_GL'] == 'osmesa'


def test_select_backend_keeps_the_user_choice(monkeypatch):
  monkeypatch.setattr(dexdlo_suite, 'AUTO_GL_BACKEND', None)
  monkeypatch.setenv('MUJOCO_GL', 'egl')
  tried = _probe_results(monkeypatch, {'egl': False, 'osmesa': True})
  with pytest.raises(rendering.RenderBackendError, match='MUJOCO_GL=egl'):
    rendering.select_backend()
  assert tried == ['egl']


def _headless_env():
  return {k: v for k, v in os.environ.items() if k not in _GL_VARIABLES}


def _run(args):
  return subprocess.run([sys.executable, *args], cwd=_REPO,
                        env=_headless_env(), capture_output=True, text=True,
                        timeout=_TIMEOUT, check=False)


def _assert_no_display_warnings(stderr):
  assert 'GLFW' not in stderr, stderr
  assert 'DISPLAY' not in stderr, stderr


_INSTALLED = [b for b in dexdlo_suite.GL_BACKENDS
              if not dexdlo_suite.gl_library_error(b)]
needs_a_gl_library = pytest.mark.skipif(
    not _INSTALLED, reason='neither libEGL.so.1 nor libOSMesa is installed '
    f'(install {rendering.DEBIAN_PACKAGES["egl"]})')


@needs_a_gl_library
def test_import_without_display_sets_an_offscreen_backend():
  script = ('import os, sys\n'
            'from dexdlo_suite import suite\n'
            'env = suite.load("dexdlo", "grab_right")\n'
            'env.reset()\n'
            'import dexdlo_suite\n'
            'print(os.environ["MUJOCO_GL"], dexdlo_suite.AUTO_GL_BACKEND)\n'
            'env.close()\n')
  result = _run(['-c', script])
  assert result.returncode == 0, result.stderr
  _assert_no_display_warnings(result.stderr)
  assert result.stdout.split() == [_INSTALLED[0]] * 2


def test_import_keeps_the_user_value():
  script = 'import os, dexdlo_suite; print(os.environ["MUJOCO_GL"])'
  result = subprocess.run(
      [sys.executable, '-c', script], cwd=_REPO, capture_output=True,
      env=dict(_headless_env(), MUJOCO_GL='osmesa'), text=True,
      timeout=_TIMEOUT, check=False)
  assert result.returncode == 0, result.stderr
  assert result.stdout.strip() == 'osmesa'


@needs_a_gl_library
def test_render_binary_without_display(tmp_path):
  works = {b: rendering.probe_backend(b) for b in _INSTALLED}
  if not any(ok for ok, _ in works.values()):
    pytest.skip(f'no GL context can be made: {works}')
  path = tmp_path / 'a.png'
  result = _run(['-m', 'agents.render', '--task=grab_right',
                 f'--snapshot={path}', '--width=64', '--height=64'])
  assert result.returncode == 0, result.stderr
  _assert_no_display_warnings(result.stderr)
  assert path.stat().st_size > 0
  backend = next(b for b in _INSTALLED if works[b][0])
  assert f'MUJOCO_GL={backend}' in result.stdout
