"""The binaries end to end: train, kill and resume, evaluate, plot, bad flags.

Runs are tiny (hundreds of steps, short episodes via the documented
deviation flags) so the file stays within a few minutes on 2 cores.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from agents import checkpoints
from agents import configs
from agents import episodes
from agents import metrics
from agents import ppo
from agents import training
from agents import vec_envs
from agents import curves
import terminal

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROLLOUT = 128  # --ppo_n_steps with one env: steps per PPO iteration.
FAST = ('--task=grab_right', f'--ppo_n_steps={ROLLOUT}', '--ppo_batch_size=64',
        '--ppo_n_epochs=1', f'--eval_every={ROLLOUT}', '--eval_episodes=1',
        '--max_episode_steps=40', f'--checkpoint_every={ROLLOUT}',
        '--progress_bar=false')


def _env():
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  return env


def _run(module, *args, timeout=240):
  return subprocess.run([sys.executable, '-m', module, *args], cwd=REPO,
                        env=_env(), capture_output=True, text=True,
                        timeout=timeout, check=False)


def _steps(logdir):
  return [int(r['step']) for r in metrics.read_metrics(
      os.path.join(logdir, metrics.METRICS_CSV))]


@pytest.fixture(name='trained', scope='module')
def fixture_trained(tmp_path_factory):
  logdir = str(tmp_path_factory.mktemp('run') / 'grab_right')
  result = _run('agents.train', *FAST, f'--total_steps={3 * ROLLOUT}',
                f'--logdir={logdir}')
  assert result.returncode == 0, result.stderr[-3000:]
  return logdir, result


def test_training_writes_checkpoint_logs_and_plot(trained):
  logdir, _ = trained
  assert _steps(logdir) == [0, ROLLOUT, 2 * ROLLOUT, 3 * ROLLOUT]
  rows = metrics.read_metrics(os.path.join(logdir, metrics.METRICS_CSV))
  assert all(0.0 <= r['eval_success_rate'] <= 1.0 for r in rows)
  assert all(r['train_episodes'] >= 1 for r in rows[1:])  # 40-step episodes.
  assert all(r['steps_per_second'] > 0 for r in rows[1:])
  found = checkpoints.list_checkpoints(logdir)
  assert found[-1][0] == 3 * ROLLOUT
  assert len(found) == 2  # --keep_checkpoints default.
  path = found[-1][1]
  state = checkpoints.load_training_state(path)
  assert state['step'] == 3 * ROLLOUT
  assert state['config'].task == 'grab_right'
  with zipfile.ZipFile(path) as archive:
    assert 'policy.optimizer.pth' in archive.namelist()
  from stable_baselines3 import PPO  # pylint: disable=g-import-not-at-top
  model = PPO.load(path, device='cpu')
  assert model.num_timesteps == 3 * ROLLOUT
  assert model.observation_space.shape == (1572,)
  # The paper's network: 1024-512-128 ReLU for the policy and the value.
  linear = [m.out_features for m in model.policy.mlp_extractor.policy_net
            if hasattr(m, 'out_features')]
  assert linear == [1024, 512, 128]
  assert 'ReLU' in repr(model.policy.mlp_extractor.value_net)
  events = os.listdir(os.path.join(logdir, 'tensorboard'))
  assert any(name.startswith('events.') for name in events)
  with open(os.path.join(logdir, metrics.CURVES_PNG), 'rb') as file:
    assert file.read(8) == b'\x89PNG\r\n\x1a\n'
  assert not any(name.endswith('.tmp') for name in os.listdir(
      checkpoints.checkpoint_dir(logdir)))


def test_resume_after_kill_continues_the_step_count(tmp_path):
  logdir = str(tmp_path / 'run')
  total = 4 * ROLLOUT
  args = (*FAST, f'--total_steps={total}', f'--logdir={logdir}')
  process = subprocess.Popen(
      [sys.executable, '-m', 'agents.train', *args], cwd=REPO, env=_env(),
      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
  deadline = time.time() + 180
  try:
    while not checkpoints.list_checkpoints(logdir):
      assert process.poll() is None, 'training ended before a checkpoint'
      assert time.time() < deadline, 'no checkpoint within 180 s'
      time.sleep(0.05)
  finally:
    process.send_signal(signal.SIGKILL)
    process.wait()
  killed_at = checkpoints.list_checkpoints(logdir)[-1][0]
  assert killed_at < total
  result = _run('agents.train', *args, '--resume')
  assert result.returncode == 0, result.stderr[-3000:]
  assert f'from step {killed_at}' in result.stdout
  assert _steps(logdir) == list(range(0, total + 1, ROLLOUT))
  assert checkpoints.list_checkpoints(logdir)[-1][0] == total
  # Resuming a finished run trains nothing and keeps the log.
  again = _run('agents.train', *args, '--resume')
  assert again.returncode == 0, again.stderr[-3000:]
  assert 'already at step' in again.stdout
  assert _steps(logdir) == list(range(0, total + 1, ROLLOUT))


def test_a_condition_trains_with_its_settings_and_resumes_only_with_it(
    tmp_path):
  logdir = str(tmp_path / 'run')
  args = (*FAST, '--condition=vertical+joint_limit+lr3e-5_after10',
          '--eval_episodes=0', f'--total_steps={ROLLOUT}', f'--logdir={logdir}')
  result = _run('agents.train', *args)
  assert result.returncode == 0, result.stderr[-3000:]
  with open(os.path.join(logdir, metrics.CONFIG_JSON)) as file:
    config = json.load(file)
  assert config['task_kwargs'] == {'config_overrides': {
      'disabled_surface': 'vertical', 'target_limit': 'joint_angle'}}
  assert (config['ppo_learning_rate'],
          config['ppo_learning_rate_after_successes']) == (3e-5, 10)
  again = _run('agents.train', *args, f'--total_steps={2 * ROLLOUT}',
               '--resume')
  assert again.returncode == 0, again.stderr[-3000:]
  assert f'from step {ROLLOUT}' in again.stdout
  plain = [a for a in args if not a.startswith('--condition')]
  refused = _run('agents.train', *plain, f'--total_steps={2 * ROLLOUT}',
                 '--resume')
  assert refused.returncode != 0
  assert 'Traceback' not in refused.stderr
  assert 'task_kwargs' in refused.stderr, refused.stderr


def test_a_resumed_run_keeps_the_row_it_was_gathering(tmp_path):
  """A checkpoint between two metrics rows carries what the next row has
  counted: resumed from it, the row equals the uninterrupted run's (32-step
  episodes end on rollout boundaries, and nothing is randomized below 10
  successes, so the resumed episodes are the same)."""
  logdir = str(tmp_path / 'whole')
  args = (*FAST, '--max_episode_steps=32', f'--eval_every={2 * ROLLOUT}',
          '--eval_episodes=0', f'--total_steps={4 * ROLLOUT}')
  result = _run('agents.train', *args, f'--logdir={logdir}')
  assert result.returncode == 0, result.stderr[-3000:]
  resumed = str(tmp_path / 'resumed')
  shutil.copytree(logdir, resumed)
  os.remove(checkpoints.checkpoint_path(resumed, 4 * ROLLOUT))
  state = checkpoints.load_training_state(
      checkpoints.checkpoint_path(resumed, 3 * ROLLOUT))
  assert len(state['window']['episodes']) == ROLLOUT // 32
  assert state['window']['timing']['steps'] == ROLLOUT
  result = _run('agents.train', *args, f'--logdir={resumed}', '--resume')
  assert result.returncode == 0, result.stderr[-3000:]
  assert f'from step {3 * ROLLOUT}' in result.stdout
  rows = [metrics.read_metrics(os.path.join(d, metrics.METRICS_CSV))[-1]
          for d in (logdir, resumed)]
  assert [r['step'] for r in rows] == [4 * ROLLOUT] * 2
  assert rows[0]['train_episodes'] == 2 * ROLLOUT // 32
  for column in ('train_episodes', 'train_mean_reward',
                 'train_controlled_share', 'train_disabled_share',
                 'train_mean_distance_moved_m', 'ppo_approx_kl'):
    assert np.isclose(rows[1][column], rows[0][column]), column


def test_evaluate_reads_a_checkpoint_and_writes_json(trained, tmp_path):
  logdir, _ = trained
  outputs = []
  for name in ('a.json', 'b.json'):
    output = str(tmp_path / name)
    result = _run('agents.evaluate', f'--checkpoint={logdir}',
                  '--episodes=2', '--max_episode_steps=25',
                  f'--output={output}')
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'success rate' in result.stdout and 'grab_right' in result.stdout
    # Piped output: no progress bar, no control characters.
    assert terminal.BAR_CHARACTER not in result.stdout + result.stderr
    assert '\x1b[' not in result.stdout + result.stderr
    with open(output) as file:
      outputs.append(json.load(file)['results'])
  (summary,) = outputs[0]
  assert summary['task'] == 'grab_right'
  assert summary['step'] == 3 * ROLLOUT
  assert summary['episodes'] == 2
  assert 0.0 <= summary['success_rate'] <= 1.0
  assert all(e['length'] <= 25 for e in summary['per_episode'])
  assert np.isclose(summary['mean_reward'],
                    np.mean([e['reward'] for e in summary['per_episode']]))
  assert outputs[0] == outputs[1]  # Deterministic policy, seeded env.


def test_colored_noise_resumes_where_it_was(tmp_path):
  """A run with --ppo_noise_color checkpoints where its noise's sequence
  is, and --resume continues from there, not from the seed."""
  logdir = str(tmp_path / 'run')
  args = (*FAST, '--ppo_noise_color=1', '--eval_episodes=0',
          f'--logdir={logdir}')
  result = _run('agents.train', *args, f'--total_steps={2 * ROLLOUT}')
  assert result.returncode == 0, result.stderr[-3000:]
  path = checkpoints.resolve_checkpoint(logdir)
  saved = checkpoints.load_training_state(path)['rng']['noise']
  config = configs.from_dict(dict(
      checkpoints.load_training_state(path)['config'].to_dict(),
      resume=True, total_steps=3 * ROLLOUT))
  noise = training.Trainer(config, log=lambda line: None).model.policy.noise
  assert noise.beta == 1.0 and noise.index == saved['index'] == ROLLOUT
  assert noise.rng.bit_generator.state == saved['rng']
  fresh = ppo.ColoredNoise(1.0, noise.shape, noise.length, seed=0)
  assert fresh.rng.bit_generator.state != saved['rng']


def test_a_run_starts_from_another_runs_checkpoint_with_new_updates(
    trained, tmp_path):
  """--start_from carries the policy, step and curriculum on; the new run
  trains with its own update settings and refuses any other change."""
  source, _ = trained
  logdir = str(tmp_path / 'bounded')
  args = (*FAST, f'--start_from={source}', f'--logdir={logdir}',
          '--ppo_learning_rate=1e-4', '--ppo_target_kl=0.01',
          f'--total_steps={4 * ROLLOUT}')
  result = _run('agents.train', *args)
  assert result.returncode == 0, result.stderr[-3000:]
  assert f'at step {3 * ROLLOUT}' in result.stdout
  rows = metrics.read_metrics(os.path.join(logdir, metrics.METRICS_CSV))
  assert [r['step'] for r in rows] == [3 * ROLLOUT, 4 * ROLLOUT]
  # Below 10 successes every evaluation episode is the same one: the first
  # row evaluates the source's last policy.
  before = metrics.read_metrics(os.path.join(source, metrics.METRICS_CSV))
  assert rows[0]['eval_mean_reward'] == before[-1]['eval_mean_reward']
  from stable_baselines3 import PPO  # pylint: disable=g-import-not-at-top
  model = PPO.load(checkpoints.resolve_checkpoint(logdir), device='cpu')
  assert (model.learning_rate, model.target_kl) == (1e-4, 0.01)
  assert model.num_timesteps == 4 * ROLLOUT
  with open(os.path.join(logdir, metrics.INVOCATIONS_JSONL)) as file:
    assert json.loads(file.readline())['start_step'] == 3 * ROLLOUT
  # The task is the checkpoint's; so is everything but the updates.
  refused = _run('agents.train', *args, f'--logdir={tmp_path / "other"}',
                 '--task_kwargs={"initial_successes": 5}')
  assert refused.returncode != 0
  assert ('--start_from: only the PPO update settings may differ'
          in refused.stderr and 'task_kwargs' in refused.stderr)
  assert 'Traceback' not in refused.stderr


def test_evaluate_sampled_draws_seeded_actions(trained, tmp_path):
  """--sampled runs the training distribution's draws: the same seed gives
  the same episodes, another seed and the mean action other ones."""
  logdir, _ = trained

  def per_episode(*flags):
    output = str(tmp_path / 'eval.json')
    result = _run('agents.evaluate', f'--checkpoint={logdir}',
                  '--episodes=2', '--max_episode_steps=25',
                  f'--output={output}', *flags)
    assert result.returncode == 0, result.stderr[-3000:]
    with open(output) as file:
      (summary,) = json.load(file)['results']
    return summary['actions'], [e['reward'] for e in summary['per_episode']]

  sampled = per_episode('--sampled')
  assert sampled[0] == 'sampled'
  assert per_episode('--sampled') == sampled
  assert per_episode('--sampled', '--seed=1')[1] != sampled[1]
  mean = per_episode()
  assert mean[0] == 'mean' and mean[1] != sampled[1]


def test_evaluate_refuses_to_sample_a_shipped_policy():
  result = _run('agents.evaluate', '--policy=pretrained:grab_right',
                '--sampled', '--episodes=1')
  assert result.returncode != 0
  assert '--sampled: a shipped policy keeps only its mean' in result.stderr
  assert 'Traceback' not in result.stderr


def test_a_checkpoint_policy_runs_on_the_threads_asked_for(trained):
  import torch  # pylint: disable=g-import-not-at-top
  logdir, _ = trained
  path = checkpoints.resolve_checkpoint(logdir)
  before = torch.get_num_threads()
  try:
    for threads, expected in ((1, 1), (0, len(os.sched_getaffinity(0)))):
      policy = episodes.load_checkpoint_policy(path, threads)
      assert torch.get_num_threads() == expected
      assert policy.step == 3 * ROLLOUT
  finally:
    torch.set_num_threads(before)


def test_evaluate_on_a_terminal_counts_episodes_and_video_frames(trained,
                                                                  tmp_path):
  logdir, _ = trained
  status, output = terminal.run(
      [sys.executable, '-m', 'agents.evaluate', f'--checkpoint={logdir}',
       '--episodes=2', '--max_episode_steps=10',
       f'--video={tmp_path / "v.mp4"}'],
      cwd=REPO, env=_env(), timeout=240)
  assert status == 0, output[-3000:]
  assert 'success rate' in output
  assert terminal.BAR_CHARACTER in output
  assert 'grab_right episodes' in output and '2/2' in output
  # 10 steps at 30 fps: frames at steps 0, 4, 7 and 10.
  assert 'video frames' in output and '4/4' in output


def test_learning_rate_log_std_and_gamma_deviations_reach_the_model_and_resume(
    tmp_path):
  logdir = str(tmp_path / 'run')
  args = (*FAST, '--eval_episodes=0', '--ppo_learning_rate=3e-5',
          '--ppo_log_std_init=-1', '--ppo_gamma=0.995', f'--logdir={logdir}')
  result = _run('agents.train', *args, f'--total_steps={ROLLOUT}')
  assert result.returncode == 0, result.stderr[-3000:]
  result = _run('agents.train', *args, f'--total_steps={2 * ROLLOUT}',
                '--resume')
  assert result.returncode == 0, result.stderr[-3000:]
  path = checkpoints.list_checkpoints(logdir)[-1][1]
  state = checkpoints.load_training_state(path)
  assert state['step'] == 2 * ROLLOUT
  assert state['config'].ppo_learning_rate == 3e-5
  from stable_baselines3 import PPO  # pylint: disable=g-import-not-at-top
  model = PPO.load(path, device='cpu')
  assert model.learning_rate == 3e-5
  assert model.gamma == 0.995
  assert model.policy.optimizer.param_groups[0]['lr'] == pytest.approx(3e-5)
  # The initial log-std, moved by two small updates only (SB3's is 0).
  assert state['config'].ppo_log_std_init == -1
  np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -1,
                             atol=0.01)


def test_metrics_report_each_updates_kl_and_a_target_kl_stops_it(tmp_path):
  epochs = {}
  for name, extra in (('free', ()), ('limited', ('--ppo_target_kl=1e-9',))):
    logdir = str(tmp_path / name)
    result = _run('agents.train', *FAST, '--eval_episodes=0',
                  '--ppo_n_epochs=3', f'--total_steps={2 * ROLLOUT}',
                  f'--logdir={logdir}', *extra)
    assert result.returncode == 0, result.stderr[-3000:]
    rows = metrics.read_metrics(os.path.join(logdir, metrics.METRICS_CSV))
    assert np.isnan(rows[0]['ppo_approx_kl'])  # Step 0: no update yet.
    assert all(r['ppo_approx_kl'] > 0 for r in rows[1:])
    assert all(0 <= r['ppo_clip_fraction'] <= 1 for r in rows[1:])
    epochs[name] = [r['ppo_epochs'] for r in rows[1:]]
  # Rows at ROLLOUT and 2 * ROLLOUT; the update after the last rollout ends
  # the run and counts in its last row.
  assert epochs['free'] == [3, 3]
  # A KL limit no update can keep stops each after its first minibatch.
  assert epochs['limited'] == [1, 1]


def test_a_target_kl_and_a_rate_switch_at_the_curriculum_count_asked_for(
    tmp_path):
  """--ppo_target_kl_after_successes=N and --ppo_learning_rate_after_
  successes=N keep SB3's update below N curriculum successes and switch to
  the flags' from N on (the run starts at 5)."""
  from stable_baselines3 import PPO  # pylint: disable=g-import-not-at-top
  for after, bound, rate in ((5, 0.01, 1e-4), (6, None, 3e-4)):
    logdir = str(tmp_path / f'after_{after}')
    result = _run('agents.train', *FAST, '--eval_episodes=0',
                  '--task_kwargs={"initial_successes": 5}',
                  '--ppo_target_kl=0.01', '--ppo_learning_rate=1e-4',
                  f'--ppo_target_kl_after_successes={after}',
                  f'--ppo_learning_rate_after_successes={after}',
                  f'--total_steps={ROLLOUT}', f'--logdir={logdir}')
    assert result.returncode == 0, result.stderr[-3000:]
    (row,) = metrics.read_metrics(os.path.join(logdir, metrics.METRICS_CSV))[1:]
    assert row['curriculum_successes'] == 5
    model = PPO.load(checkpoints.resolve_checkpoint(logdir), device='cpu')
    assert model.target_kl == bound
    assert model.policy.optimizer.param_groups[0]['lr'] == pytest.approx(rate)
  for flag, needs in (('--ppo_target_kl_after_successes=10',
                       'needs the bound it turns on, --ppo_target_kl'),
                      ('--ppo_learning_rate_after_successes=10',
                       'needs the rate it turns to, --ppo_learning_rate')):
    refused = _run('agents.train', *FAST, flag,
                   f'--logdir={tmp_path / "refused"}')
    assert refused.returncode != 0
    assert needs in refused.stderr


def test_resuming_a_run_whose_metrics_lack_a_column_keeps_its_rows(tmp_path):
  path = str(tmp_path / metrics.METRICS_CSV)
  old_columns = [c for c in metrics.METRICS_COLUMNS if c != 'ppo_epochs']
  metrics.write_csv(path, old_columns, [dict(step=0, train_episodes=0),
                                        dict(step=10, train_episodes=2)])
  metrics.append_metrics(path, dict(step=20, train_episodes=3, ppo_epochs=4))
  rows = metrics.read_metrics(path)
  assert [r['step'] for r in rows] == [0, 10, 20]
  assert [r['train_episodes'] for r in rows] == [0, 2, 3]
  assert np.isnan(rows[1]['ppo_epochs']) and rows[2]['ppo_epochs'] == 4
  metrics.write_csv(path, ['step', 'bogus'], [dict(step=0, bogus=1)])
  with pytest.raises(ValueError, match='bogus'):
    metrics.append_metrics(path, dict(step=10))


def test_a_run_records_its_command_and_commit(trained):
  logdir, _ = trained
  with open(os.path.join(logdir, metrics.INVOCATIONS_JSONL)) as file:
    (line,) = [json.loads(text) for text in file]
  assert line['command'][:4] == ['python', '-m', 'agents.train', FAST[0]]
  assert line['start_step'] == 0
  commit, _ = metrics.source_commit()
  assert line['commit'] == commit and len(commit) == 40


def test_evaluation_reports_the_distance_x_moved_toward_g(trained, tmp_path):
  logdir, _ = trained
  output = str(tmp_path / 'eval.json')
  result = _run('agents.evaluate', f'--checkpoint={logdir}', '--episodes=2',
                '--max_episode_steps=30', f'--output={output}')
  assert result.returncode == 0, result.stderr[-3000:]
  assert 'distance moved (m)' in result.stdout
  with open(output) as file:
    (summary,) = json.load(file)['results']
  episodes = summary['per_episode']
  for episode in episodes:
    assert episode['distance_moved_m'] == pytest.approx(
        episode['start_distance_m'] - episode['end_distance_m'])
  # grab_right's P_2 starts 0.71 m from the palm (tests/test_solvable.py).
  assert episodes[0]['start_distance_m'] == pytest.approx(0.71, abs=0.02)
  assert summary['mean_distance_moved_m'] == pytest.approx(
      np.mean([e['distance_moved_m'] for e in episodes]))
  assert sum(summary['outcomes'].values()) == 2
  assert 'outcomes' in result.stdout


def _episode(success=False, failure_reason=None, truncated=False):
  return dict(reward=0.0, length=10, success=success,
              failure=failure_reason is not None,
              failure_reason=failure_reason, truncated=truncated,
              time_to_success_s=0.1 if success else None,
              start_distance_m=0.5, end_distance_m=0.4, distance_moved_m=0.1)


def test_a_summary_counts_how_the_episodes_ended():
  results = ([_episode(truncated=True)] * 3 + [_episode(success=True)] * 2
             + [_episode(failure_reason='dropped')] * 4
             + [_episode(failure_reason='disabled_too_long')])
  summary = episodes.summarize_episodes(results)
  assert summary['outcomes'] == {'success': 2, 'dropped': 4,
                                 'disabled_too_long': 1, 'step_limit': 3}
  assert list(summary['outcomes']) == ['success', 'dropped',
                                       'disabled_too_long', 'step_limit']
  assert summary['success_rate'] == pytest.approx(0.2)
  assert episodes.summarize_episodes([])['outcomes'] == {}


def test_a_shipped_policy_acts_as_its_checkpoint(trained, tmp_path):
  logdir, _ = trained
  from agents import ppo  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  directory = str(tmp_path / 'policies')
  assert policies.export(logdir, directory, source='test') == 'grab_right'
  assert policies.shipped_tasks(directory) == ('grab_right',)
  size = sum(os.path.getsize(os.path.join(directory, name))
             for name in os.listdir(directory))
  assert size < 8e6  # the actor only, float16.
  policy = policies.load('pretrained:grab_right', directory)
  assert policy.metadata['step'] == 3 * ROLLOUT
  assert policy.metadata['task_kwargs'] == {}
  model = ppo.PPO.load(checkpoints.resolve_checkpoint(logdir), device='cpu')
  env = vec_envs.make_env('grab_right')
  observation, _ = env.reset(seed=0)
  for _ in range(5):
    expected = model.predict(observation, deterministic=True)[0]
    np.testing.assert_allclose(policy(observation), expected, atol=0.02)
    observation, *_ = env.step(expected)
  env.close()
  with pytest.raises(policies.UnknownPolicyError, match='grab_right'):
    policies.load('pretrained:bend', directory)


@pytest.mark.parametrize('module, args', [
    ('agents.evaluate', ('--policy=pretrained:no_such_task',)),
    ('agents.render', ('--policy=pretrained:no_such_task',
                       '--snapshot=/tmp/never.png')),
])
def test_an_unknown_shipped_policy_is_refused(module, args):
  result = _run(module, *args)
  assert result.returncode != 0
  assert "No shipped policy for 'no_such_task'; shipped:" in result.stderr
  assert 'Traceback' not in result.stderr


def test_evaluate_initial_successes_is_passed_or_noted(trained, tmp_path):
  logdir, _ = trained
  output = str(tmp_path / 'eval.json')
  result = _run('agents.evaluate', f'--checkpoint={logdir}', '--episodes=1',
                '--max_episode_steps=5', '--initial_successes=1000',
                f'--output={output}')
  assert result.returncode == 0, result.stderr[-3000:]
  with open(output) as file:
    (summary,) = json.load(file)['results']
  assert summary['initial_successes'] == 1000
  assert summary['task_kwargs']['initial_successes'] == 1000


def test_parallel_envs_train(tmp_path):
  logdir = str(tmp_path / 'run')
  result = _run('agents.train', *FAST, '--n_envs=2', '--ppo_n_steps=64',
                f'--total_steps={2 * ROLLOUT}', f'--logdir={logdir}')
  assert result.returncode == 0, result.stderr[-3000:]
  assert _steps(logdir) == [0, ROLLOUT, 2 * ROLLOUT]
  assert checkpoints.load_training_state(checkpoints.resolve_checkpoint(
      logdir))['config'].n_envs == 2


def test_checkpoint_write_is_atomic(tmp_path):
  """A write interrupted before its rename leaves the previous checkpoint
  intact and is invisible to `list_checkpoints`."""

  class FakeModel:

    def __init__(self, payload):
      self.payload = payload

    def save(self, buffer):
      with zipfile.ZipFile(buffer, 'w') as archive:
        archive.writestr('data', self.payload)

  logdir = str(tmp_path)
  state = dict(format=checkpoints.CHECKPOINT_FORMAT, step=10)
  checkpoints.save_checkpoint(FakeModel('first'), state, logdir, 10)
  original_replace = os.replace

  def killed(*args):
    raise KeyboardInterrupt('killed before the rename')

  os.replace = killed
  try:
    with pytest.raises(KeyboardInterrupt):
      checkpoints.save_checkpoint(FakeModel('second'), dict(state, step=20),
                             logdir, 20)
  finally:
    os.replace = original_replace
  assert [s for s, _ in checkpoints.list_checkpoints(logdir)] == [10]
  assert checkpoints.load_training_state(
      checkpoints.resolve_checkpoint(logdir))['step'] == 10
  checkpoints.remove_temporary_checkpoints(logdir)
  assert os.listdir(checkpoints.checkpoint_dir(logdir)) == ['ckpt_0000000010.zip']


def test_plot_over_seeds_aligns_steps(tmp_path):
  logdirs = []
  for seed, scale in enumerate((1.0, 3.0)):
    logdir = str(tmp_path / f'seed_{seed}')
    os.makedirs(logdir)
    for step in (0, 100, 200) + ((300,) if seed else ()):
      metrics.append_metrics(os.path.join(logdir, metrics.METRICS_CSV), dict(
          step=step, eval_success_rate=scale * step / 1000,
          train_mean_reward=scale * step))
    logdirs.append(logdir)
  steps, values = curves.aligned(logdirs, 'train_mean_reward')
  np.testing.assert_array_equal(steps, [0, 100, 200])
  np.testing.assert_array_equal(values, [[0, 100, 200], [0, 300, 600]])
  output = str(tmp_path / 'curves.png')
  curves.plot_runs(logdirs, output)
  assert os.path.getsize(output) > 1000


@pytest.mark.parametrize('module,args,message', [
    ('agents.train', ('--task=nope',), 'value should be one of'),
    ('agents.train', ('--task=pull', '--n_envs=0'), 'n_envs'),
    ('agents.train', ('--task=pull', '--total_steps=-5'), 'total_steps'),
    ('agents.train', ('--task=pull', '--task_kwargs={bad'), 'JSON object'),
    ('agents.train', ('--task=pull', '--task_kwargs={"bogus": 1}'),
     'does not accept'),
    ('agents.train', ('--total_steps=10',), '--task'),
    ('agents.train', ('--task=pull', '--device=bogus'), 'not a torch device'),
    ('agents.train', ('--task=end_tip_control', '--warm_start'),
     "no gait for 'end_tip_control'"),
    ('agents.train', ('--task=grab_left', '--warm_start',
                      '--warm_start_gaits=/nonexistent.json'),
     'No such file'),
    ('agents.evaluate', ('--checkpoint=/nonexistent/run',), 'neither'),
])
def test_bad_flags_exit_with_a_clear_message(module, args, message, tmp_path):
  result = _run(module, *args, f'--logdir={tmp_path}' if module ==
                'agents.train' else '--episodes=1', timeout=120)
  assert result.returncode != 0
  assert message in result.stdout + result.stderr
  assert 'Traceback' not in result.stderr


def test_existing_run_needs_resume(trained):
  logdir, _ = trained
  result = _run('agents.train', *FAST, '--total_steps=256',
                f'--logdir={logdir}')
  assert result.returncode != 0
  assert '--resume' in result.stderr
  assert 'Traceback' not in result.stderr


def test_evaluate_video_and_render_run_the_checkpoint(trained, tmp_path):
  """`evaluate --video` records the first evaluation episode; `render
  --policy=<checkpoint>` runs the same policy. Needs offscreen GL."""
  from dexdlo_suite import rendering  # pylint: disable=g-import-not-at-top
  try:
    rendering.select_backend()
  except rendering.RenderBackendError as error:
    pytest.skip(f'no offscreen GL backend: {error}')
  logdir, _ = trained
  video = str(tmp_path / 'eval.mp4')
  output = str(tmp_path / 'eval.json')
  result = _run('agents.evaluate', f'--checkpoint={logdir}', '--episodes=1',
                '--max_episode_steps=30', f'--output={output}',
                f'--video={video}')
  assert result.returncode == 0, result.stderr[-3000:]
  with open(output) as file:
    (summary,) = json.load(file)['results']
  # 30 control steps at 30 fps: frames at steps 0, 4, 7, ..., 30.
  assert summary['video']['frames'] == 10
  assert summary['video']['steps'] == 30
  assert summary['video']['return'] == pytest.approx(summary['mean_reward'])
  assert os.path.getsize(video) > 0
  rendered = str(tmp_path / 'render.mp4')
  result = _run('agents.render', '--task=grab_right', f'--policy={logdir}',
                '--max_steps=10', f'--output={rendered}')
  assert result.returncode == 0, result.stderr[-3000:]
  assert os.path.getsize(rendered) > 0


def test_kills_at_random_moments_never_corrupt_a_checkpoint(tmp_path):
  """SIGKILL at random moments (a checkpoint is written every iteration, so
  some kills land mid-write): every checkpoint left is readable, and a final
  --resume completes the run with the exact step sequence."""
  from stable_baselines3 import PPO  # pylint: disable=g-import-not-at-top
  logdir = str(tmp_path / 'run')
  total = 12 * ROLLOUT
  args = (*FAST, f'--total_steps={total}', f'--logdir={logdir}', '--resume')
  rng = np.random.default_rng(0)
  for delay in rng.uniform(0.0, 2.0, size=3):
    before = [step for step, _ in checkpoints.list_checkpoints(logdir)]
    process = subprocess.Popen(
        [sys.executable, '-m', 'agents.train', *args], cwd=REPO, env=_env(),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 180
    try:
      # Wait for this run's first new checkpoint, then kill at random.
      while [s for s, _ in checkpoints.list_checkpoints(logdir)] == before:
        if process.poll() is not None:
          break
        assert time.time() < deadline, 'no checkpoint within 180 s'
        time.sleep(0.02)
      time.sleep(delay)
    finally:
      process.send_signal(signal.SIGKILL)
      process.wait()
    for step, path in checkpoints.list_checkpoints(logdir):
      assert checkpoints.load_training_state(path)['step'] == step
      assert PPO.load(path, device='cpu').num_timesteps == step
  result = _run('agents.train', *args)
  assert result.returncode == 0, result.stderr[-3000:]
  assert _steps(logdir) == list(range(0, total + 1, ROLLOUT))
  assert checkpoints.list_checkpoints(logdir)[-1][0] == total


def test_vec_env_workers_are_pinned_one_per_core():
  import functools  # pylint: disable=g-import-not-at-top
  import gymnasium  # pylint: disable=g-import-not-at-top
  factory = functools.partial(gymnasium.make, 'CartPole-v1')
  cpus = sorted(os.sched_getaffinity(0))
  assert vec_envs.worker_cpus(3) == [cpus[i % len(cpus)] for i in range(3)]
  pinned = vec_envs.make_vec_env(factory, 2, seed=0)
  plain = vec_envs.make_vec_env(factory, 2, seed=0, pin_workers=False)
  try:
    assert [os.sched_getaffinity(p.pid) for p in pinned.processes] == [
        {cpus[0]}, {cpus[1 % len(cpus)]}]
    assert [os.sched_getaffinity(p.pid) for p in plain.processes] == [
        set(cpus)] * 2
    # Pinning changes where the workers run, not what they compute.
    actions = np.zeros((5, 2), int)
    for vec in (pinned, plain):
      vec.reset()
    for action in actions:
      for a, b in zip(pinned.step(action), plain.step(action)):
        if isinstance(a, np.ndarray):
          np.testing.assert_array_equal(a, b)
  finally:
    pinned.close()
    plain.close()
  assert type(vec_envs.make_vec_env(factory, 1, seed=0)).__name__ == (
      'DummyVecEnv')
  assert os.sched_getaffinity(0) == set(cpus)  # this process: untouched.


def _shipped():
  from agents import policies  # pylint: disable=g-import-not-at-top
  return policies.shipped_tasks()


@pytest.mark.long
@pytest.mark.parametrize('task', _shipped())
def test_each_shipped_policy_keeps_half_its_recorded_success(task):
  """A physics change that breaks what a shipped policy learned shows here:
  over 20 deterministic episodes at the evaluation's randomization level it
  must reach at least half the success rate recorded when it was shipped."""
  from agents import evaluation  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  metadata = policies.load(task).metadata
  summary, *_ = evaluation.evaluate_pretrained(
      policies.PREFIX + task, episodes=20, seed=0,
      initial_successes=metadata['eval_initial_successes'])
  assert summary['success_rate'] >= 0.5 * metadata['success_rate']
