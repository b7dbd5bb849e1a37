"""The results page (docs/results.md): its blocks, filled from results/.

A block in a Markdown file is

    <!-- results:short/table4 -->
    (anything: replaced)
    <!-- /results:short/table4 -->

and `fill_blocks` rewrites what lies between the two comments from
`<results_root>/short/table4/table4.json`, with the experiment's table
(`paper.EXPERIMENTS`). The names after 'results:' are
`<protocol>/<experiment>`, and `<protocol>/paper_vs_ours` for the
side-by-side table of the paper's numbers and ours (Tables IV-VI), and
`<folder>/report` for the campaign's report (`campaign_report`: its
`<results_root>/<folder>/summary.md`, e.g. `paper_report/report`), and
`<folder>/headline` for the README's headline tables made from that
report's files (`headline`). Every block says which command and protocol
made it, or (the headline) points at the report that does.
"""

import os
import re

from rat_suite.experiments import campaign_report
from rat_suite.experiments import headline
from rat_suite.experiments import paper
from rat_suite.experiments import pipeline
from rat_suite.experiments import tables

_BLOCK = re.compile(
  r'(<!-- results:(?P<name>[\w./-]+) -->\n)(?P<body>.*?)'
  r'(<!-- /results:(?P=name) -->)',
  re.DOTALL,
)

COMPARISON = 'paper_vs_ours'
REPORT = 'report'
HEADLINE = 'headline'


def render(results_root: str, name: str) -> str:
  """The Markdown of block `name` ('<protocol>/<experiment>')."""
  protocol, _, experiment = name.partition('/')
  if experiment == COMPARISON:
    return tables.paper_vs_ours(results_root, protocol)
  if experiment == HEADLINE:
    return headline.render(os.path.join(results_root, protocol))
  if experiment == REPORT:
    path = os.path.join(results_root, protocol, campaign_report.SUMMARY_NAME)
    if not os.path.exists(path):
      return (
        '_No report yet: `python -m rat_suite.scripts.campaign '
        f'--report --report_dir=results/{protocol}`._'
      )
    with open(path) as f:
      return f.read().rstrip('\n')
  if experiment not in paper.EXPERIMENTS:
    raise ValueError(
      f'Unknown results block {name!r}; experiments: '
      f'{", ".join(list(paper.EXPERIMENTS) + [COMPARISON, REPORT, HEADLINE])}.'
    )
  data = tables.load(results_root, protocol, experiment)
  if data is None:
    command = pipeline.reproduce_command(experiment, protocol, 'runs/reproduce')
    return f'_Not run yet: `{command}`._'
  figure = f'{protocol}/{experiment}/{experiment}.png'
  return (
    f'{paper.EXPERIMENTS[experiment].table(data)}\n\n{tables.caption(data)} '
    f'Figure: `{os.path.join(results_root, figure)}`.'
  )


def fill_blocks(text: str, results_root: str) -> tuple[str, list[str]]:
  """`text` with every results block rewritten; and the blocks' names."""
  names = []

  def replace(match):
    names.append(match.group('name'))
    body = render(results_root, match.group('name'))
    return f'{match.group(1)}{body}\n{match.group(4)}'

  return _BLOCK.sub(replace, text), names
