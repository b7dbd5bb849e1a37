"""The README's headline tables, made from the campaign's report files.

Two tables, as the README shows them (`results_page`, block
`<folder>/headline`): the final advance of each method trained and tested on
one scene (Fig. 5's end points and Table IV's diagonal, PPO from the PPO
comparison, the pure Bezier gait), and Table V (trained on 'random', tested
on every scene, max advance); each cell the mean ± sample std over seeds,
falls named, the paper's number in brackets where it prints one; then the
verdicts' count. Every figure is the report's, so the README never holds a
hand copy.
"""

import json
import os
from typing import Any

from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import paper_numbers
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables

_METHOD_ORDER = ('ours', 'rahme', 'ars_end', 'ars_pos', 'ppo_end', 'ppo_pos')


def _load(folder: str, experiment: str) -> dict[str, Any] | None:
  path = os.path.join(folder, experiment, f'{experiment}.json')
  if not os.path.exists(path):
    return None
  with open(path) as f:
    return json.load(f)


def _std(value: float | None) -> str:
  """2 decimals; 3 where 2 would print 0.00."""
  if value is None:
    return ''
  return f'{value:.2f}' if round(value, 2) else f'{value:.3f}'


def _paper(value) -> str:
  if value is None:
    return ''
  if isinstance(value, str):
    return ' [falls]' if value == statistics.FALL else f' [{value}]'
  return f' [{value:.2f}]'


def cell(
  outcome: dict[str, Any] | None, paper=None, most_seeds: int | None = None
) -> str:
  """One cell: 'falls (28/30)' when most fell, else 'mean ± std' with the
  falls; the seeds it pools where they are fewer than `most_seeds` (a
  campaign part way); the paper's value in brackets."""
  if outcome is None or outcome.get('mean') is None:
    return ''
  falls, episodes = outcome['falls'], outcome['episodes']
  seeds = outcome.get('seeds')
  few = (
    f', {seeds} seed{"s" if seeds != 1 else ""}'
    if seeds is not None and most_seeds is not None and seeds < most_seeds
    else ''
  )
  if outcome['label'] == statistics.FALL:
    return f'falls ({falls}/{episodes}{few}){_paper(paper)}'
  text = f'{outcome["mean"]:.2f}'
  if outcome.get('std_over_seeds') is not None:
    text += f' ± {_std(outcome["std_over_seeds"])}'
  if falls:
    text += f', {falls}/{episodes} fell'
  return text + few + _paper(paper)


def _most_seeds(outcomes) -> int | None:
  counts = [o['seeds'] for o in outcomes if o and o.get('seeds') is not None]
  return max(counts, default=None)


def _scene_table(folder: str) -> str | None:
  fig5, ppo = _load(folder, 'fig5'), _load(folder, 'ppo')
  if fig5 is None:
    return None
  found: dict[tuple[str, str], dict[str, Any]] = {}
  for point in fig5['end_points']:
    found[(point['method'], point['task'])] = point['test_advance']
  for entry in (ppo or {}).get('cells', []):
    if entry['method'] != 'ours':
      found.setdefault((entry['method'], entry['task']), entry['test_advance'])
  scenes = protocol_lib.SCENES
  shown = [m for m in _METHOD_ORDER if any((m, s) in found for s in scenes)]
  labels = [methods_lib.get(m).label for m in shown] + ['pure Bezier']
  baseline = fig5.get('baseline', {}).get('by_task', {})
  most = _most_seeds(found.values())
  rows = []
  for scene in scenes:
    row = [scene] + [
      cell(
        found.get((m, scene)),
        paper_numbers.TABLE4[scene][scene] if m == 'ours' else None,
        most,
      )
      for m in shown
    ]
    bezier = baseline.get(scene)
    row.append('' if bezier is None else f'{bezier["mean"]:.2f}')
    rows.append(row)
  return tables.markdown_table(['scene', *labels], rows)


def _table5(folder: str) -> str | None:
  table5 = _load(folder, 'table5')
  if table5 is None:
    return None
  rows = {(r['tested_on'], r['method']): r for r in table5['rows']}
  shown = [m for m in _METHOD_ORDER if any(k[1] == m for k in rows)]
  labels = [methods_lib.get(m).label for m in shown]
  most = _most_seeds(r['max_advance'] for r in rows.values())
  lines = []
  for scene in (protocol_lib.RANDOM, *protocol_lib.SCENES):
    row = [scene]
    for m in shown:
      r = rows.get((scene, m))
      row.append(
        ''
        if r is None
        else cell(r['max_advance'], r['paper_max_advance'], most)
      )
    lines.append(row)
  return tables.markdown_table(['tested on', *labels], lines)


def _verdicts(folder: str) -> str | None:
  path = os.path.join(folder, 'report.json')
  if not os.path.exists(path):
    return None
  with open(path) as f:
    counts = json.load(f)['verdicts']
  total = sum(counts.values())
  return (
    f"The verdicts on the paper's claims: {total} comparisons, "
    f'{counts.get("confirmed", 0)} confirmed, {counts.get("refuted", 0)} '
    f'refuted, {counts.get("not separable", 0)} not separable'
    + (f', {counts["pending"]} pending' if counts.get('pending') else '')
    + ' ([the report](results/paper_report/report.md)).'
  )


def render(folder: str) -> str:
  """The headline block of the report in `folder` (e.g.
  results/paper_report)."""
  scenes, table5, verdict = (
    _scene_table(folder),
    _table5(folder),
    _verdicts(folder),
  )
  if scenes is None or table5 is None:
    return f'_No report in {folder} yet._'
  return '\n'.join(
    [
      'Trained and tested on one scene (Fig. 5, Table IV; final advance):',
      '',
      scenes,
      '',
      'Trained on `random`, tested on each scene (Table V; maximum advance):',
      '',
      table5,
      '',
      verdict or '',
    ]
  ).rstrip('\n')
