"""The campaign report's Markdown: status lines, the claims' table, blocks.

Pure functions of what `campaign_report` derived (rows of claims, curves,
run states); nothing here measures or reads a run.
"""

from collections.abc import Sequence
from typing import Any

from rat_suite.experiments import campaign as campaign_lib
from rat_suite.experiments import claims as claims_lib
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import tables
from rat_suite.walkers import rat_constants

REPORT_NAME = 'report.md'
"""The whole report, with a title."""
SUMMARY_NAME = 'summary.md'
"""The report without its title: the block of docs/results.md
(`results_page`)."""


def runs_text(specs: Sequence[runs_lib.RunSpec]) -> str:
  """Runs named compactly, seeds grouped: 'ours/flat/seed_{0,1,2}'."""
  seeds: dict[tuple[str, str], list[int]] = {}
  for spec in specs:
    seeds.setdefault((spec.method, spec.task), []).append(spec.seed)
  return ', '.join(
    f'{method}/{task}/seed_{s[0]}'
    if len(s) == 1
    else f'{method}/{task}/seed_{{{",".join(str(n) for n in s)}}}'
    for (method, task), s in seeds.items()
  )


def status_line(
  finished: Sequence[runs_lib.RunSpec], pending: Sequence[runs_lib.RunStatus]
) -> str:
  """Which runs a table pools and which are pending: started ones with
  their epochs, the others grouped."""
  total = len(finished) + len(pending)
  parts = [f'**{len(finished)} of {total} runs finished.**']
  if finished:
    parts.append(f'Pooled: {runs_text(finished)}.')
  started = [p.describe() for p in pending if p.started]
  waiting = [p.spec for p in pending if not p.started]
  if started:
    parts.append(f'Under way (not in the numbers): {", ".join(started)}.')
  if waiting:
    parts.append(f'Not started: {runs_text(waiting)}.')
  return ' '.join(parts)


def curves_table(data: dict[str, Any], num_epochs: int) -> str:
  """Each curve's seeds and its maximum advance at the first epoch, a tenth,
  half and all of `num_epochs` (m, mean ± std over finished seeds; the
  curves of finished runs are all `num_epochs` long)."""
  labels = methods_lib.labels()
  marks = sorted({1, max(1, num_epochs // 10), max(1, num_epochs // 2)})
  marks += [num_epochs] if marks[-1] != num_epochs else []
  out = []
  for c in data['curves']:
    out.append(
      [labels.get(c['method'], c['method']), c['task'], str(c['seeds'])]
      + [
        f'{c["mean"][e - 1]:.3f} ± {c["std"][e - 1]:.3f}'
        if e <= len(c['mean'])
        else '-'
        for e in marks
      ]
    )
  header = ['method', 'trained on', 'seeds'] + [f'epoch {e}' for e in marks]
  return tables.markdown_table(header, out)


def _value(value, digits: int = 3) -> str:
  return tables.number(value, digits)


def spread_text(s: dict[str, Any], fixed: bool = False) -> str:
  if fixed:
    return f'{_value(s["mean"])} (fixed gait: no seeds)'
  if not s['n']:
    return '- (0 seeds)'
  text = _value(s['mean'])
  if s['n'] > 1:
    text += f' [{_value(s["min"])}, {_value(s["max"])}]'
  return text + f' ({s["n"]} seed{"s" if s["n"] > 1 else ""})'


def measure_name(measure: str) -> str:
  """How the claims table names a measure."""
  if measure == 'fell':
    return 'share of test episodes that fell'
  if measure in claims_lib.CROSSING_DISTANCES:
    which = (
      'first 3 cm log'
      if measure == claims_lib.PAST_FIRST_3CM_LOG
      else '3 cm logs'
    )
    return (
      f'share of test episodes on course (neither fell nor deviated) with '
      f'all feet past the {which} (max advance >= '
      f'{claims_lib.CROSSING_DISTANCES[measure]():.2f} m)'
    )
  return measure.replace('_', ' ')


def claims_table(rows: Sequence[dict[str, Any]]) -> str:
  """The verdicts: each side's mean [min, max] over seeds, the difference
  in the claim's favour ± its standard error, the paper's values."""
  out = []
  for r in rows:
    difference = _value(r['difference'])
    if r['standard_error'] is not None:
      difference += f' ± {_value(r["standard_error"])}'
    if r.get('threshold') is not None:
      difference += (
        f' (needs {_value(r["threshold"])}; {r["degrees_of_freedom"]:.1f} df)'
      )
    better = 'higher' if r['higher_is_better'] else 'lower'
    out.append(
      [
        r['claim'],
        f'{measure_name(r["measure"])} ({better} is better)',
        f'{r["ours_side"]}: {spread_text(r["ours"])}',
        f'{r["theirs_side"]}: {spread_text(r["theirs"], r["theirs_fixed"])}',
        difference,
        f'{_value(r["paper_ours"])} / {_value(r["paper_theirs"])} '
        f'({r["source"]})',
        f'**{r["text"]}**',
      ]
    )
  return tables.markdown_table(
    [
      'claim',
      'measure',
      'ours: mean [min, max] over seeds',
      'theirs',
      "difference in the claim's favour ± se (the threshold; Welch df)",
      'paper: ours / theirs',
      'verdict',
    ],
    out,
  )


def twins_text(twins: Sequence[str]) -> str:
  if not twins:
    return 'no run finished yet'
  if len(twins) == 1:
    return f'every finished run on twin `{twins[0]}`'
  return (
    '**WARNING: the finished runs are of different twins, '
    + ', '.join(f'`{t}`' for t in twins)
    + '; the tables mix them**'
  )


def cells_lines(
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus], seeds: Sequence[int]
) -> list[str]:
  lines = []
  for cell in campaign_lib.CELLS:
    specs = cell.specs(seeds)
    finished = [s for s in specs if states[s].finished]
    pending = [states[s] for s in specs if not states[s].finished]
    total = len(specs)
    line = (
      f'- `{cell.name}` ({cell.claims}): {len(finished)} of {total} runs '
      'finished'
    )
    started = [p.describe() for p in pending if p.started]
    if started:
      line += '; under way: ' + ', '.join(started)
    lines.append(line + '.')
  return lines


def probe_block(rows: Sequence[dict[str, Any]], twins: Sequence[str]) -> str:
  """The probe cells' comparisons, apart from the paper's claims."""
  twin = (
    f'on twin {", ".join(f"`{t}`" for t in twins)}'
    if twins
    else 'no probe run finished yet'
  )
  ideal, nermo = rat_constants.IDEAL_SERVO, rat_constants.NERMO_SERVO
  return (
    f'**Probe: {claims_lib.PROBE_LOGS}** (not a claim of the paper, '
    'not among the verdicts above; cell `logs_probe`, '
    f"{twin}). Ours trained on logs on `servo='ideal'` "
    f'({ideal.force_limit:g} N m, no speed limit, no gear train: '
    "docs/twin.md) against ours on NeRmo's servo "
    f'({nermo.force_limit:g} N m, {nermo.max_speed:g} rad/s); "ours" below '
    'is the ideal servo. If it '
    "crosses where NeRmo's does not, the servo is what stops the rat; if "
    "neither crosses, the generator's reach may (docs/results.md, "
    '"The 3 cm logs").\n\n' + claims_table(rows)
  )


def beyond_block(
  rows: Sequence[dict[str, Any]], twins: dict[str, list[str]]
) -> str:
  """The comparisons of the cells beyond the paper, apart from its claims."""

  def twin(name: str) -> str:
    found = twins.get(name) or []
    return (
      f'twin {", ".join(f"`{t}`" for t in found)}'
      if found
      else 'no run finished yet'
    )

  authors = rat_constants.AUTHORS_SERVO
  return (
    '**Beyond the paper** (not claims of the paper, not among the verdicts '
    'above). Cell `curriculum` '
    f'({twin("curriculum")}): ours with a terrain curriculum '
    '(docs/training.md: the tallest obstacles from 1 to 4 cm, validation '
    "and test on the scene as designed) on NeRmo's servo, on logs and on "
    "'random', against ours as the campaign trained it. Cell "
    f"`authors_servo` ({twin('authors_servo')}): ours on the paper's own "
    f'actuators (kp {authors.gain:g} fore, {authors.hind_gain:g} hind, '
    f'{authors.force_limit:g} N m, no speed limit, 5 noslip iterations), '
    "its distances beside the paper's. A crossing counts only on course "
    '(neither fell nor deviated).\n\n' + claims_table(rows)
  )


def readme(report_command: str) -> str:
  return f"""# The paper-length campaign's report (provisional)

Made by, from the repository root (it trains nothing; rerun it as cells
finish, then `python -m rat_suite.scripts.results_tables` for
docs/results.md):

```bash
{report_command}
```

`{REPORT_NAME}`: where the campaign stands, the verdict on each claim and
the tables, each naming the finished runs it pools and the pending ones.
`report.json` and `claims.csv`: the same as data. `<table>/<table>.{{json,csv,
png}}`: each experiment on the finished runs (as `reproduce` writes them).
`cache/`: the test episodes measured, keyed by policy and protocol, so that
a rerun measures only the runs finished since. How it is made:
`rat_suite/experiments/campaign_report.py`; the rule of the verdicts:
`rat_suite/experiments/verdicts.py` and docs/results.md.
"""


def curriculum_block(
  summary_rows: Sequence[dict[str, Any]], figure: str
) -> str:
  """The curriculum runs' levels: top and last height, epochs at the
  scene's height."""
  return (
    "**The curriculum runs' levels** (the tallest obstacles each epoch "
    'trained at; the scene as designed: 3 cm logs, 1 cm prisms).\n\n'
    "| run | top height (cm) | last (cm) | epochs at the scene's height or "
    'above |\n| --- | --- | --- | --- |\n'
    + '\n'.join(
      f'| {r["method"]}/{r["task"]}/seed_{r["seed"]} | '
      f'{100 * r["top_height_m"]:.1f} | {100 * r["last_height_m"]:.1f} | '
      f'{r["epochs_at_or_above_scene"]} |'
      for r in summary_rows
    )
    + f'\n\nFigure: `{figure}`.'
  )


def climb_block(
  rows: Sequence[dict[str, Any]],
  bumps: Sequence[tuple[float, float]],
  figure: str,
) -> str:
  """Where each traced policy stops on logs (`campaign_report.stall_facts`
  per row), the 3 cm logs' bumps spanning `bumps` ((start, end) x each)."""
  labels = methods_lib.labels()
  spans = ', '.join(f'{a:.3f} to {b:.3f}' for a, b in bumps)
  return (
    '**Where the climb stops** (test episode 0 on logs of the pure Bezier '
    'gait and of the validation-best run of each method trained on logs; '
    'a foot is past a 3 cm log when its lowest point got beyond where the '
    f"log's bump meets the floor again; the bumps span x = {spans} m; a "
    'pair of feet reaches the lower of its two farthest x; the torso starts '
    'at x = 0). The last two columns count every test episode of the '
    "method (all its seeds) that crossed on course, its torso's max advance "
    f'past {claims_lib.logs_cleared_m():.3f} m (all four feet past the '
    f'first 3 cm log) and {claims_lib.all_logs_cleared_m():.3f} m (past '
    'all four) without a fall or a deviation. The logs are 1 m long, '
    '0.5 m to each side of the path: a traced episode that deviated may '
    'have walked round them, its feet past them in x without climbing '
    '(its farthest torso position to the side says).\n\n'
    '| method | run (best validation seed) | advance (m) | fell | '
    'deviated | torso to the side, max (m) | torso at '
    'the end, x (m) | torso rise (cm) | front feet reach, x (m) | hind feet '
    'reach, x (m) | 3 cm logs past: front feet | hind feet | test episodes '
    'across the first 3 cm log | across all four |\n'
    '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- '
    '| --- | --- |\n'
    + '\n'.join(
      f'| {labels[r["method"]]} | {r["run"] or "(fixed)"} | '
      f'{r["advance_distance"]:.3f} | {r["fell"]} | {r["deviated"]} | '
      f'{r["torso_max_side_m"]:.3f} | {r["torso_end_x"]:.3f} | '
      f'{r["torso_rise_cm"]:.1f} | {r["front_feet_reach_x"]:.3f} | '
      f'{r["hind_feet_reach_x"]:.3f} | {r["front_feet_past_logs"]} | '
      f'{r["hind_feet_past_logs"]} | '
      f'{r["crossed_first_on_course"]}/{r["test_episodes"]} | '
      f'{r["crossed_all_on_course"]}/{r["test_episodes"]} |'
      for r in rows
    )
    + f'\n\nFigure: `{figure}`.'
  )


def curves_block(curves: dict[str, Any], num_epochs: int, figure: str) -> str:
  return (
    "**Training curves of the campaign's ARS runs** (max advance per "
    'epoch, m, mean ± std over the finished seeds; pending runs not '
    'drawn).\n\n'
    + curves_table(curves, num_epochs)
    + f'\n\nFigure: `{figure}`.'
  )
