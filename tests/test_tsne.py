"""agents.tsne on short rollouts of two tiny checkpoints (grab right, grab
left): the figure and the points, and the same seed giving the same both."""

import csv
import importlib.util
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec('sklearn') is None,
    reason="scikit-learn is not installed (pip install -e '.[tsne]')")

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EPISODE_STEPS = 20  # --max_episode_steps of the checkpoints.
EPISODES = 2


def _run(module, *args):
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  return subprocess.run([sys.executable, '-m', module, *args], cwd=REPO,
                        env=env, capture_output=True, text=True, timeout=300,
                        check=False)


@pytest.fixture(name='checkpoints', scope='module')
def fixture_checkpoints(tmp_path_factory):
  root = tmp_path_factory.mktemp('tsne_policies')
  logdirs = []
  for task in ('grab_right', 'grab_left'):
    logdir = str(root / task)
    result = _run('agents.train', f'--task={task}', '--total_steps=64',
                  '--ppo_n_steps=64', '--ppo_batch_size=64',
                  '--ppo_n_epochs=1', '--eval_episodes=0',
                  f'--max_episode_steps={EPISODE_STEPS}', '--noplot',
                  '--noprogress_bar', f'--logdir={logdir}')
    assert result.returncode == 0, result.stderr[-3000:]
    logdirs.append(logdir)
  return logdirs


def _tsne(checkpoints, output, *args):
  return _run('agents.tsne', f'--policies={",".join(checkpoints)}',
              f'--episodes={EPISODES}', '--perplexity=10', '--seed=3',
              f'--output={output}', *args)


def test_tsne_writes_the_figure_and_the_points_the_same_for_a_seed(
    checkpoints, tmp_path):
  outputs = [str(tmp_path / name / 'tsne.png') for name in ('a', 'b')]
  for output in outputs:
    result = _tsne(checkpoints, output)
    assert result.returncode == 0, result.stderr[-3000:]
  tables = [os.path.splitext(output)[0] + '.csv' for output in outputs]
  with open(tables[0], newline='') as file:
    rows = list(csv.DictReader(file))
  # Every control step of every episode of both policies, steps 0..19.
  assert len(rows) == 2 * EPISODES * EPISODE_STEPS
  assert [r['task'] for r in rows[::EPISODE_STEPS]] == (
      ['grab_right'] * EPISODES + ['grab_left'] * EPISODES)
  assert [int(r['step']) for r in rows[:EPISODE_STEPS]] == list(
      range(EPISODE_STEPS))
  assert {int(r['episode']) for r in rows} == set(range(EPISODES))
  # Below 10 successes nothing is randomized: a policy's episodes are the
  # same, each step a point of its own.
  for column in ('position_x', 'position_y', 'velocity_x', 'velocity_y'):
    assert len({r[column] for r in rows}) >= 2 * EPISODE_STEPS - 2
  read = lambda path: open(path, 'rb').read()  # pylint: disable=consider-using-with
  assert read(outputs[0])[:8] == b'\x89PNG\r\n\x1a\n'
  assert read(outputs[0]) == read(outputs[1])
  assert read(tables[0]) == read(tables[1])


def test_tsne_refuses_a_perplexity_above_the_points(checkpoints, tmp_path):
  result = _tsne(checkpoints, str(tmp_path / 'few.png'), '--max_points=8')
  assert result.returncode == 1
  assert ('Error: --perplexity=10 must be below the number of points, at '
          'most 4 per policy with --max_points=8') in result.stderr, (
              result.stderr)
  assert not (tmp_path / 'few.png').exists()
