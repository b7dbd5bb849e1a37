r"""Regenerates the results page, docs/results.md, and the README's
headline tables from results/.

    python -m rat_suite.scripts.results_tables
    python -m rat_suite.scripts.results_tables --check   # exit 1 if stale
    python -m rat_suite.scripts.results_tables --print=short/table4

Rewrites each block between `<!-- results:<protocol>/<experiment> -->` and
`<!-- /results:<protocol>/<experiment> -->` of each page (`--target`:
docs/results.md and README.md) from
`<results_dir>/<protocol>/<experiment>/<experiment>.json`; the experiment
`paper_vs_ours` puts the paper's numbers beside ours, `<folder>/headline`
the README's tables from the campaign's report. Text
outside the blocks (what the numbers mean) is left as it is. See
`rat_suite.experiments.results_page`.
"""

import sys

from absl import app
from absl import flags

from rat_suite.common import run_files
from rat_suite.experiments import results_page

_TARGET = flags.DEFINE_list(
  'target',
  ['docs/results.md', 'README.md'],
  'The Markdown files whose blocks to rewrite, comma-separated.',
)
_RESULTS = flags.DEFINE_string(
  'results_dir', 'results', 'The committed results folder.'
)
_CHECK = flags.DEFINE_bool(
  'check',
  False,
  'Change nothing; exit 1 when a block differs from what the results give.',
)
_PRINT = flags.DEFINE_string(
  'print', None, "Print one block ('<protocol>/<experiment>') and exit."
)


def _fill(target: str) -> bool:
  """Rewrites (or with --check, compares) one page; False when stale."""
  with open(target) as f:
    text = f.read()
  new_text, names = results_page.fill_blocks(text, _RESULTS.value)
  if not names:
    print(
      f'{target} has no results blocks; add e.g.\n'
      '<!-- results:short/table4 -->\n<!-- /results:short/table4 -->'
    )
    return True
  if _CHECK.value:
    if new_text != text:
      print(
        f'{target} is out of date: run '
        'python -m rat_suite.scripts.results_tables'
      )
      return False
    print(f'{target}: {len(names)} blocks up to date.')
    return True
  if new_text != text:
    run_files.write_text_atomically(target, new_text)
  print(f'{target}: {len(names)} blocks regenerated ({", ".join(names)}).')
  return True


def main(argv):
  del argv
  if _PRINT.value:
    print(results_page.render(_RESULTS.value, _PRINT.value))
    return
  up_to_date = [_fill(target) for target in _TARGET.value]
  if not all(up_to_date):
    sys.exit(1)


if __name__ == '__main__':
  app.run(main)
