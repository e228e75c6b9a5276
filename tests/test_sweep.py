"""agents.sweep end to end on a local Ray, with tiny trials.

One sweep of 3 trials (grab_right, seeds 0-2, 384 steps each, one at a time)
is killed with SIGKILL (its whole process group: the driver and Ray's
processes) while the second trial trains, then run again with the same
command. The third trial's folder holds a corrupt checkpoint, so it fails.
The tests read what the two runs left: the trial folders, summary.csv, the
figure, the progress lines, the resume, the failure, and a plain agents.train
run with the same flags.
"""

import csv
import dataclasses
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from agents import checkpoints
from agents import common
from agents import configs
from agents import metrics
from agents import experiments
from dexdlo_suite import suite

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROLLOUT = 128  # --ppo_n_steps: steps per PPO iteration (one environment).
TOTAL = 3 * ROLLOUT
TINY = (f'--total_steps={TOTAL}', f'--ppo_n_steps={ROLLOUT}',
        '--ppo_batch_size=64', '--ppo_n_epochs=1', f'--eval_every={ROLLOUT}',
        '--eval_episodes=1', '--max_episode_steps=40',
        f'--checkpoint_every={ROLLOUT}')
SWEEP = ('--experiment=main', '--tasks=grab_right', '--seeds=3',
         '--max_concurrent=1', '--noprogress_bar', *TINY)
# agents.train's columns that measure time, which no two runs share.
_CLOCK_COLUMNS = ('steps_per_second', 'rollout_seconds', 'update_seconds',
                  'eval_seconds', 'wall_seconds')

needs_ray = pytest.mark.skipif(
    importlib.util.find_spec('ray') is None,
    reason="Ray Tune is not installed (pip install -e '.[sweep]')")


def _env():
  env = dict(os.environ)
  env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
  return env


def _run(module, *args, timeout=600):
  return subprocess.run([sys.executable, '-m', module, *args], cwd=REPO,
                        env=_env(), capture_output=True, text=True,
                        timeout=timeout, check=False)


def _trial(root, seed):
  return os.path.join(root, 'grab_right', 'full', f'seed_{seed}')


def _steps(logdir):
  return [int(row['step']) for row in experiments.trial_metrics(logdir)]


def _read(path):
  with open(path, 'rb') as file:
    return file.read()


def _invocations(logdir):
  with open(os.path.join(logdir, metrics.INVOCATIONS_JSONL)) as file:
    return [json.loads(line) for line in file]


@pytest.fixture(name='sweep', scope='module')
def fixture_sweep(tmp_path_factory):
  root = str(tmp_path_factory.mktemp('sweep') / 'main')
  # Seed 2's folder holds a corrupt checkpoint: that trial fails.
  corrupt = checkpoints.checkpoint_path(_trial(root, 2), ROLLOUT)
  os.makedirs(os.path.dirname(corrupt))
  with open(corrupt, 'w') as file:
    file.write('not a checkpoint\n')
  command = [sys.executable, '-m', 'agents.sweep', *SWEEP, f'--logdir={root}']
  first = subprocess.Popen(command, cwd=REPO, env=_env(), text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           start_new_session=True)
  second_trial = _trial(root, 1)
  deadline = time.time() + 400
  try:
    while not checkpoints.list_checkpoints(second_trial):
      assert first.poll() is None, 'the sweep ended before the kill'
      assert time.time() < deadline, 'no checkpoint of seed 1 within 400 s'
      time.sleep(0.05)
  finally:
    os.killpg(first.pid, signal.SIGKILL)  # The driver and Ray's processes.
    first_output = first.communicate()[0]
  killed_at = checkpoints.list_checkpoints(second_trial)[-1][0]
  finished = _trial(root, 0)
  before = {name: _read(os.path.join(finished, name))
            for name in (metrics.METRICS_CSV, metrics.INVOCATIONS_JSONL)}
  before['checkpoints'] = checkpoints.list_checkpoints(finished)
  second = _run('agents.sweep', *SWEEP, f'--logdir={root}')
  return dict(root=root, first=first_output, second=second,
              killed_at=killed_at, finished_before=before)


def _summary(root):
  with open(os.path.join(root, experiments.SUMMARY_CSV), newline='') as file:
    return {int(row['seed']): row for row in csv.DictReader(file)}


@needs_ray
def test_a_sweep_writes_trial_folders_summary_and_figure(sweep):
  root = sweep['root']
  for seed in (0, 1):
    logdir = _trial(root, seed)
    for name in (metrics.METRICS_CSV, metrics.CONFIG_JSON, metrics.CURVES_PNG,
                 metrics.INVOCATIONS_JSONL, experiments.TRIAL_JSON,
                 experiments.TRIAL_LOG):
      assert os.path.isfile(os.path.join(logdir, name)), name
    assert any(name.startswith('events.') for name in
               os.listdir(os.path.join(logdir, 'tensorboard')))
    assert checkpoints.list_checkpoints(logdir)[-1][0] == TOTAL
    assert _steps(logdir) == list(range(0, TOTAL + 1, ROLLOUT))
    with open(os.path.join(logdir, experiments.TRIAL_JSON)) as file:
      record = json.load(file)
    assert record['name'] == f'grab_right/full/seed_{seed}'
    assert record['train_command'][:3] == ['python', '-m', 'agents.train']
  summary = _summary(root)
  assert list(summary) == [0, 1, 2]
  assert set(next(iter(summary.values()))) == set(experiments.SUMMARY_COLUMNS)
  for seed in (0, 1):
    row = summary[seed]
    assert (row['task'], row['condition'], row['status'], row['steps']) == (
        'grab_right', 'full', 'finished', str(TOTAL))
    assert 0.0 <= float(row['final_eval_success_rate']) <= 1.0
    assert float(row['best_eval_success_rate']) >= float(
        row['final_eval_success_rate'])
    assert math.isfinite(float(row['final_eval_mean_reward']))
    assert float(row['wall_seconds']) > 0
    assert row['error'] == ''
  figure = os.path.join(root, 'main.png')
  assert _read(figure)[:8] == b'\x89PNG\r\n\x1a\n'


@needs_ray
def test_a_rerun_skips_the_finished_trial_and_resumes_the_killed_one(sweep):
  root, killed_at = sweep['root'], sweep['killed_at']
  assert 0 < killed_at < TOTAL
  # The finished trial trained no step more: the same metrics, checkpoints
  # and invocations as before the re-run.
  finished = _trial(root, 0)
  before = sweep['finished_before']
  assert _read(os.path.join(finished, metrics.METRICS_CSV)) == before[
      metrics.METRICS_CSV]
  assert _read(os.path.join(finished, metrics.INVOCATIONS_JSONL)) == before[
      metrics.INVOCATIONS_JSONL]
  assert checkpoints.list_checkpoints(finished) == before['checkpoints']
  # The killed one continued from its newest checkpoint, no step repeated
  # or skipped.
  resumed = _trial(root, 1)
  assert [line['start_step'] for line in _invocations(resumed)] == [
      0, killed_at]
  assert _steps(resumed) == list(range(0, TOTAL + 1, ROLLOUT))
  assert f'grab_right/full/seed_1: resumed from step {killed_at}' in (
      sweep['second'].stdout)


@needs_ray
def test_progress_has_a_line_per_trial_event(sweep):
  first = sweep['first']
  for event in ('started', f'evaluated at step {ROLLOUT}: success',
                f'finished at step {TOTAL}'):
    assert f'grab_right/full/seed_0: {event}' in first, first
  assert 'grab_right/full/seed_1: started' in first, first
  assert 'Traceback' not in first, first


@needs_ray
def test_a_failed_trial_leaves_its_error_and_the_others_go_on(sweep):
  root, second = sweep['root'], sweep['second']
  assert second.returncode == 1, second.stdout + second.stderr
  assert 'Error: 1 of 3 trials failed' in second.stderr, second.stderr
  failed = _trial(root, 2)
  with open(os.path.join(failed, experiments.ERROR_TXT)) as file:
    error = file.read()
  assert 'Traceback' in error
  assert 'is not a dexdlo training checkpoint' in error
  row = _summary(root)[2]
  assert row['status'] == 'failed'
  assert 'is not a dexdlo training checkpoint' in row['error']
  assert 'grab_right/full/seed_2: failed: ' in second.stdout
  assert [r['status'] for r in _summary(root).values()] == [
      'finished', 'finished', 'failed']


@needs_ray
def test_a_trial_gives_the_metrics_of_agents_train(sweep, tmp_path):
  """A sweep trial's torch threads are --cpus_per_trial (1): agents.train
  with the same flags and thread count logs the same metrics."""
  plain = str(tmp_path / 'plain')
  result = _run('agents.train', '--task=grab_right', '--seed=0', *TINY,
                '--torch_threads=1', '--update_threads=1',
                '--noprogress_bar', f'--logdir={plain}')
  assert result.returncode == 0, result.stderr[-3000:]
  trial_rows = experiments.trial_metrics(_trial(sweep['root'], 0))
  plain_rows = experiments.trial_metrics(plain)
  assert len(trial_rows) == len(plain_rows) == TOTAL // ROLLOUT + 1
  for trial_row, plain_row in zip(trial_rows, plain_rows):
    for column in metrics.METRICS_COLUMNS:
      if column in _CLOCK_COLUMNS:
        continue
      a, b = trial_row[column], plain_row[column]
      assert a == b or (math.isnan(a) and math.isnan(b)), (column, a, b)


@needs_ray
def test_another_sweep_on_the_same_logdir_is_refused(sweep):
  args = [a for a in SWEEP if not a.startswith('--seeds')]
  result = _run('agents.sweep', *args, '--seeds=2',
                f'--logdir={sweep["root"]}')
  assert result.returncode == 1
  assert 'holds another sweep' in result.stderr, result.stderr
  assert '--seeds: 3 there, 2 now' in result.stderr, result.stderr


@pytest.mark.parametrize('args, message', [
    (('--experiment=main_results',),
     "--experiment='main_results' is not an experiment; valid: main, "
     'reward_ablation, observation_ablation, from_scratch.'),
    (('--experiment=reward_ablation', '--tasks=grab_right,bend'),
     "--tasks: 'bend' not in experiment 'reward_ablation'; valid: "
     'grab_right.'),
    (('--experiment=observation_ablation', '--conditions=full,no_palms'),
     "--conditions: 'no_palms' not in experiment 'observation_ablation'; "
     'valid: full, no_palm, no_joint_velocities, nine_keypoints, '
     'no_palm+no_joint_velocities, '
     'no_palm+no_joint_velocities+nine_keypoints.'),
])
def test_an_unknown_experiment_task_or_condition_lists_the_valid_ones(
    args, message, tmp_path):
  result = _run('agents.sweep', *args, f'--logdir={tmp_path / "sweep"}',
                timeout=120)
  assert result.returncode == 1
  assert f'Error: {message}' in result.stderr, result.stderr
  assert 'Traceback' not in result.stderr
  assert not (tmp_path / 'sweep').exists()


def test_the_experiments_are_the_papers():
  assert list(experiments.EXPERIMENTS) == [
      'main', 'reward_ablation', 'observation_ablation', 'from_scratch']
  main = experiments.get('main')
  assert main.tasks == suite.TASK_NAMES
  assert [c.name for c in main.conditions] == ['full']
  kwargs = lambda name: {c.name: dict(c.task_kwargs) for c in
                         experiments.get(name).conditions}
  assert experiments.get('reward_ablation').tasks == ('grab_right',)
  assert kwargs('reward_ablation') == {
      'full': {},
      'no_controlled_gating': {'reward_ablations': ['no_controlled_gating']},
      'no_disabled': {'reward_ablations': ['no_disabled']},
      'no_controlled_gating+no_disabled': {
          'reward_ablations': ['no_controlled_gating', 'no_disabled']}}
  assert experiments.get('observation_ablation').tasks == ('grab_right',)
  removed = {name: value.get('observation_ablations', []) for name, value
             in kwargs('observation_ablation').items()}
  assert removed == {
      'full': [], 'no_palm': ['no_palm'],
      'no_joint_velocities': ['no_joint_velocities'],
      'nine_keypoints': ['nine_keypoints'],
      'no_palm+no_joint_velocities': ['no_palm', 'no_joint_velocities'],
      'no_palm+no_joint_velocities+nine_keypoints': [
          'no_palm', 'no_joint_velocities', 'nine_keypoints']}


def test_every_condition_builds_its_tasks():
  """The registry's task kwargs are ones the tasks accept, and each
  observation ablation removes what the paper says: of the 393 values, ①
  103, ② 24 and ③ 192 (of which 64 are DLO-palm values that ① removes
  too, so ①②③ leaves 393 - 103 - 24 - 128)."""
  sizes = {}
  for experiment in experiments.EXPERIMENTS.values():
    for condition in experiment.conditions:
      for task in experiment.tasks[:1]:
        env = suite.load('dexdlo', task,
                         task_kwargs=dict(condition.task_kwargs))
        sizes[experiment.name, condition.name] = sum(
            int(math.prod(spec.shape))
            for spec in env.observation_spec().values())
        env.close()
  observation = {name: size for (experiment, name), size in sizes.items()
                 if experiment == 'observation_ablation'}
  assert observation == {
      'full': 393, 'no_palm': 290, 'no_joint_velocities': 369,
      'nine_keypoints': 201, 'no_palm+no_joint_velocities': 266,
      'no_palm+no_joint_velocities+nine_keypoints': 138}


def test_from_scratch_trials_train_the_reading_and_settings_they_name(
    tmp_path):
  experiment = experiments.get('from_scratch')
  assert experiment.tasks == ('grab_left', 'grab_right', 'pull')
  conditions = {c.name: c for c in experiment.conditions}
  assert list(conditions)[:2] == ['paper', 'normalized']
  assert 'vertical+joint_limit+normalized+kl0.02' in conditions
  settings = experiments.Settings(train=dict(total_steps=2048))
  for name, condition in conditions.items():
    trial = experiments.Trial('grab_left', condition, 0)
    config = experiments.train_config(trial, str(tmp_path), settings)
    command = experiments.train_command(config)
    overrides = config.task_kwargs.get('config_overrides', {})
    parts = [] if name == 'paper' else name.split('+')
    task_overrides = experiments.TASK_OVERRIDES
    readings = [r for r in parts if r in task_overrides]
    assert len(readings) + sum(
        p in experiments.TRAINING_SETTINGS for p in parts) == len(parts)
    # Each reading named sets its field, and nothing else is set.
    expected = {}
    for reading in readings:
      expected.update(task_overrides[reading])
    assert overrides == expected, name
    normalize = ('observation_and_reward' if 'normalized' in parts else
                 'observation' if 'obs_normalized' in parts else 'none')
    assert config.normalize == normalize, name
    assert (f'--normalize={normalize}' in command) == (normalize != 'none')
    limit = (0.02 if {'kl0.02', 'kl0.02_after10'} & set(parts) else 0.05
             if 'kl0.05' in parts else None)
    assert config.ppo_target_kl == limit, name
    assert config.ppo_kwargs.get('target_kl') == limit
    assert (f'--ppo_target_kl={limit}' in command) == (limit is not None)
    rate = (1e-4 if 'lr1e-4' in parts else 3e-5 if 'lr3e-5_after10' in parts
            else None)
    assert config.ppo_learning_rate == rate, name
    assert (f'--ppo_learning_rate={rate}' in command) == (rate is not None)
    assert config.ppo_learning_rate_after_successes == (
        10 if 'lr3e-5_after10' in parts else 0), name
    assert config.ppo_use_sde == ('sde' in parts), name
    log_std = {'std0.37': -1.0, 'std0.14': -2.0}
    assert config.ppo_log_std_init == next(
        (log_std[p] for p in parts if p in log_std), None), name
    assert config.ppo_target_kl_after_successes == (
        10 if 'kl0.02_after10' in parts else 0), name
    color = {'colored0.5': 0.5, 'pink': 1.0}
    assert config.ppo_noise_color == next(
        (color[p] for p in parts if p in color), None), name
    gamma = 0.995 if 'gamma0.995' in parts else None
    assert config.ppo_gamma == gamma, name
    assert config.ppo_kwargs.get('gamma') == gamma
  # The readings' values are those the task accepts.
  env = suite.load('dexdlo', 'grab_left', task_kwargs=dict(
      conditions['vertical+smooth+contact+joint_limit'].task_kwargs))
  config = env.task.config
  assert (config.disabled_surface, config.dlo_capsules, config.dlo_contact,
          config.target_limit) == ('vertical', 'overlapping', 'hand',
                                   'joint_angle')
  env.close()
  env = suite.load('dexdlo', 'grab_left', task_kwargs=dict(
      conditions['vertical+change+normalized+kl0.02'].task_kwargs))
  assert env.task.config.action == 'target_change'
  env.close()


def test_agents_train_condition_trains_as_the_conditions_trial(tmp_path):
  """--condition=<name> gives the config of that from_scratch trial, other
  task kwargs kept; a setting given twice or an unknown name is refused."""
  name = 'vertical+joint_limit+lr3e-5_after10'
  condition = experiments.get('from_scratch').condition(name)
  trial = experiments.Trial('grab_left', condition, 1)
  settings = experiments.Settings(train=dict(total_steps=4096))
  expected = experiments.train_config(trial, str(tmp_path), settings)
  # The trial's flags without the condition's settings, another task kwarg.
  flags_given = {field: getattr(expected, field) for field in configs.names()}
  flags_given.update({field: configs.defaults()[field]
                      for field in condition.train_settings},
                     task_kwargs=dict(randomize=False))
  config = configs.TrainConfig(**experiments.with_condition(
      flags_given, name, given=['task', 'seed']))
  assert config.task_kwargs == dict(randomize=False,
                                    **condition.task_kwargs)
  assert dataclasses.replace(config, task_kwargs=expected.task_kwargs) == (
      expected)
  with pytest.raises(common.UsageError,
                     match=r'sets --ppo_learning_rate; give either'):
    experiments.with_condition(flags_given, name,
                               given=['ppo_learning_rate'])
  with pytest.raises(common.UsageError,
                     match=r"--task_kwargs key 'config_overrides'"):
    experiments.with_condition(
        dict(flags_given, task_kwargs=dict(config_overrides={})), name)
  with pytest.raises(common.UsageError, match=r"'nope' is not a condition.*"
                     r"valid: paper, normalized"):
    experiments.with_condition(flags_given, 'nope')


def test_the_summary_reports_what_explains_a_trials_outcome(tmp_path):
  experiment = experiments.get('from_scratch')
  trial = experiments.Trial('grab_left', experiment.conditions[0], 0)
  logdir = trial.logdir(str(tmp_path))
  os.makedirs(logdir)
  nan = math.nan
  rows = [dict(step=0, train_episodes=0),
          dict(step=100, train_episodes=2, train_success_rate=0.5,
               ppo_approx_kl=2.0,
               train_controlled_share=0.2, train_disabled_share=0.1,
               train_mean_distance_moved_m=0.1),
          dict(step=400, train_episodes=1, train_success_rate=1.0,
               ppo_approx_kl=0.02,
               train_controlled_share=0.6, train_disabled_share=0.0,
               train_mean_distance_moved_m=0.4)]
  for row in rows:
    metrics.append_metrics(os.path.join(logdir, metrics.METRICS_CSV),
                           dict(row, eval_success_rate=nan))
  row = experiments.summary_row(trial, str(tmp_path), 400)
  assert row['train_successes'] == 2
  # Step-weighted shares: 100 steps at 0.2, 300 at 0.6.
  assert row['train_controlled_share'] == pytest.approx(0.5)
  assert row['train_disabled_share'] == pytest.approx(0.025)
  assert row['ppo_approx_kl'] == pytest.approx((100 * 2.0 + 300 * 0.02) / 400)
  # Episode-weighted move: two at 0.1 m, one at 0.4 m.
  assert row['train_mean_distance_moved_m'] == pytest.approx(0.2)
