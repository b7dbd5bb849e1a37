"""The tests pass without the optional 'ppo' extra (PyTorch,
Stable-Baselines3, gymnasium): its tests skip, naming the extra.

A machine without PyTorch is imitated by hiding the modules
(`sys.modules[name] = None` makes `import name` fail) in a pytest plugin
loaded before anything is collected, rather than by a second virtual
environment.
"""

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PPO_MODULES = ('torch', 'stable_baselines3', 'gymnasium')
# An import hook that finds none of them, as on a machine without the
# extra: unlike a None in sys.modules, it leaves no entry there (scipy.stats
# looks up sys.modules['torch'] and reads it when present).
_HIDE = (
  'import importlib.abc, sys\n'
  f'_HIDDEN = {PPO_MODULES!r}\n'
  'class _Hide(importlib.abc.MetaPathFinder):\n'
  '  def find_spec(self, name, path=None, target=None):\n'
  '    if name.split(".")[0] in _HIDDEN:\n'
  '      raise ModuleNotFoundError(f"No module named {name!r}", name=name)\n'
  '    return None\n'
  'sys.meta_path.insert(0, _Hide())\n'
)


def _without_ppo(tmp_path, *args, timeout=300):
  """`python -m pytest ARGS` with the PPO extra's modules hidden."""
  (tmp_path / 'hide_ppo_extra.py').write_text(_HIDE)
  env = dict(os.environ, MUJOCO_GL='egl')
  env['PYTHONPATH'] = os.pathsep.join(
    filter(None, [str(tmp_path), env.get('PYTHONPATH')])
  )
  return subprocess.run(
    [sys.executable, '-m', 'pytest', '-p', 'hide_ppo_extra', *args],
    cwd=ROOT,
    env=env,
    capture_output=True,
    text=True,
    timeout=timeout,
    check=False,
  )


def test_the_ppo_tests_skip_without_the_extra_and_name_it(tmp_path):
  result = _without_ppo(
    tmp_path,
    '-q',
    '-rs',
    '-p',
    'no:cacheprovider',
    'tests/test_ppo.py',
    'tests/test_reproduce.py::'
    'test_ppo_experiment_trains_at_the_ars_budget_and_tests_like_ars',
    'tests/test_reproduce.py::test_reproduce_dry_run_lists_runs_and_time',
  )
  out = result.stdout
  assert result.returncode == 0, out + result.stderr
  assert '1 passed, 2 skipped' in out, out
  assert "needs the 'ppo' extra: pip install -e '.[ppo]'" in out, out
  assert 'error' not in out.lower(), out


def test_every_test_module_imports_without_the_extra(tmp_path):
  result = _without_ppo(
    tmp_path, '-q', '--collect-only', '-p', 'no:cacheprovider', 'tests'
  )
  summary = result.stdout.strip().splitlines()[-1]
  assert result.returncode == 0, result.stdout + result.stderr
  assert 'tests collected in' in summary and 'error' not in summary, summary


def test_the_ppo_script_shows_its_help_without_the_extra():
  # The PPO trainer imports torch only when it trains.
  program = (
    'import runpy, sys\n'
    f'for name in {PPO_MODULES!r}:\n'
    '  sys.modules[name] = None\n'
    "sys.argv = ['train_ppo', '--helpshort']\n"
    "runpy.run_module('rat_suite.scripts.train_ppo', run_name='__main__')\n"
  )
  result = subprocess.run(
    [sys.executable, '-c', program],
    cwd=ROOT,
    capture_output=True,
    text=True,
    timeout=120,
    check=False,
  )
  # absl prints the help and exits with status 1.
  assert 'Try --helpfull' in result.stdout, result.stdout + result.stderr
  assert '--workdir' in result.stdout and 'Traceback' not in result.stderr
