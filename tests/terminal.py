"""Runs a command with its stdout and stderr on a pseudo-terminal, as a
person at a terminal would (the progress bars are drawn only there)."""

import fcntl
import os
import pty
import select
import struct
import subprocess
import termios
import time

BAR_CHARACTER = '\u2501'  # rich's bar ('━'), as training's tqdm.rich bar.


def run(args, cwd, env, timeout, columns=120):
  """Returns (exit status, everything the command wrote, decoded)."""
  master, slave = pty.openpty()
  fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack('HHHH', 40, columns, 0, 0))
  process = subprocess.Popen(
      args, cwd=cwd, env=dict(env, TERM='xterm-256color'),
      stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, close_fds=True)
  os.close(slave)
  chunks, deadline = [], time.monotonic() + timeout
  try:
    while True:
      remaining = deadline - time.monotonic()
      if remaining <= 0:
        raise subprocess.TimeoutExpired(args, timeout)
      ready, _, _ = select.select([master], [], [], remaining)
      if not ready:
        continue
      try:
        data = os.read(master, 1 << 16)
      except OSError:  # EIO: the command closed the terminal.
        break
      if not data:
        break
      chunks.append(data)
    return process.wait(timeout=timeout), b''.join(chunks).decode(
        'utf-8', 'replace')
  finally:
    if process.poll() is None:
      process.kill()
      process.wait()
    os.close(master)
