"""The documentation's links and commands point at real things.

- Every relative link in README.md, BUILD_NOTES.md and docs/*.md names an
  existing file, and an anchor into a Markdown file names one of its
  headings.
- Every command in their code blocks (and in inline code that starts like a
  command) names a real make target, a real module or file, and, for the
  binaries in agents/, flags that the binary defines.

Read from the files and the flag-free library modules (no binary is
imported: each defines its absl flags at import, and two of them collide in
one process). A binary's flags are its own DEFINE_* calls and those of the
`agents/binaries.py` helpers it calls, `define_train_flags` giving one per
`TrainConfig` field.
"""

import ast
import glob
import importlib
import importlib.util
import os
import re
import shlex
import typing

import pytest

from agents import configs

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_DOCUMENTS = ['README.md', 'BUILD_NOTES.md'] + sorted(
    os.path.relpath(path, _REPO)
    for path in glob.glob(os.path.join(_REPO, 'docs', '*.md')))
# absl's own flags, and the one agents.run_main adds to every binary.
_ABSL_FLAGS = {'help', 'helpfull', 'helpshort', 'helpxml', 'flagfile',
               'undefok', 'debug_traceback', 'logtostderr',
               'alsologtostderr', 'verbosity', 'v', 'log_dir'}
_FENCE = re.compile(r'^```([^\n`]*)\n(.*?)^```', re.MULTILINE | re.DOTALL)
_LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
_INLINE_CODE = re.compile(r'`([^`\n]+)`')
_COMMAND_START = re.compile(
    r'^(make |python -m |python3 -m |\.venv/bin/python |python docs/|dexdlo-)')
# Languages of code blocks that hold no shell commands.
_NOT_SHELL = ('python', 'bibtex', 'yaml', 'json', 'text')


def _read(path):
  with open(os.path.join(_REPO, path), encoding='utf-8') as file:
    return file.read()


def _without_code_blocks(text):
  return _FENCE.sub('', text)


def _slug(heading):
  """GitHub's anchor for a heading."""
  heading = re.sub(r'[`*]|\[([^\]]*)\]\([^)]*\)', r'\1', heading.strip())
  heading = re.sub(r'[^\w\- ]', '', heading.lower())
  return heading.replace(' ', '-')


def _anchors(path):
  anchors, seen = set(), {}
  for line in _without_code_blocks(_read(path)).splitlines():
    match = re.match(r'^#{1,6}\s+(.*?)\s*#*\s*$', line)
    if match:
      slug = _slug(match.group(1))
      count = seen.get(slug, 0)
      seen[slug] = count + 1
      anchors.add(slug if not count else f'{slug}-{count}')
  return anchors


def _links():
  for document in _DOCUMENTS:
    for target in _LINK.findall(_without_code_blocks(_read(document))):
      if not re.match(r'^[a-z]+:', target):
        yield document, target


def test_the_documents_exist():
  for path in ('README.md', 'docs/tasks.md', 'docs/results.md',
               'docs/experiments.md', 'docs/performance.md', 'LICENSE',
               'CITATION.cff', 'BUILD_NOTES.md'):
    assert os.path.isfile(os.path.join(_REPO, path)), path


@pytest.mark.parametrize('document', _DOCUMENTS)
def test_relative_links_resolve(document):
  if not os.path.isdir(os.path.join(_REPO, 'docs', 'results')):
    pytest.skip('docs/results is not here (an unpacked sdist)')
  broken = []
  for source, target in _links():
    if source != document:
      continue
    path, _, anchor = target.partition('#')
    resolved = (os.path.normpath(os.path.join(os.path.dirname(source), path))
                if path else source)
    if not os.path.exists(os.path.join(_REPO, resolved)):
      broken.append(f'{target} (no file {resolved})')
    elif anchor and resolved.endswith('.md') and (
        anchor not in _anchors(resolved)):
      broken.append(f'{target} (no heading #{anchor} in {resolved})')
  assert not broken, f'{document}: {broken}'


def _make_targets():
  targets = set()
  for line in _read('Makefile').splitlines():
    match = re.match(r'^([A-Za-z][\w-]*)\s*:(?!=)', line)
    if match:
      targets.add(match.group(1))
  return targets


def _console_scripts():
  return dict(re.findall(r"'(dexdlo-\w+)': '(\w+)'", _read('setup.py')))


def _defined(source):
  """The flags that absl DEFINE_* calls with literal names in `source`
  define (booleans also as --noname)."""
  names = set()
  for kind, name in re.findall(r"DEFINE_(\w+)\(\s*'(\w+)'", source):
    names.add(name)
    if kind in ('bool', 'boolean'):
      names.add(f'no{name}')
  return names


def _helper_flags():
  """agents/binaries.py's `define_<x>` helpers -> the flags each defines
  (`define_train_flags` aside: `_train_flags`)."""
  tree = ast.parse(_read(os.path.join('agents', 'binaries.py')))
  return {node.name: _defined(ast.unparse(node)) for node in tree.body
          if isinstance(node, ast.FunctionDef)
          and node.name.startswith('define_')
          and node.name != 'define_train_flags'}


def _train_flags(names=None):
  """The flags `binaries.define_train_flags(names)` defines: one per
  `TrainConfig` field in `names` (default: all), booleans also as --noname."""
  hints = typing.get_type_hints(configs.TrainConfig)
  flags = set()
  for field in configs.fields():
    if names is not None and field.name not in names:
      continue
    flags.add(field.name)
    kind = hints[field.name]
    if typing.get_origin(kind) is typing.Union:
      kind = next(k for k in typing.get_args(kind) if k is not type(None))
    if kind is bool:
      flags.add(f'no{field.name}')
  return flags


def _train_flag_names_argument(call):
  """The `names` of a `define_train_flags` call: a literal, or an
  attribute of an agents module (`experiments.SWEEP_SETTINGS`)."""
  for keyword in call.keywords:
    if keyword.arg == 'names':
      value = keyword.value
      if isinstance(value, ast.Attribute):
        module = importlib.import_module(f'agents.{value.value.id}')
        return getattr(module, value.attr)
      return ast.literal_eval(value)
  return None


def _module_flags(module):
  """The flags `agents/<module>.py` defines: its own DEFINE_* calls and
  those of the `binaries.define_*` helpers it calls."""
  source = _read(os.path.join('agents', f'{module}.py'))
  names = set(_ABSL_FLAGS) | _defined(source)
  helpers = _helper_flags()
  for node in ast.walk(ast.parse(source)):
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
        and isinstance(node.func.value, ast.Name)
        and node.func.value.id == 'binaries'):
      if node.func.attr == 'define_train_flags':
        names |= _train_flags(_train_flag_names_argument(node))
      else:
        names |= helpers.get(node.func.attr, set())
  return names


def _commands(text):
  """The shell commands of a document: its shell code blocks' lines (with
  their continuations) and inline code that starts like a command."""
  commands = []
  for language, body in _FENCE.findall(text):
    if language.strip().lower() in _NOT_SHELL:
      continue
    commands.extend(line for line in body.replace('\\\n', ' ').splitlines()
                    if line.strip())
  for code in _INLINE_CODE.findall(_without_code_blocks(text)):
    if _COMMAND_START.match(code):
      commands.append(code)
  return commands


def _simple_commands(line):
  """`line` split at ;, && and |, each part as words, without leading
  shell keywords and variable assignments."""
  lexer = shlex.shlex(line, posix=True, punctuation_chars=';&|')
  lexer.whitespace_split = True
  lexer.commenters = '#'
  words, commands = [], []
  for token in lexer:
    if token and set(token) <= set(';&|'):
      commands.append(words)
      words = []
    else:
      words.append(token)
  commands.append(words)
  for words in commands:
    while words and (words[0] in ('do', 'then', 'time', 'env')
                     or re.match(r'^[A-Z_]+=', words[0])):
      words = words[1:]
    if words:
      yield words


def _problems(words, targets, scripts):
  """What is wrong with one simple command (an empty list if nothing)."""
  program = words[0]
  if program == 'make':
    return [f'no make target {word!r}' for word in words[1:]
            if not word.startswith('-') and '=' not in word
            and word not in targets]
  if program in scripts:
    return _flag_problems(scripts[program], words[1:])
  if os.path.basename(program).startswith('python'):
    if len(words) > 2 and words[1] == '-m':
      module = words[2]
      if module.startswith('agents.'):
        name = module[len('agents.'):]
        if not os.path.isfile(os.path.join(_REPO, 'agents', f'{name}.py')):
          return [f'no module {module}']
        return _flag_problems(name, words[3:])
      if module.startswith('dexdlo_suite'):
        if not os.path.exists(os.path.join(
            _REPO, *module.split('.'))) and not os.path.isfile(
                os.path.join(_REPO, *module.split('.')) + '.py'):
          return [f'no module {module}']
        return []
      if importlib.util.find_spec(module) is None:
        return [f'no module {module}']
      return []
    if len(words) > 1 and words[1].endswith('.py'):
      if not os.path.isfile(os.path.join(_REPO, words[1])):
        return [f'no file {words[1]}']
  return []


def _flag_problems(module, arguments):
  defined = _module_flags(module)
  problems = []
  for argument in arguments:
    if argument.startswith('--'):
      name = argument[2:].split('=', 1)[0]
      if name not in defined:
        problems.append(f'agents.{module} defines no --{name}')
  return problems


@pytest.mark.parametrize('document', _DOCUMENTS)
def test_commands_name_real_targets_modules_and_flags(document):
  targets, scripts = _make_targets(), _console_scripts()
  problems = []
  for line in _commands(_read(document)):
    for words in _simple_commands(line):
      problems.extend(f'{line.strip()!r}: {problem}'
                      for problem in _problems(words, targets, scripts))
  assert not problems, '\n'.join(problems)


def test_readme_keeps_the_ci_test_command():
  # .ci/run runs `make test`; README's Development section says so.
  if os.path.isfile(os.path.join(_REPO, '.ci', 'run')):
    assert 'make test' in _read('.ci/run')
  development = _read('README.md').split('## Development', 1)[1]
  assert 'make test' in development.split('\n## ', 1)[0]


def test_the_checker_catches_what_it_must():
  """Hand-built cases with known answers."""
  targets, scripts = {'test', 'demo'}, {'dexdlo-train': 'train'}
  check = lambda line: [problem for words in _simple_commands(line)
                        for problem in _problems(words, targets, scripts)]
  assert not check('make test && make demo VENV=.venv')
  assert check('make nothing') == ["no make target 'nothing'"]
  assert not check('.venv/bin/python -m agents.train --task=grab_left '
                   '--warm_start --nowarm_start --ppo_learning_rate=3e-5')
  assert check('python -m agents.train --no_such_flag') == [
      'agents.train defines no --no_such_flag']
  assert check('python -m agents.nothing') == ['no module agents.nothing']
  assert check('dexdlo-train --bogus=1') == ['agents.train defines no --bogus']
  assert not check('MUJOCO_GL=egl python -m agents.render --task=pull '
                   '--policy=pretrained:<task> --output=a.mp4')
  assert check('for t in a b; do python -m agents.render --bad; done') == [
      'agents.render defines no --bad']
  assert check('python docs/examples/none.py') == [
      'no file docs/examples/none.py']
  assert _slug('What you can rely on (and how)') == 'what-you-can-rely-on-and-how'
  assert _slug('`make demo`: the tour') == 'make-demo-the-tour'
