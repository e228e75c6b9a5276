"""`import dexdlo_suite` registers the Gymnasium ids, without importing the
heavy parts (MuJoCo, Shimmy, torch, SB3) until an environment is made.

Each test runs in a fresh interpreter: this one has imported them already.
"""

import os
import subprocess
import sys

import dexdlo_suite
from dexdlo_suite import gym_env
from dexdlo_suite import suite

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_TIMEOUT = 300  # s; the script builds every task once.
_MAX_EPISODE_STEPS = 2  # control steps; far below every task's own limit.


def _run(script):
  result = subprocess.run([sys.executable, '-c', script], cwd=_REPO,
                          capture_output=True, text=True, timeout=_TIMEOUT,
                          check=False)
  assert result.returncode == 0, result.stdout + result.stderr
  return result


def test_ids_derive_from_the_task_names():
  assert dexdlo_suite.gym_id('grab_right') == 'dexdlo_suite/GrabRight-v0'
  assert (dexdlo_suite.gym_id('end_tip_control')
          == 'dexdlo_suite/EndTipControl-v0')
  assert [gym_env.gym_id(n) for n in suite.TASK_NAMES] == [
      dexdlo_suite.gym_id(n) for n in suite.TASK_NAMES]


_REGISTRATION_SCRIPT = f"""
import sys
import warnings
with warnings.catch_warnings(record=True) as caught:
  warnings.simplefilter('always')
  import dexdlo_suite
  heavy = [m for m in ('shimmy', 'torch', 'stable_baselines3', 'mujoco')
           if m in sys.modules]
  assert not heavy, f'import dexdlo_suite imported {{heavy}}'
  import gymnasium
  gymnasium.register_envs(dexdlo_suite)
  import dexdlo_suite.gym_env  # The old way: must not register again.
  dexdlo_suite._register_gym_envs()  # Nor a second call.
assert not caught, [str(w.message) for w in caught]
from dexdlo_suite import suite
ids = [dexdlo_suite.gym_id(name) for name in suite.TASK_NAMES]
registered = [i for i in gymnasium.registry if i.startswith('dexdlo_suite/')]
assert registered == ids, (registered, ids)
for env_id in ids:
  env = gymnasium.make(env_id, task_kwargs={{'reward_ablations': []}},
                       max_episode_steps={_MAX_EPISODE_STEPS})
  assert isinstance(env.unwrapped, dexdlo_suite.gym_env.DexDLOEnv), env_id
  observation, info = env.reset(seed=0)
  assert env.observation_space.contains(observation), env_id
  for step in range(1, {_MAX_EPISODE_STEPS} + 1):
    observation, reward, terminated, truncated, info = env.step(
        env.action_space.sample())
    assert not terminated, env_id
    assert truncated == (step == {_MAX_EPISODE_STEPS}), (env_id, step)
  assert info['step_count'] == {_MAX_EPISODE_STEPS}, env_id
  env.close()
env = gymnasium.make(ids[0], task_kwargs={{'reward_ablations': ['no_disabled']}})
assert env.unwrapped.task.reward_ablations == ('no_disabled',)
print('ok', len(ids))
"""


def test_import_registers_every_task_lazily():
  result = _run(_REGISTRATION_SCRIPT)
  assert result.stdout.split() == ['ok', str(len(suite.TASK_NAMES))]


_NO_GYMNASIUM_SCRIPT = """
import importlib.abc, sys
class NoGymnasium(importlib.abc.MetaPathFinder):
  def find_spec(self, name, path=None, target=None):
    if name.split('.')[0] == 'gymnasium':
      raise ModuleNotFoundError(f'No module named {name!r}')
sys.meta_path.insert(0, NoGymnasium())
import dexdlo_suite
from dexdlo_suite import suite
assert 'gymnasium' not in sys.modules
env = suite.load('dexdlo', 'pull')
env.reset()
env.close()
print('ok')
"""


def test_import_without_gymnasium_registers_nothing():
  assert _run(_NO_GYMNASIUM_SCRIPT).stdout.split() == ['ok']
