r"""Regenerates the results page, docs/results.md, from results/.

    python -m rat_suite.scripts.results_tables
    python -m rat_suite.scripts.results_tables --check   # exit 1 if stale
    python -m rat_suite.scripts.results_tables --print=short/table4

Rewrites each block between `<!-- results:<protocol>/<experiment> -->` and
`<!-- /results:<protocol>/<experiment> -->` of the page (`--target`, another
Markdown file) from `<results_dir>/<protocol>/<experiment>/<experiment>.json`;
the experiment `paper_vs_ours` puts the paper's numbers beside ours. Text
outside the blocks (what the numbers mean) is left as it is. See
`rat_suite.experiments.results_page`.
"""

import sys

from absl import app
from absl import flags

from rat_suite.common import run_files
from rat_suite.experiments import results_page

_TARGET = flags.DEFINE_string(
  'target', 'docs/results.md', 'The Markdown file whose blocks to rewrite.'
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


def main(argv):
  del argv
  if _PRINT.value:
    print(results_page.render(_RESULTS.value, _PRINT.value))
    return
  with open(_TARGET.value) as f:
    text = f.read()
  new_text, names = results_page.fill_blocks(text, _RESULTS.value)
  if not names:
    print(
      f'{_TARGET.value} has no results blocks; add e.g.\n'
      '<!-- results:short/table4 -->\n<!-- /results:short/table4 -->'
    )
    return
  if _CHECK.value:
    if new_text != text:
      print(
        f'{_TARGET.value} is out of date: run '
        'python -m rat_suite.scripts.results_tables'
      )
      sys.exit(1)
    print(f'{_TARGET.value}: {len(names)} blocks up to date.')
    return
  if new_text != text:
    run_files.write_text_atomically(_TARGET.value, new_text)
  print(
    f'{_TARGET.value}: {len(names)} blocks regenerated ({", ".join(names)}).'
  )


if __name__ == '__main__':
  app.run(main)
