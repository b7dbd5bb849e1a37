"""Markdown tables from the results files: one function per experiment
(`paper.EXPERIMENTS` names it as its table), and the paper's numbers beside
ours (`paper_vs_ours`). `results_page` puts them in docs/results.md.
"""

import json
import os
from typing import Any

from rat_suite.experiments import ablation as ablation_lib
from rat_suite.experiments import methods
from rat_suite.experiments import paper_numbers
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import statistics


def load(
  results_root: str, protocol: str, experiment: str
) -> dict[str, Any] | None:
  """The JSON of one experiment's results; None when it was not run yet."""
  path = os.path.join(results_root, protocol, experiment, f'{experiment}.json')
  if not os.path.exists(path):
    return None
  with open(path) as f:
    return json.load(f)


def number(value, digits: int = 3, scale: float = 1.0) -> str:
  """A table's number: '-' for None, text as it is, else `digits` decimals
  of value * scale."""
  if value is None:
    return '-'
  if isinstance(value, str):
    return value
  return f'{value * scale:.{digits}f}'


def cell(
  outcome: dict[str, Any] | None, digits: int = 3, scale: float = 1.0
) -> str:
  """An outcome (`statistics.outcome`) as text: its label, +- std over
  seeds, and the count of falls or deviations when there were any."""
  if outcome is None:
    return '-'
  label = outcome['label']
  if isinstance(label, str):
    count = (
      outcome['falls'] if label == statistics.FALL else outcome['deviations']
    )
    return f'{label} ({count}/{outcome["episodes"]})'
  text = mean_and_spread(outcome | {'mean': label}, digits, scale)
  notes = []
  if outcome['falls']:
    notes.append(f'{outcome["falls"]}/{outcome["episodes"]} fell')
  if outcome['deviations']:
    notes.append(f'{outcome["deviations"]}/{outcome["episodes"]} deviated')
  return text + (f' ({", ".join(notes)})' if notes else '')


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
  """A Markdown table of `header` and `rows` (lists of cell texts)."""
  lines = [
    '| ' + ' | '.join(header) + ' |',
    '|' + '|'.join(' --- ' for _ in header) + '|',
  ]
  lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
  return '\n'.join(lines)


def _protocol_of(data: dict[str, Any]) -> protocol_lib.Protocol:
  fields = {k: v for k, v in data['protocol'].items() if k != 'streams'}
  fields['seeds'] = tuple(fields['seeds'])
  return protocol_lib.Protocol(**fields)


def caption(data: dict[str, Any]) -> str:
  """Which command, protocol and episodes made the results."""
  protocol = _protocol_of(data)
  training_time = protocol_lib.format_seconds(
    data.get('training_wall_time_s', 0.0)
  )
  # Results made before their JSON recorded it have the population std.
  spread = data.get('seed_spread', 'population std')
  return (
    f'_Made by `{data["command"]}`: {protocol.summary_line()}. '
    f'Training time of its runs: {training_time}. {twin_line(data)} '
    f"Means over run seeds (± {spread} over seeds) of each seed's mean over "
    'its test episodes; measures as defined in docs/reproduce.md._'
  )


NOT_RECORDED = 'not recorded'


def twins_of(run_facts) -> list[str]:
  """The distinct twin fingerprints (docs/twin.md) of runs, from their
  facts (`Trainer.summary`, as a result's JSON lists its runs), sorted; one,
  or the runs are of different physics. The one rule of the results'
  captions and the campaign report."""
  return sorted(
    {facts.get('twin_fingerprint') or NOT_RECORDED for facts in run_facts}
  )


def twin_line(data: dict[str, Any]) -> str:
  """Which twin trained the runs of the results (`twins_of`)."""
  found = twins_of(data.get('runs', []))
  if not found:
    return 'Twin: no runs.'
  if found == [NOT_RECORDED]:
    return 'Twin: not recorded (runs trained before the twin fingerprint).'
  if len(found) == 1:
    return f'Twin: `{found[0]}`.'
  return 'Twins (mixed): ' + ', '.join(f'`{f}`' for f in found) + '.'


_GAIT_COLUMNS = {  # measure: (header, digits, scale)
  'dominant_frequency_hz': ('gait cycle (Hz)', 2, 1.0),
  'airborne_fraction': ('no foot down (%)', 0, 100.0),
  'peak_speed_ratio': ('peak joint speed / limit', 2, 1.0),
  'foot_slip_m': ('foot slip (cm)', 1, 100.0),
  'mean_power_w': ('mean power (W)', 2, 1.0),
  'cost_of_transport': ('cost of transport', 2, 1.0),
}


def mean_and_spread(
  outcome: dict[str, Any] | None, digits: int = 3, scale: float = 1.0
) -> str:
  """An outcome's mean (whatever its label), +- std over seeds where it
  pools more than one."""
  if outcome is None or outcome.get('mean') is None:
    return '-'
  text = number(outcome['mean'], digits, scale)
  std = outcome.get('std_over_seeds')
  if std is not None and outcome['seeds'] > 1:
    text += f' ± {number(std, digits, scale)}'
  return text


def fig5_gait(data: dict[str, Any]) -> str:
  """How each method of Fig. 5 walks on its end point's test episodes; ''
  for results made before they recorded it."""
  gaits = data.get('gait')
  if not gaits:
    return ''
  labels = methods.labels()
  measures = [m for m in _GAIT_COLUMNS if m in gaits[0]]
  rows = [
    [g['task'], labels.get(g['method'], g['method']), str(g['seeds'])]
    + [mean_and_spread(g[m], *_GAIT_COLUMNS[m][1:]) for m in measures]
    for g in gaits
  ]
  header = ['scene', 'method', 'seeds'] + [
    _GAIT_COLUMNS[m][0] for m in measures
  ]
  return (
    'How each walks, on the same test episodes (mean ± std over seeds; '
    'docs/twin.md, "Gait realism", defines each): the gait cycle is the '
    "joints' strongest frequency (the Bezier gait's 0.8 s cycle is 1.25 Hz), "
    '"no foot down" the share of steps with every foot in the air, the peak '
    "joint speed is over the servo's no-load speed.\n\n"
    + markdown_table(header, rows)
  )


def fig5(data: dict[str, Any]) -> str:
  labels = methods.labels()
  scenes = list(dict.fromkeys(e['task'] for e in data['end_points']))
  names = list(dict.fromkeys(e['method'] for e in data['end_points']))
  rows = []
  for method in names:
    row = [labels.get(method, method)]
    for scene in scenes:
      e = next(
        (
          e
          for e in data['end_points']
          if e['method'] == method and e['task'] == scene
        ),
        None,
      )
      if e is None:  # No run of it (a report on part of the runs).
        row.append('-')
        continue
      last_epoch = {
        'mean': e['final_max_advance_mean'],
        'std_over_seeds': e['final_max_advance_std'],
        'seeds': e['seeds'],
      }
      row.append(f'{mean_and_spread(last_epoch)} / {cell(e["test_advance"])}')
    rows.append(row)
  baseline = data['baseline']
  rows.append(
    [labels.get(baseline['method'], baseline['method'])]
    + ['- / ' + cell(baseline['by_task'][s]) for s in scenes]
  )
  paper = data.get('paper_ours_final_advance')
  if paper:
    rows.append(
      [f'{labels["ours"]} in the paper (Table IV; Fig. 5 prints no numbers)']
      + [f'- / {number(paper[s])}' if s in paper else '-' for s in scenes]
    )
  ppo = (
    ' PPO: max advance of the update that ended its last episode / its '
    'last policy on the same test episodes.'
    if any(e['method'].startswith('ppo_') for e in data['end_points'])
    else ''
  )
  return (
    'Fig. 5 end points: max advance in the last epoch (m, over seeds) / '
    'final advance of the validation-best policy on test episodes of '
    f'its own scene (m).{ppo}\n\n'
    + markdown_table(['method'] + scenes, rows)
    + (f'\n\n{gait}' if (gait := fig5_gait(data)) else '')
  )


def table4(data: dict[str, Any]) -> str:
  scenes = list(dict.fromkeys(r['tested_on'] for r in data['rows']))
  rows = []
  for trained in dict.fromkeys(r['trained_on'] for r in data['rows']):
    row = [f'trained on {trained}']
    for tested in scenes:
      r = next(
        r
        for r in data['rows']
        if r['trained_on'] == trained and r['tested_on'] == tested
      )
      row.append(f'{cell(r)} [{number(r["paper"])}]')
    rows.append(row)
  return (
    "Table IV: ours, final advance (m) on each scene; the paper's in "
    'brackets.\n\n'
    + markdown_table([''] + [f'tested on {s}' for s in scenes], rows)
  )


def table5(data: dict[str, Any]) -> str:
  labels = methods.labels()
  names = list(dict.fromkeys(r['method'] for r in data['rows']))
  rows = []
  for scene in dict.fromkeys(r['tested_on'] for r in data['rows']):
    row = [scene]
    for key, paper_key, digits, scale in (
      ('max_advance', 'paper_max_advance', 3, 1.0),
      ('max_obstacle_clearance', 'paper_max_clearance', 1, 100.0),
    ):
      for method in names:
        r = next(
          r
          for r in data['rows']
          if r['tested_on'] == scene and r['method'] == method
        )
        row.append(f'{cell(r[key], digits, scale)} [{number(r[paper_key])}]')
    rows.append(row)
  header = (
    ['scene']
    + [f'max advance (m), {labels.get(m, m)}' for m in names]
    + [f'max clearance (cm), {labels.get(m, m)}' for m in names]
  )
  return (
    "Table V: trained on random; the paper's in brackets (its "
    'clearance has no stated unit).\n\n' + markdown_table(header, rows)
  )


def table6(data: dict[str, Any]) -> str:
  labels = methods.labels()
  columns = [(r['trained_on'], r['method']) for r in data['rows']]
  rows = []
  for measure in paper_numbers.TABLE6_MEASURES:
    row = [measure.replace('_', ' ')]
    for trained, method in columns:
      r = next(
        r
        for r in data['rows']
        if r['trained_on'] == trained and r['method'] == method
      )
      row.append(f'{cell(r[measure])} [{number(r["paper_" + measure])}]')
    rows.append(row)
  header = ['on flat'] + [
    f'{labels.get(m, m)}, trained on {t}' for t, m in columns
  ]
  return (
    "Table VI: stability on flat (m; m/s^2); the paper's in "
    'brackets.\n\n' + markdown_table(header, rows)
  )


def ppo(data: dict[str, Any]) -> str:
  """The PPO comparison: test advance and cost per (method, task)."""
  labels = methods.labels()
  rows = []
  for c in data['cells']:
    rows.append(
      [
        labels.get(c['method'], c['method']),
        c['task'],
        cell(c['test_advance']),
        f'{c["steps_per_run"] / 1e6:.2f} M',
        protocol_lib.format_seconds(c['wall_time_s_per_run']),
        f'{c["steps_per_second"]:,.0f}',
      ]
    )
  budget = (data.get('protocol') or {}).get('ppo_episodes')
  if budget is None:  # PPO gets the ARS runs' environment steps.
    caption = (
      'PPO against ours at equal environment steps: final advance (m) of '
      "each run's policy (ARS: the validation-best; PPO: the last) on test "
      'episodes of the scene it trained on, and the cost of a run (PPO in '
      "one process; ARS with the runner's serial backend, one core)."
    )
  else:  # The paper's budgets: PPO's in episodes, ARS's in epochs.
    caption = (
      f'PPO ({budget} episodes a run) against ours (ARS, '
      f'{data["protocol"]["num_epochs"]} epochs a run): final advance (m) '
      "of each run's policy (ARS: the validation-best; PPO: the last) on "
      'test episodes of the scene it trained on, and the cost of a run as '
      'it was trained (PPO in one process; ARS on the workers of its run).'
    )
  return (
    caption
    + '\n\n'
    + markdown_table(
      [
        'method',
        'trained and tested on',
        'final advance (m)',
        'steps a run',
        'wall time a run',
        'steps/s',
      ],
      rows,
    )
    + _resumed_line(data)
  )


def _resumed_line(data: dict[str, Any]) -> str:
  """The PPO runs that were resumed, and after which updates: a resumed
  PPO run is not bit for bit an unbroken one (rat_suite.ppo.trainer)."""
  resumed = [
    f'{r["run"]} after update{"s" if len(r["resumed_after_updates"]) > 1 else ""} '
    + ', '.join(str(u) for u in r['resumed_after_updates'])
    for r in data.get('runs', [])
    if r.get('resumed_after_updates')
  ]
  if not resumed:
    return ''
  return (
    '\n\nResumed PPO runs (not bit for bit an unbroken run; docs/ppo.md): '
    + '; '.join(resumed)
    + '.'
  )


def ablation(data: dict[str, Any]) -> str:
  """One table per factor: advance on 'random' and the four scenes, gait."""
  tested = [t for t in ablation_lib.TESTS if f'advance_{t}' in data['rows'][0]]
  blocks = []
  # In the study's own order (the JSON's keys are sorted).
  order = [f for f in ablation_lib.FACTORS if f in data['factors']]
  order += [f for f in data['factors'] if f not in order]
  for factor in order:
    settings = data['factors'][factor]
    rows = []
    for r in (r for r in data['rows'] if r['factor'] == factor):
      row = [f'`{r["method"]}`', r['reading']]
      row += [cell(r[f'advance_{t}'], 2) for t in tested]
      row += [
        number((r[key] or {}).get('mean'), *_GAIT_COLUMNS[key][1:])
        for key in ablation_lib.GAIT_MEASURES
      ]
      rows.append(row)
    header = ['run', 'reading']
    header += [f'advance on {t} (m)' for t in tested]
    header += [_GAIT_COLUMNS[key][0] for key in ablation_lib.GAIT_MEASURES]
    blocks.append(
      f'**{factor}** (`{settings}`)\n\n' + markdown_table(header, rows)
    )
  return (
    "Ablation, trained on 'random': final advance on the test episodes of "
    'each scene (mean ± std over seeds; falls and deviations counted), and '
    "the gait on the 'random' test episodes. `ours` and `rahme` are the "
    'baselines in every table.\n\n' + '\n\n'.join(blocks)
  )


def _figure_summary(data: dict[str, Any], key: str, extra: str) -> str:
  labels = methods.labels()
  rows = [
    [
      labels.get(r['method'], r['method']),
      r['run'] or '(fixed)',
      number(r['advance_distance']),
      str(r['fell']),
    ]
    + ([number(r.get(extra), 1, 100.0)] if extra else [])
    for r in data[key]
  ]
  header = ['method', 'run (best validation seed)', 'advance (m)', 'fell']
  return markdown_table(
    header + (['front-left max clearance (cm)'] if extra else []), rows
  )


def fig6(data: dict[str, Any]) -> str:
  return 'Fig. 6: planks, test episode 0.\n\n' + _figure_summary(
    data, 'rows', ''
  )


def fig7(data: dict[str, Any]) -> str:
  return 'Fig. 7: planks, test episode 0.\n\n' + _figure_summary(
    data, 'summary', 'front_left_max_clearance'
  )


def paper_vs_ours(results_root: str, protocol: str) -> str:
  """One table of the paper's numbers beside ours, Tables IV to VI."""
  rows = []
  found = []
  t4 = load(results_root, protocol, 'table4')
  if t4:
    found.append(t4)
    for r in t4['rows']:
      rows.append(
        [
          f'IV: trained {r["trained_on"]}, tested {r["tested_on"]}',
          'final advance (m)',
          number(r['paper']),
          cell(r),
        ]
      )
  t5 = load(results_root, protocol, 'table5')
  if t5:
    found.append(t5)
    for r in t5['rows']:
      rows.append(
        [
          f'V: {r["method"]}, tested {r["tested_on"]}',
          'max advance (m)',
          number(r['paper_max_advance']),
          cell(r['max_advance']),
        ]
      )
      if r['max_obstacle_clearance'] is not None:
        rows.append(
          [
            f'V: {r["method"]}, tested {r["tested_on"]}',
            'max clearance (ours cm, paper unit unstated)',
            number(r['paper_max_clearance']),
            cell(r['max_obstacle_clearance'], 1, 100.0),
          ]
        )
  t6 = load(results_root, protocol, 'table6')
  if t6:
    found.append(t6)
    for r in t6['rows']:
      for measure in paper_numbers.TABLE6_MEASURES:
        rows.append(
          [
            f'VI: {r["method"]}, trained {r["trained_on"]}',
            measure.replace('_', ' '),
            number(r['paper_' + measure]),
            cell(r[measure]),
          ]
        )
  if not rows:
    return f'_No results of protocol {protocol!r} yet._'
  commands = ', '.join(f'`{d["command"]}`' for d in found)
  # The three tables may come from different trainings (one regenerated,
  # the others not yet): the twins of all their runs, mixed when they differ.
  pooled = {'runs': [run for d in found for run in d.get('runs', [])]}
  return (
    f"_The paper's numbers beside ours, from {commands}; "
    f'{_protocol_of(found[0]).summary_line()}. {twin_line(pooled)}_\n\n'
    + markdown_table(['table, case', 'measure', 'paper', 'ours'], rows)
  )
