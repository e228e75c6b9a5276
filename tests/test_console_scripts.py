"""The console scripts of setup.py, and the agents/ folder under both of its
names: `agents` in a checkout, `dexdlo_suite_agents` installed.

The installed name is imitated without installing (pip is too slow here): a
folder holding only a link `dexdlo_suite_agents -> agents/`, with the
checkout's `agents` made unimportable, so a module that still needed it
would fail.
"""

import ast
import configparser
import os
import subprocess
import sys

import pytest

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_AGENTS_PACKAGE = 'dexdlo_suite_agents'
_SCRIPTS = {  # console script -> agents module.
    'dexdlo-train': 'train',
    'dexdlo-evaluate': 'evaluate',
    'dexdlo-render': 'render',
    'dexdlo-plot': 'plot',
    'dexdlo-benchmark': 'benchmark',
    'dexdlo-sweep': 'sweep',
    'dexdlo-tsne': 'tsne',
}
_TIMEOUT = 120  # s; importing the benchmark imports MuJoCo and Gymnasium.
# A flag each module defines: --help must list it (`  --name: help`, a
# form the docstrings, which --help also prints, do not have).
_A_FLAG = {'train': 'total_steps', 'evaluate': 'checkpoint',
           'render': 'snapshot', 'plot': 'logdirs', 'benchmark': 'vec_rounds',
           'sweep': 'max_concurrent', 'tsne': 'perplexity'}


@pytest.fixture(name='metadata', scope='module')
def fixture_metadata(tmp_path_factory):
  """The package metadata setuptools writes from setup.py (no build)."""
  egg_base = tmp_path_factory.mktemp('egg_info')
  subprocess.run([sys.executable, 'setup.py', '-q', 'egg_info',
                  '--egg-base', str(egg_base)], cwd=_REPO, check=True,
                 capture_output=True, timeout=_TIMEOUT)
  (info,) = egg_base.glob('*.egg-info')
  entry_points = configparser.ConfigParser()
  entry_points.read(info / 'entry_points.txt')
  top_level = (info / 'top_level.txt').read_text().split()
  return dict(entry_points['console_scripts']), top_level


def test_setup_declares_the_scripts_and_package_names(metadata):
  scripts, top_level = metadata
  assert scripts == {name: f'{_AGENTS_PACKAGE}.{module}:run'
                     for name, module in _SCRIPTS.items()}
  assert sorted(top_level) == ['dexdlo_suite', _AGENTS_PACKAGE]


_INSTALLED_SCRIPT = """
import importlib, importlib.abc, sys
class NoCheckoutAgents(importlib.abc.MetaPathFinder):
  def find_spec(self, name, path=None, target=None):
    if name.split('.')[0] == 'agents':
      raise ModuleNotFoundError(f'{name!r} is only in a checkout')
sys.meta_path.insert(0, NoCheckoutAgents())
module_name, function = sys.argv[1].split(':')
sys.argv = [sys.argv[2], '--help']
getattr(importlib.import_module(module_name), function)()
"""


@pytest.mark.parametrize('script', sorted(_SCRIPTS))
def test_installed_script_runs_help(script, metadata, tmp_path):
  """The entry point, under the installed name, prints its flags."""
  os.symlink(os.path.join(_REPO, 'agents'), tmp_path / _AGENTS_PACKAGE)
  env = dict(os.environ, PYTHONPATH=str(tmp_path))
  result = subprocess.run(
      [sys.executable, '-c', _INSTALLED_SCRIPT, metadata[0][script], script],
      cwd=tmp_path, env=env, capture_output=True, text=True,
      timeout=_TIMEOUT, check=False)
  output = result.stdout + result.stderr
  assert 'Traceback' not in output, output
  assert result.returncode == 1, output  # absl's exit status after --help.
  assert f'  --{_A_FLAG[_SCRIPTS[script]]}:' in result.stdout, output


@pytest.mark.parametrize('module', sorted(_SCRIPTS.values()))
def test_checkout_module_has_run(module):
  # From the checkout, `agents` is the checkout's folder, not the installed
  # package's copy.
  script = (f'import agents.{module} as m; assert callable(m.run); '
            f'print(m.__file__)')
  result = subprocess.run([sys.executable, '-c', script], cwd=_REPO,
                          capture_output=True, text=True, timeout=_TIMEOUT,
                          check=False)
  assert result.returncode == 0, result.stderr
  assert os.path.samefile(result.stdout.strip(),
                          os.path.join(_REPO, 'agents', f'{module}.py'))


def test_agents_modules_import_each_other_relatively():
  """An absolute `from agents import X` breaks under the installed name."""
  absolute = []
  for name in sorted(os.listdir(os.path.join(_REPO, 'agents'))):
    if not name.endswith('.py'):
      continue
    with open(os.path.join(_REPO, 'agents', name)) as file:
      absolute += [f'{name}:{number}' for number, line in enumerate(file, 1)
                   if line.strip().startswith(('from agents ',
                                               'import agents'))]
  assert not absolute, absolute


_BINARY_MODULES = sorted(set(_SCRIPTS.values())
                         | {'probe', 'gait_search', 'pretrained'})


def _modules():
  """agents/ module name -> its parsed source."""
  folder = os.path.join(_REPO, 'agents')
  parsed = {}
  for name in sorted(os.listdir(folder)):
    if name.endswith('.py'):
      with open(os.path.join(folder, name)) as file:
        source = file.read()
      parsed[name[:-len('.py')]] = (source, ast.parse(source))
  return parsed


def test_agents_modules_import_at_the_top():
  """An import inside a function keeps an optional dependency optional,
  and its line says so."""
  inside = []
  for module, (source, tree) in _modules().items():
    lines = source.splitlines()
    for function in ast.walk(tree):
      if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
        continue
      for node in ast.walk(function):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
          nearby = ' '.join(lines[max(0, node.lineno - 2):node.lineno])
          if 'optional' not in nearby:
            inside.append(f'{module}.py:{node.lineno}')
  assert not inside, inside


def test_only_the_binaries_define_flags_and_they_start_with_binaries():
  modules = _modules()
  assert set(_BINARY_MODULES) < set(modules)
  for module, (source, tree) in modules.items():
    imports = [node for node in tree.body
               if isinstance(node, (ast.Import, ast.ImportFrom))]
    if module in _BINARY_MODULES:
      first = imports[0]
      assert (first.module, [a.name for a in first.names]) == (
          None, ['binaries']), module
    elif module != 'binaries':
      assert 'DEFINE' not in source, module
      assert not any(isinstance(node, ast.ImportFrom)
                     and node.module in ('absl.flags', None)
                     and 'binaries' in [a.name for a in node.names]
                     for node in ast.walk(tree)), module
      assert 'from absl import flags' not in source, module
