r"""Runs the paper-length campaign, cell by cell, resumably.

    python -m rat_suite.scripts.campaign --workdir=results --protocol=paper
    python -m rat_suite.scripts.campaign --workdir=results --dry_run
    python -m rat_suite.scripts.campaign --workdir=results --protocol=paper \
        --report --report_dir=results/paper_report

The cells (`rat_suite.experiments.campaign`): ours and Rahme et al. on
'random' and flat; ours on planks, hills and logs; PPO-end and PPO-pos on
flat and 'random'. They start in that order, each cell's runs in order; a
second runner that finds every run left in its cell held by the first
goes on to the next cell rather than wait.
Runs live in `<workdir>/<protocol>/runs/<method>/<task>/seed_<n>/` (the
layout of `reproduce`, whose experiments then find them finished), and
`<workdir>/<protocol>/campaign.json` says after every run where the campaign
stands and the hours left. Rerun the same command to resume: finished runs
are skipped, an unfinished one resumes from its last checkpoint. SIGTERM
or Ctrl-C stops it cleanly, as `reproduce` (docs/stops.md).

--report trains nothing: it measures the finished runs on the test episodes
and writes the tables, curves and the verdict on each claim that they give
to --report_dir (`rat_suite.experiments.campaign_report`), naming in each
table the runs pooled and the runs still pending. It writes nothing into the
runs' folders, so it may run while the campaign trains.
"""

from absl import app
from absl import flags

from rat_suite import scripts
from rat_suite.ars import backends
from rat_suite.common import stops
from rat_suite.experiments import campaign
from rat_suite.experiments import campaign_report
from rat_suite.experiments import methods
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import verdicts

_WORKDIR = flags.DEFINE_string(
  'workdir',
  'results',
  'Folder of the runs: <workdir>/<protocol>/runs/... (results: committed).',
)
_PROTOCOL = flags.DEFINE_enum(
  'protocol', 'paper', list(protocol_lib.PROTOCOLS), 'paper or short.'
)
_BACKEND = flags.DEFINE_enum(
  'backend', 'process', list(backends.BACKENDS), 'Where rollouts run.'
)
_WORKERS = flags.DEFINE_integer(
  'num_workers', 0, 'Rollout workers; 0: every core.'
)
_DRY_RUN = flags.DEFINE_bool(
  'dry_run', False, 'Print where the campaign stands; train nothing.'
)
_REPORT = flags.DEFINE_bool(
  'report',
  False,
  'Train nothing: measure the finished runs and write the report of what '
  'they show to --report_dir.',
)
_REPORT_DIR = flags.DEFINE_string(
  'report_dir',
  None,
  'Where --report writes; default <workdir>/<protocol>_report.',
)
_CONFIDENCE = flags.DEFINE_float(
  'verdict_confidence',
  verdicts.Rule.confidence,
  "The one-sided confidence of the verdicts' Welch test, in (0.5, 1): a "
  'claim is confirmed (refuted) when the difference of means over seeds in '
  "(against) its favour exceeds Student's t quantile at it times the "
  "difference's standard error.",
)
_MARGIN = flags.DEFINE_float(
  'verdict_margin',
  verdicts.Rule.margin,
  'Instead of the Welch test: a claim is confirmed (refuted) when the '
  'difference is more than this many standard errors in (against) its '
  'favour, whatever the degrees of freedom.',
)
_MIN_DIFFERENCE = flags.DEFINE_float(
  'verdict_min_difference',
  verdicts.Rule.min_difference,
  "The smallest difference (in the measure's unit) a verdict counts.",
)


def _report(data) -> str:
  lines = []
  for cell in data['cells']:
    done = sum(r['finished'] for r in cell['runs'])
    lines.append(
      f'cell {cell["cell"]} ({cell["claims"]}): {done}/{len(cell["runs"])} '
      'runs finished'
    )
    for row in cell['runs']:
      lines.append(
        f'  {row["run"]}: {row["epochs_done"]}/{row["num_epochs"]} epochs'
      )
  lines.append(
    f'about {data["hours_left_estimate"]:.1f} h of training left on 2 cores; '
    f'resume with: {data["command"]}'
  )
  return '\n'.join(lines)


def main(argv):
  del argv
  with stops.script_exit('rat_suite.scripts.campaign'):
    _campaign()


def _campaign():
  protocol = protocol_lib.get(_PROTOCOL.value)
  print(protocol.summary_line())
  if _REPORT.value:
    report_dir = _REPORT_DIR.value or f'{_WORKDIR.value}/{protocol.name}_report'
    with scripts.usage_errors():
      rule = verdicts.Rule(
        seeds=len(protocol.seeds),
        confidence=_CONFIDENCE.value,
        margin=_MARGIN.value,
        min_difference=_MIN_DIFFERENCE.value,
      )
    campaign_report.write_report(
      f'{_WORKDIR.value}/{protocol.name}',
      protocol,
      report_dir,
      campaign_report.command(_WORKDIR.value, protocol, report_dir, rule),
      rule,
    )
    return
  if _DRY_RUN.value:
    root = f'{_WORKDIR.value}/{protocol.name}'
    print(_report(campaign.progress(root, protocol, _WORKDIR.value)))
    return
  data = campaign.run(
    _WORKDIR.value,
    protocol,
    methods.Execution(_BACKEND.value, _WORKERS.value, ''),
  )
  print(_report(data))


if __name__ == '__main__':
  app.run(main)
