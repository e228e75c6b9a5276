"""Progress bars of the binaries: evaluate's episodes, render's frames,
sweep's steps of all its trials.

They are rich bars, as training's (`agents.train --progress_bar`, drawn by
Stable-Baselines3 through tqdm's rich front end), and they are drawn only
for a person watching: when stdout and stderr are both terminals (and rich
finds stderr interactive: not TERM=dumb). Piped, redirected or captured
output gets no bar and no control characters at all. The bar goes to
stderr, so stdout holds only the results.

  with progress.bar('grab_right episodes', total=10) as bar:
    for _ in range(10):
      ...
      bar.advance()
"""

import contextlib
import sys

try:  # rich is optional: without it no bar is drawn.
  from rich import console as rich_console
  from rich import progress as rich_progress
except ImportError:
  rich_console = rich_progress = None


def shown(enabled=True):
  """Whether a bar is drawn: `enabled` (the --progress_bar flag), both
  stdout and stderr terminals, and rich installed."""
  if not enabled:
    return False
  try:
    if not (sys.stdout.isatty() and sys.stderr.isatty()):
      return False
  except (AttributeError, ValueError):  # No stream, or a closed one.
    return False
  if rich_console is None:
    return False
  return rich_console.Console(file=sys.stderr).is_interactive


class _NoBar:
  """What `bar` yields when no bar is drawn: every update does nothing."""

  def advance(self, amount=1):
    del amount

  def update(self, completed, total=None):
    del completed, total


class _Bar:

  def __init__(self, progress, task):
    self._progress, self._task = progress, task

  def advance(self, amount=1):
    self._progress.advance(self._task, amount)

  def update(self, completed, total=None):
    """Sets the count done, and the total when it changes (None: keep)."""
    self._progress.update(self._task, completed=completed, total=total)


@contextlib.contextmanager
def bar(description, total, enabled=True, stdout_above=False):
  """Yields a bar with `advance(amount=1)` and `update(completed, total)`;
  draws it on stderr while the block runs when `shown(enabled)`.
  `stdout_above`: lines printed to stdout meanwhile (a sweep's trial
  events) are drawn above the bar, through its console, instead of
  breaking into it; without a bar they go to stdout as they are."""
  if not shown(enabled):
    yield _NoBar()
    return
  columns = (  # tqdm.rich's: what training's bar shows.
      rich_progress.TextColumn('[progress.description]{task.description}'),
      rich_progress.BarColumn(),
      rich_progress.TaskProgressColumn(),
      rich_progress.MofNCompleteColumn(),
      rich_progress.TextColumn('['), rich_progress.TimeElapsedColumn(),
      rich_progress.TextColumn('<'), rich_progress.TimeRemainingColumn(),
      rich_progress.TextColumn(']'))
  # stdout is left alone (the results) unless `stdout_above`; what else is
  # written to stderr meanwhile (warnings, logs) is printed above the bar.
  console = rich_console.Console(file=sys.stderr)
  with rich_progress.Progress(*columns, console=console,
                              redirect_stdout=stdout_above,
                              redirect_stderr=True) as progress:
    yield _Bar(progress, progress.add_task(description, total=total))
