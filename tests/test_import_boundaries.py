"""Which package may import which, read from the import lines (ast)."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'rat_suite'


def imports_of(module_path: pathlib.Path) -> set[str]:
  """Every module a file's import statements name, anywhere in the file.

  `import a.b` gives 'a.b'; `from a.b import c` gives 'a.b' and 'a.b.c' (c
  may be a module); a relative import is resolved against the file's package.
  """
  module_path = pathlib.Path(module_path)
  package = []
  folder = module_path.parent
  while (folder / '__init__.py').exists():
    package.insert(0, folder.name)
    folder = folder.parent
  names = set()
  for node in ast.walk(ast.parse(module_path.read_text(encoding='utf-8'))):
    if isinstance(node, ast.Import):
      names.update(alias.name for alias in node.names)
    elif isinstance(node, ast.ImportFrom):
      base = node.module or ''
      if node.level:
        parent = package[: len(package) - node.level + 1]
        base = '.'.join([*parent, base] if base else parent)
      names.add(base)
      names.update(f'{base}.{alias.name}' for alias in node.names)
  return names


def _modules(package: str) -> list[pathlib.Path]:
  return sorted((PACKAGE / package).rglob('*.py'))


def _within(name: str, prefix: str) -> bool:
  return name == prefix or name.startswith(prefix + '.')


def test_imports_of_reads_every_form(tmp_path):
  package = tmp_path / 'top' / 'sub'
  package.mkdir(parents=True)
  (tmp_path / 'top' / '__init__.py').write_text('')
  (package / '__init__.py').write_text('')
  module = package / 'probe.py'
  module.write_text(
    'import numpy as np\n'
    'from rat_suite.walkers import rat_constants\n'
    'from . import kernels\n'
    'from ..other import thing\n'
    'def f():\n'
    '  import dm_control.mjcf\n'
  )
  assert imports_of(module) == {
    'numpy',
    'rat_suite.walkers',
    'rat_suite.walkers.rat_constants',
    'top.sub',
    'top.sub.kernels',
    'top.other',
    'top.other.thing',
    'dm_control.mjcf',
  }


CONTROL_MAY_NOT_IMPORT = (
  'rat_suite.walkers',
  'rat_suite.tasks',
  'rat_suite.arenas',
  'dm_control',
)


@pytest.mark.parametrize('path', _modules('control'), ids=lambda p: p.name)
def test_control_imports_no_walker_task_arena_or_simulator(path):
  # The controller is pure numbers: the leg geometry comes in as a value
  # (`control.geometry.LegGeometry`), so it runs and is tested without the
  # rat or MuJoCo.
  banned = sorted(
    name
    for name in imports_of(path)
    if any(_within(name, prefix) for prefix in CONTROL_MAY_NOT_IMPORT)
  )
  assert not banned, f'control/{path.name} imports {banned}'


def _rat_suite_imports(path: pathlib.Path) -> set[str]:
  return {name for name in imports_of(path) if _within(name, 'rat_suite')}


@pytest.mark.parametrize('path', _modules('ars'), ids=lambda p: p.name)
def test_ars_imports_nothing_of_the_rat(path):
  # The agent consumes any environment through `EnvironmentHooks`: it knows
  # no rat, task, scene or simulator, only its own package and the shared
  # run utilities.
  allowed = ('rat_suite.ars', 'rat_suite.common')
  banned = sorted(
    name
    for name in _rat_suite_imports(path)
    if name != 'rat_suite' and not any(_within(name, a) for a in allowed)
  )
  simulators = sorted(
    name
    for name in imports_of(path)
    if any(_within(name, s) for s in ('dm_control', 'mujoco'))
  )
  assert not banned and not simulators, (
    f'ars/{path.name} imports {banned + simulators}'
  )


@pytest.mark.parametrize('path', _modules('ppo'), ids=lambda p: p.name)
def test_ppo_borrows_nothing_from_ars(path):
  # What both trainers need lives in rat_suite.common.
  borrowed = sorted(
    name for name in imports_of(path) if _within(name, 'rat_suite.ars')
  )
  assert not borrowed, f'ppo/{path.name} imports {borrowed}'


@pytest.mark.parametrize('path', _modules('common'), ids=lambda p: p.name)
def test_common_knows_neither_trainer_nor_the_rat(path):
  banned = sorted(
    name
    for name in imports_of(path)
    if (_within(name, 'rat_suite') and not _within(name, 'rat_suite.common'))
    or any(_within(name, s) for s in ('dm_control', 'mujoco'))
  )
  assert not banned, f'common/{path.name} imports {banned}'


def test_the_rules_see_a_borrowing(tmp_path):
  # The rules would catch the imports they forbid (not vacuous).
  package = tmp_path / 'rat_suite' / 'ppo'
  package.mkdir(parents=True)
  (tmp_path / 'rat_suite' / '__init__.py').write_text('')
  (package / '__init__.py').write_text('')
  probe = package / 'probe.py'
  probe.write_text('from rat_suite.ars import run_files\nimport mujoco\n')
  names = imports_of(probe)
  assert any(_within(n, 'rat_suite.ars') for n in names)
  assert 'mujoco' in names


def test_importing_the_package_imports_no_dm_control():
  # A script's stop handler is set after `import rat_suite` (docs/stops.md):
  # the slow imports must come after it.
  import subprocess  # pylint: disable=g-import-not-at-top
  import sys  # pylint: disable=g-import-not-at-top

  probe = (
    'import sys, rat_suite\n'
    'heavy = sorted(m for m in ("dm_control", "mujoco", "numba") '
    'if m in sys.modules)\n'
    'print(heavy)\n'
    'print(rat_suite.state_size(12), "load" in dir(rat_suite))\n'
    'print(rat_suite.ALL)\n'
  )
  result = subprocess.run(
    [sys.executable, '-c', probe],
    capture_output=True,
    text=True,
    check=True,
    cwd=ROOT,
  )
  assert result.stdout.splitlines() == [
    '[]',
    '27 True',
    "('flat', 'planks', 'hills', 'logs', 'random')",
  ]
  import rat_suite  # pylint: disable=g-import-not-at-top

  with pytest.raises(AttributeError) as caught:
    rat_suite.no_such_name  # noqa: B018
  assert (
    str(caught.value) == "module 'rat_suite' has no attribute 'no_such_name'"
  )
