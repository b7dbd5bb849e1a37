"""The README and docs/ hold: every relative link names a file (and a heading)
that exists, every `python -m` module named is one of this repository's
(each script shows its help), the results page is what results/ gives, and
the README's test command is the one CI runs."""

import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap

import pytest

from rat_suite.experiments import results_page

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
# `python -m` tools that are not this repository's modules.
TOOLS = {'pytest', 'timeit', 'pip'}

_LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
_MODULE = re.compile(r'python3?\s+-m\s+([A-Za-z_][\w.]*)')
_FENCE = re.compile(r'^(```|~~~).*?^\1', re.MULTILINE | re.DOTALL)


def _text(page: pathlib.Path) -> str:
  return page.read_text(encoding='utf-8')


def _slug(heading: str) -> str:
  """GitHub's anchor of a heading: lower case, punctuation dropped, spaces
  to hyphens."""
  heading = re.sub(r'[`*_]', '', heading.strip().lower())
  heading = re.sub(r'[^\w\- ]', '', heading)
  return heading.replace(' ', '-')


def _anchors(page: pathlib.Path) -> set[str]:
  text = _FENCE.sub('', _text(page))
  return {
    _slug(line.lstrip('#'))
    for line in text.splitlines()
    if re.match(r'#{1,6} ', line)
  }


def _relative_links(page: pathlib.Path) -> list[str]:
  text = _FENCE.sub('', _text(page))
  return [
    target
    for target in _LINK.findall(text)
    if not re.match(r'[a-z][a-z0-9+.-]*:', target)  # http:, mailto:, ...
  ]


def _modules() -> dict[str, list[str]]:
  """Every module named after `python -m`, with the pages naming it."""
  named: dict[str, list[str]] = {}
  for page in PAGES:
    for found in _MODULE.findall(_text(page)):
      named.setdefault(found.rstrip('.'), []).append(page.name)
  return named


def test_the_pages_exist_and_the_readme_is_a_first_screen():
  assert (ROOT / 'docs' / 'README.md') in PAGES
  assert (ROOT / 'README.md').stat().st_size <= 12 * 1024


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.name)
def test_every_relative_link_names_a_file_that_exists(page):
  missing = []
  for target in _relative_links(page):
    path, _, anchor = target.partition('#')
    file = (page.parent / path).resolve() if path else page
    if not file.exists():
      missing.append(target)
    elif anchor and file.suffix == '.md' and anchor not in _anchors(file):
      missing.append(f'{target} (no such heading)')
  assert not missing, f'{page.name}: {missing}'


def test_the_readme_picture_is_committed_and_small():
  picture = ROOT / 'docs' / 'images' / 'rat_on_planks.png'
  assert 'docs/images/rat_on_planks.png' in _text(ROOT / 'README.md')
  assert picture.stat().st_size < 150 * 1024
  ignored = subprocess.run(
    ['git', 'check-ignore', '-q', str(picture)], cwd=ROOT, check=False
  )
  assert ignored.returncode != 0, 'docs/images/ is git-ignored'


def test_every_python_m_module_named_is_this_repositorys():
  import importlib.util  # pylint: disable=g-import-not-at-top

  named = _modules()
  assert 'rat_suite.scripts.train' in named
  unknown = {
    module: pages
    for module, pages in named.items()
    if module not in TOOLS
    and not (
      module.startswith('rat_suite') and importlib.util.find_spec(module)
    )
  }
  assert not unknown, unknown


# Imports the scripts' dependencies once, then forks a child per script that
# runs it as `python -m <script> --helpshort` would; each script defines its
# absl flags anew in its own child. Prints {script: [exit code, output]}.
_HELP_PROGRAM = textwrap.dedent(
  """
  import json, os, runpy, sys, tempfile
  import numpy, mujoco, dm_control.composer, rat_suite
  results = {}
  for module in sys.argv[1:]:
    out = tempfile.TemporaryFile()
    sys.stdout.flush(); sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
      os.dup2(out.fileno(), 1); os.dup2(out.fileno(), 2)
      sys.argv = [module, '--helpshort']
      code = 0
      try:
        runpy.run_module(module, run_name='__main__', alter_sys=True)
      except SystemExit as exit:
        code = exit.code if isinstance(exit.code, int) else 1
      except BaseException:
        import traceback; traceback.print_exc(); code = 99
      sys.stdout.flush(); sys.stderr.flush()
      os._exit(code)
    _, status = os.waitpid(pid, 0)
    out.seek(0)
    results[module] = [os.waitstatus_to_exitcode(status), out.read().decode()]
  print(json.dumps(results))
  """
)


def test_every_script_named_shows_its_help():
  scripts = sorted(m for m in _modules() if m.startswith('rat_suite.scripts.'))
  result = subprocess.run(
    [sys.executable, '-c', _HELP_PROGRAM, *scripts],
    cwd=ROOT,
    env=dict(os.environ, MUJOCO_GL='egl'),
    capture_output=True,
    text=True,
    timeout=300,
    check=False,
  )
  assert result.returncode == 0, result.stderr
  shown = json.loads(result.stdout)
  assert sorted(shown) == scripts and len(scripts) >= 10
  failed = {}
  for script, (code, output) in shown.items():
    # absl prints the help, then exits with status 1 (0 in older releases).
    if code not in (0, 1) or 'Try --helpfull' not in output:
      failed[script] = (code, output[-2000:])
    elif 'Traceback' in output:
      failed[script] = (code, output[-2000:])
  assert not failed, failed


def test_the_results_page_is_what_the_results_give(monkeypatch):
  monkeypatch.chdir(ROOT)  # The page names its figures from the root.
  page = ROOT / 'docs' / 'results.md'
  text = _text(page)
  new_text, names = results_page.fill_blocks(text, 'results')
  assert 'short/fig5' in names and 'short/paper_vs_ours' in names
  assert new_text == text, (
    'docs/results.md is out of date: python -m rat_suite.scripts.results_tables'
  )


def test_the_readme_headline_tables_are_the_reports(monkeypatch):
  monkeypatch.chdir(ROOT)
  text = _text(ROOT / 'README.md')
  new_text, names = results_page.fill_blocks(text, 'results')
  assert names == ['paper_report/headline']
  assert new_text == text, (
    'README.md is out of date: python -m rat_suite.scripts.results_tables'
  )


def test_the_readme_test_command_is_the_one_ci_runs():
  command = "pip install -e '.[test,ppo]' && python -m pytest -q"
  readme = _text(ROOT / 'README.md').splitlines()
  ci = (ROOT / '.ci' / 'run').read_text().splitlines()
  assert command in readme and command in ci


def test_the_readme_headline_figures_are_the_results_pages():
  # The README's headline tables round figures of docs/results.md: each of
  # their 'mean ± std' is one of the page's, to the README's decimals. The
  # page prints 3 decimals of the measured value, so a README figure may
  # differ from the page's by half its last digit and half the page's
  # (0.16 for the page's 0.165 of a measured 0.1649).
  pair = re.compile(r'(\d+\.(\d+)) ± (\d+\.(\d+))')
  readme = _text(ROOT / 'README.md')
  table = readme[readme.index('## Results') : readme.index('## Documentation')]
  page = [
    (float(m), float(s))
    for m, _, s, _ in pair.findall(_text(ROOT / 'docs' / 'results.md'))
  ]

  def on_the_page(mean, mean_digits, std, std_digits):
    mean_slack = 0.5 * 10.0 ** -len(mean_digits) + 0.0005 + 1e-12
    std_slack = 0.5 * 10.0 ** -len(std_digits) + 0.0005 + 1e-12
    return any(
      abs(float(mean) - m) <= mean_slack and abs(float(std) - s) <= std_slack
      for m, s in page
    )

  figures = pair.findall(table)
  assert len(figures) >= 12
  stale = [f for f in figures if not on_the_page(*f)]
  assert not stale, f'stale README figures: {stale}'
