"""Progress bars (agents/progress.py): evaluate counts episodes, render
counts frames, drawn only when stdout and stderr are terminals.

The binaries run as a user would: with pipes (a CI log, `| tee`, a
subprocess) nothing of a bar may appear; on a pseudo-terminal it must.
The evaluate binary's runs are in test_training.py, beside its checkpoint.
"""

import os
import subprocess
import sys

import pytest

from agents import progress
import terminal

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_TIMEOUT = 300
# Two episodes of 6 steps at 50 fps: frames at steps 0, 2, 4 and 6 each.
_RENDER = ('--task=grab_left', '--policy=random', '--width=32', '--height=32',
           '--fps=50', '--max_steps=6', '--episodes=2', '--overlay=false')
_RENDER_FRAMES = 8


class _Stream:

  def __init__(self, tty):
    self._tty = tty
    self.written = []

  def isatty(self):
    return self._tty

  def write(self, text):
    self.written.append(text)
    return len(text)

  def flush(self):
    pass


@pytest.mark.parametrize('stdout_tty, stderr_tty, term, enabled, expected', [
    (True, True, 'xterm-256color', True, True),
    (False, True, 'xterm-256color', True, False),  # stdout piped.
    (True, False, 'xterm-256color', True, False),  # stderr piped.
    (False, False, 'xterm-256color', True, False),
    (True, True, 'dumb', True, False),  # A terminal that cannot redraw.
    (True, True, 'xterm-256color', False, False),  # --noprogress_bar.
])
def test_bar_is_shown_only_on_terminals(monkeypatch, stdout_tty, stderr_tty,
                                        term, enabled, expected):
  monkeypatch.setenv('TERM', term)
  for name in ('FORCE_COLOR', 'TTY_INTERACTIVE', 'TTY_COMPACT'):
    monkeypatch.delenv(name, raising=False)
  stdout, stderr = _Stream(stdout_tty), _Stream(stderr_tty)
  monkeypatch.setattr(sys, 'stdout', stdout)
  monkeypatch.setattr(sys, 'stderr', stderr)
  assert progress.shown(enabled) is expected
  with progress.bar('episodes', total=3, enabled=enabled) as bar:
    for _ in range(3):
      bar.advance()
  drawn = ''.join(stderr.written)
  assert (terminal.BAR_CHARACTER in drawn) is expected, drawn
  assert ('3/3' in drawn) is expected, drawn
  assert not stdout.written  # The bar never writes to stdout.


def _render_args(tmp_path):
  return [sys.executable, '-m', 'agents.render', *_RENDER,
          f'--output={tmp_path / "v.mp4"}']


def test_render_with_pipes_writes_no_bar(tmp_path):
  result = subprocess.run(
      _render_args(tmp_path), cwd=_REPO, env=dict(os.environ, PYTHONPATH=_REPO),
      capture_output=True, text=True, timeout=_TIMEOUT, check=False)
  assert result.returncode == 0, result.stderr[-3000:]
  output = result.stdout + result.stderr
  assert f'{_RENDER_FRAMES} frames' in result.stdout  # It did render.
  assert terminal.BAR_CHARACTER not in output
  assert '\r' not in output and '\x1b[' not in output


@pytest.mark.parametrize('flag', [None, '--noprogress_bar'])
def test_render_on_a_terminal_counts_frames(flag, tmp_path):
  args = _render_args(tmp_path) + ([flag] if flag else [])
  status, output = terminal.run(args, cwd=_REPO,
                                env=dict(os.environ, PYTHONPATH=_REPO),
                                timeout=_TIMEOUT)
  assert status == 0, output[-3000:]
  assert f'{_RENDER_FRAMES} frames' in output
  drawn = flag is None
  assert (terminal.BAR_CHARACTER in output) is drawn, output[-3000:]
  assert (f'{_RENDER_FRAMES}/{_RENDER_FRAMES}' in output) is drawn
