"""The campaign's results so far: its finished runs measured, nothing trained.

The campaign (`campaign`) trains for many hours across sessions; this module
reads what it has made and writes, for each experiment its cells feed, the
tables, figures and verdicts that the finished runs give:

  fig5    Fig. 5: ours, Rahme et al., ARS-end and ARS-pos on the four scenes
          (the runs of cells 'compared', 'scenes' and 'fig5_*'; PPO's
          curves, by steps, are the ppo table's);
  table4  ours trained on each scene, tested on each;
  table5  ours and Rahme et al. trained on 'random', tested on every scene;
  table6  both trained on flat and on 'random', tested on flat;
  ppo     PPO-end and PPO-pos against ours on flat and 'random';
  curves  the training curves of every ARS run of the campaign, 'random'
          included (Fig. 5 has no 'random' panel);
  claims  a verdict on each claim these runs test (`claims.CLAIMS`, `verdicts`).

Honest about partial cells: a run counts only when it is finished (its
checkpoint holds the protocol's epochs and no live process holds its lock);
every table lists the runs it pooled and the runs still pending, and a table
none of whose runs is finished is not computed at all. Selection and test
never meet: each run's policy is its validation-best (chosen on the
validation stream by the trainer, `paper._policy`), measured on the test
stream (`measure.measure_test_episodes`), as `reproduce` does.

Test measurements are cached under `<report_dir>/cache/` (keyed by the
policy and the protocol, `measure`), never in the runs' folders, which
belong to the campaign; a rerun measures only the runs finished since.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import datetime
import math
import os
from typing import Any

from rat_suite.arenas import random_prisms
from rat_suite.arenas import scenes
from rat_suite.common import run_files
from rat_suite.common import stops
from rat_suite.experiments import campaign as campaign_lib
from rat_suite.experiments import claims as claims_lib
from rat_suite.experiments import figures
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import paper
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables
from rat_suite.experiments import verdicts
from rat_suite.experiments import writers
from rat_suite.walkers import rat_constants

SCENES = protocol_lib.SCENES
RANDOM = protocol_lib.RANDOM
REPORT_NAME = 'report.md'
"""The whole report, with a title."""
SUMMARY_NAME = 'summary.md'
"""The report without its title: the block of docs/results.md
(`results_page`)."""
CURVE_METHODS = (
  'ours',
  'rahme',
  'ours_ideal_servo',
  'ours_curriculum',
  'ours_authors_servo',
)
"""The campaign's ARS methods, whose curves share an axis of epochs."""


# ------------------------------------------------------------ the runs --
def campaign_specs(
  seeds: Sequence[int], probes: bool | None = None
) -> list[runs_lib.RunSpec]:
  """Every run of the campaign's cells, in their order; with `probes` True
  (False) those of its probe cells only (of its paper cells only)."""
  return [
    s
    for cell in campaign_lib.CELLS
    if probes is None or cell.probe == probes
    for s in cell.specs(seeds)
  ]


def cell_specs(name: str, seeds: Sequence[int]) -> list[runs_lib.RunSpec]:
  """The runs of the campaign's cell `name`."""
  (cell,) = [c for c in campaign_lib.CELLS if c.name == name]
  return cell.specs(seeds)


def split(
  specs: Sequence[runs_lib.RunSpec],
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
) -> tuple[list[runs_lib.RunSpec], list[runs_lib.RunStatus]]:
  """(finished runs, states of the pending ones) of `specs`."""
  finished = [s for s in specs if states[s].finished]
  pending = [states[s] for s in specs if not states[s].finished]
  return finished, pending


# ---------------------------------------------------------- the tables --
@dataclasses.dataclass(frozen=True)
class Table:
  """One experiment of `paper` on the campaign's runs.

  Attributes:
    name: The experiment's name (`paper.EXPERIMENTS`), and its folder here.
    title: Its heading in the report.
    specs: The runs it needs, from the protocol's seeds.
  """

  name: str
  title: str
  specs: Callable[[Sequence[int]], list[runs_lib.RunSpec]]


def _experiment_specs(
  name: str,
) -> Callable[[Sequence[int]], list[runs_lib.RunSpec]]:
  return lambda seeds: paper.required_runs(name, seeds)


TABLES = (
  Table(
    'table5',
    "Table V: trained on 'random', tested on every scene",
    _experiment_specs('table5'),
  ),
  Table('table6', 'Table VI: stability on flat', _experiment_specs('table6')),
  Table(
    'fig5',
    'Fig. 5: ours, Rahme et al., ARS-end and ARS-pos on the four scenes',
    _experiment_specs('fig5'),
  ),
  Table(
    'table4',
    'Table IV: ours trained on one scene, tested on each',
    _experiment_specs('table4'),
  ),
  Table('ppo', 'PPO against ours', _experiment_specs('ppo')),
)
"""The report's tables, in the order of the cells that feed them."""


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


def _status_line(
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


def _run_facts(ctx: paper.Context, specs) -> list[dict[str, Any]]:
  out = []
  for spec in specs:
    trainer = methods_lib.trainer_of(spec.method)
    out.append(
      dict(run=spec.name, **trainer.summary(runs_lib.run_dir(ctx.root, spec)))
    )
  return out


def table_result(
  ctx: paper.Context,
  table: Table,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
  command: str,
) -> dict[str, Any] | None:
  """Experiment `table.name` on the finished runs alone (None when none is
  finished), with the runs it pooled and those pending; its figure still
  to draw ('figure')."""
  finished, pending = split(table.specs(ctx.protocol.seeds), states)
  if not finished:
    return None
  result = paper.get(table.name).run(ctx, finished)
  facts = _run_facts(ctx, finished)
  result.update(
    experiment=table.name,
    command=command,
    protocol=ctx.protocol.describe(),
    runs=facts,
    runs_finished=[s.name for s in finished],
    runs_pending=[p.describe() for p in pending],
    training_wall_time_s=float(sum(f['wall_time_s'] for f in facts)),
    measures='rat_suite/metrics.py; docs/reproduce.md',
    seed_spread=statistics.SEED_SPREAD,
    versions=writers.versions(),
  )
  return result


def write_result(folder: str, name: str, result: dict[str, Any]) -> None:
  """`<folder>/<name>.{json,csv,png}`, as `paper.run_experiment` writes
  them (no policies copied: the runs keep theirs)."""
  draw = result.pop('figure', None)
  with stops.deferred():
    writers.write_result_files(folder, name, result, result['rows'], draw)


# ---------------------------------------------------------- the curves --
def curves_result(
  ctx: paper.Context, states: dict[runs_lib.RunSpec, runs_lib.RunStatus]
) -> dict[str, Any] | None:
  """Max advance per epoch of every finished ARS run of the campaign, mean
  and std over its finished seeds, per training task; None when no ARS run
  is finished."""
  tasks = (RANDOM,) + SCENES
  specs = [s for s in states if s.method in CURVE_METHODS]
  curves, rows = [], []
  for task in tasks:
    for method in CURVE_METHODS:
      chosen = [s for s in specs if s.method == method and s.task == task]
      finished, _ = split(chosen, states)
      if not finished:
        continue
      curve, curve_rows = paper.training_curve(ctx, finished)
      curves.append(curve)
      rows += curve_rows
  if not curves:
    return None
  labels, colors = methods_lib.labels(), methods_lib.colors()
  # A curriculum run's training episodes are at its level, not the scene's.
  for method, _ in claims_lib.CURRICULUM_METHODS:
    labels[method] += ' (at its training level)'
  return {
    'curves': curves,
    'rows': rows,
    'figure': lambda path: figures.training_curves(
      curves, {}, path, labels=labels, colors=colors
    ),
  }


def curriculum_result(
  ctx: paper.Context, states: dict[runs_lib.RunSpec, runs_lib.RunStatus]
) -> dict[str, Any] | None:
  """Each finished curriculum run's level per epoch (its progress.csv): the
  obstacle height it trained at and the share of rollouts that passed;
  None when none is finished."""
  methods = [method for method, _ in claims_lib.CURRICULUM_METHODS]
  chosen = [s for s in states if s.method in methods]
  finished, _ = split(chosen, states)
  if not finished:
    return None
  runs: list[dict[str, Any]] = []
  rows: list[dict[str, Any]] = []
  for spec in finished:
    trainer = methods_lib.trainer_of(spec.method)
    progress = trainer.progress(runs_lib.run_dir(ctx.root, spec))
    epochs = [int(e) + 1 for e in progress['epoch']]
    heights = [float(h) for h in progress['curriculum_value']]
    passed = [float(x) for x in progress['curriculum_passed']]
    label = methods_lib.get(spec.method).label
    runs.append(
      dict(
        method=spec.method,
        label=label,
        task=spec.task,
        seed=spec.seed,
        epochs=epochs,
        heights=heights,
      )
    )
    rows += [
      dict(
        method=spec.method,
        task=spec.task,
        seed=spec.seed,
        epoch=e,
        height_m=h,
        passed=x,
      )
      for e, h, x in zip(epochs, heights, passed)
    ]
  scene_heights = {
    'logs': float(scenes.Logs().proud_heights.max()),
    RANDOM: float(random_prisms.DEFAULT_MAX_HEIGHT),
  }
  summary = [
    dict(
      method=r['method'],
      task=r['task'],
      seed=r['seed'],
      top_height_m=max(r['heights']),
      last_height_m=r['heights'][-1],
      epochs_at_or_above_scene=sum(
        h >= scene_heights.get(r['task'], math.inf) - 1e-12
        for h in r['heights']
      ),
    )
    for r in runs
  ]
  return {
    'runs': runs,
    'summary': summary,
    'rows': rows,
    'figure': lambda path: figures.curriculum_levels(runs, path, scene_heights),
  }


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


def _seed_value(
  ctx: paper.Context, method: str, spec, tested_on: str, measure: str
) -> float | None:
  """A seed's mean of `measure` over its test episodes on `tested_on`
  (`spec` None: a fixed method's)."""
  episodes = paper.measured(ctx, method, spec, tested_on)
  if measure in claims_lib.CROSSING_DISTANCES:
    distance = claims_lib.CROSSING_DISTANCES[measure]()
    episodes = [
      {measure: float(claims_lib.on_course(e) and e['max_advance'] >= distance)}
      for e in episodes
    ]
  return statistics.seed_mean(episodes, measure)


def side_values(
  ctx: paper.Context,
  side: claims_lib.Side,
  measure: str,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
) -> tuple[list[float], list[runs_lib.RunStatus]]:
  """(each finished seed's mean of `measure` on its test episodes, the
  pending runs) of one side of a claim; a fixed side's one value is its
  mean over the same test episodes."""
  if side.trained_on is None:  # A fixed side.
    value = _seed_value(ctx, side.method, None, side.tested_on, measure)
    return ([] if value is None else [value]), []
  specs = runs_lib.specs_for(
    (side.method,), (side.trained_on,), ctx.protocol.seeds
  )
  finished, pending = split(specs, states)
  values = []
  for spec in finished:
    value = _seed_value(ctx, side.method, spec, side.tested_on, measure)
    if value is not None:
      values.append(value)
  return values, pending


def claim_rows(
  ctx: paper.Context,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
  rule: verdicts.Rule,
  claims: Sequence[claims_lib.Claim] = claims_lib.CLAIMS,
) -> list[dict[str, Any]]:
  """Each claim's verdict, with both sides' spreads and the paper's."""
  rows = []
  for claim in claims:
    ours, ours_pending = side_values(ctx, claim.ours, claim.measure, states)
    theirs, theirs_pending = side_values(
      ctx, claim.theirs, claim.measure, states
    )
    if claim.theirs.fixed:
      (reference,) = theirs
      verdict = verdicts.ahead_of_reference(
        ours, reference, claim.higher_is_better, rule
      )
    else:
      verdict = verdicts.ahead(ours, theirs, claim.higher_is_better, rule)
    rows.append(
      {
        'claim': claim.group,
        'measure': claim.measure,
        'higher_is_better': claim.higher_is_better,
        'ours_side': claim.ours.describe(),
        'theirs_side': claim.theirs.describe(),
        'ours_values': ours,
        'theirs_values': theirs,
        'theirs_fixed': claim.theirs.fixed,
        'pending': [p.describe() for p in ours_pending + theirs_pending],
        'paper_ours': claim.paper[0],
        'paper_theirs': claim.paper[1],
        'source': claim.source,
        **verdict,
      }
    )
  return rows


def _value(value, digits: int = 3) -> str:
  return tables.number(value, digits)


def _spread_text(s: dict[str, Any], fixed: bool = False) -> str:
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
        f'{r["ours_side"]}: {_spread_text(r["ours"])}',
        f'{r["theirs_side"]}: {_spread_text(r["theirs"], r["theirs_fixed"])}',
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


def verdict_counts(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
  out = {
    v: 0
    for v in (
      verdicts.CONFIRMED,
      verdicts.REFUTED,
      verdicts.NOT_SEPARABLE,
      verdicts.PENDING,
    )
  }
  for r in rows:
    out[r['verdict']] += 1
  return out


# ---------------------------------------------------------- the report --
def twin_fingerprints(
  ctx: paper.Context, finished: Sequence[runs_lib.RunSpec]
) -> list[str]:
  """The distinct twin fingerprints of the finished runs: one, or the
  report pools runs of different physics."""
  found = set()
  for spec in finished:
    trainer = methods_lib.trainer_of(spec.method)
    summary = trainer.summary(runs_lib.run_dir(ctx.root, spec))
    found.add(summary.get('twin_fingerprint') or 'unknown')
  return sorted(found)


def _twins_text(twins: Sequence[str]) -> str:
  if not twins:
    return 'no run finished yet'
  if len(twins) == 1:
    return f'every finished run on twin `{twins[0]}`'
  return (
    '**WARNING: the finished runs are of different twins, '
    + ', '.join(f'`{t}`' for t in twins)
    + '; the tables mix them**'
  )


def command(
  workdir: str,
  protocol: protocol_lib.Protocol,
  report_dir: str,
  rule: verdicts.Rule | None = None,
) -> str:
  """The command that writes the report: with the flags of `rule`'s
  thresholds where they are not the defaults."""
  words = [
    campaign_lib.command(workdir, protocol),
    f'--report --report_dir={report_dir}',
  ]
  default = verdicts.Rule(seeds=rule.seeds) if rule else None
  for field in ('confidence', 'margin', 'min_difference'):
    value = getattr(rule, field, None)
    if rule and value != getattr(default, field):
      words.append(f'--verdict_{field}={value:g}')
  return ' '.join(words)


def _cells_lines(
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus], seeds: Sequence[int]
) -> list[str]:
  lines = []
  for cell in campaign_lib.CELLS:
    finished, pending = split(cell.specs(seeds), states)
    total = len(finished) + len(pending)
    line = (
      f'- `{cell.name}` ({cell.claims}): {len(finished)} of {total} runs '
      'finished'
    )
    started = [p.describe() for p in pending if p.started]
    if started:
      line += '; under way: ' + ', '.join(started)
    lines.append(line + '.')
  return lines


def write_report(
  root: str,
  protocol: protocol_lib.Protocol,
  report_dir: str,
  report_command: str,
  rule: verdicts.Rule,
  log: Callable[[str], None] = print,
) -> dict[str, Any]:
  """Measures the campaign's finished runs in `root` and writes the report
  to `report_dir`; trains nothing, writes nothing in `root`.

  Returns:
    What `<report_dir>/report.json` holds: the runs' states, each table's
    finished and pending runs, the claims' verdicts.
  """
  ctx = paper.Context(
    protocol=protocol,
    root=root,
    results_dir=report_dir,
    log=log,
    cache_root=os.path.join(report_dir, 'cache'),
  )
  specs = campaign_specs(protocol.seeds)
  states = {s: runs_lib.status(root, s, protocol) for s in specs}
  os.makedirs(report_dir, exist_ok=True)
  blocks = []
  made: dict[str, Any] = {}
  for table in TABLES:
    finished, pending = split(table.specs(protocol.seeds), states)
    log(
      f'{table.name}: {len(finished)} of {len(finished) + len(pending)} '
      'runs finished.'
    )
    result = table_result(ctx, table, states, report_command)
    status = _status_line(finished, pending)
    if result is None:
      blocks.append(f'**{table.title}.** {status} Not computed yet.')
      made[table.name] = None
      continue
    folder = os.path.join(report_dir, table.name)
    write_result(folder, table.name, result)
    made[table.name] = {
      'finished': result['runs_finished'],
      'pending': result['runs_pending'],
    }
    blocks.append(
      f'**{table.title}.** {status}\n\n{paper.get(table.name).table(result)}'
      f'\n\nFiles: `{folder}/{table.name}.{{json,csv,png}}`.'
    )
  curves = curves_result(ctx, states)
  if curves is not None:
    write_result(os.path.join(report_dir, 'curves'), 'curves', curves)
    blocks.insert(
      0,
      "**Training curves of the campaign's ARS runs** (max advance per "
      'epoch, m, mean ± std over the finished seeds; pending runs not '
      'drawn).\n\n'
      + curves_table(curves, protocol.num_epochs)
      + f'\n\nFigure: `{os.path.join(report_dir, "curves", "curves.png")}`.',
    )
  curriculum = curriculum_result(ctx, states)
  if curriculum is not None:
    summary_rows = curriculum['summary']
    write_result(
      os.path.join(report_dir, 'curriculum'), 'curriculum', curriculum
    )
    blocks.append(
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
      + f'\n\nFigure: `{os.path.join(report_dir, "curriculum", "curriculum.png")}`.'
    )
  claims = claim_rows(ctx, states, rule)
  writers.write_csv(
    os.path.join(report_dir, 'claims.csv'),
    [
      {k: v for k, v in r.items() if k not in ('ours', 'theirs')}
      | {'ours_mean': r['ours']['mean'], 'theirs_mean': r['theirs']['mean']}
      for r in claims
    ],
  )
  counts = verdict_counts(claims)
  paper_specs = campaign_specs(protocol.seeds, probes=False)
  twins = twin_fingerprints(ctx, split(paper_specs, states)[0])
  probe_rows = claim_rows(ctx, states, rule, claims_lib.PROBE_CLAIMS)
  probe_finished = split(cell_specs('logs_probe', protocol.seeds), states)[0]
  probe_twins = twin_fingerprints(ctx, probe_finished)
  blocks.append(_probe_block(probe_rows, probe_twins))
  beyond_rows = claim_rows(ctx, states, rule, claims_lib.BEYOND_CLAIMS)
  beyond_twins = {
    name: twin_fingerprints(
      ctx, split(cell_specs(name, protocol.seeds), states)[0]
    )
    for name in ('curriculum', 'authors_servo')
  }
  blocks.append(_beyond_block(beyond_rows, beyond_twins))
  summary = '\n'.join(
    [
      f'_Provisional: made by `{report_command}` on '
      f'{datetime.datetime.now(datetime.UTC):%Y-%m-%d} '
      f'from the finished runs of `{root}`; {protocol.summary_line()}. '
      'A run counts only when all its epochs are done; every table names '
      'the runs it pools and those pending. Each run is tested with its '
      'validation-best policy on the test episodes; means over seeds '
      "(± sample std over seeds) of each seed's mean over its test episodes._",
      '',
      f'Where the campaign stands ({_twins_text(twins)}):',
      '',
      *_cells_lines(states, protocol.seeds),
      '',
      f'**Comparisons** ({len(claims)}: {counts[verdicts.CONFIRMED]} confirmed, '
      f'{counts[verdicts.REFUTED]} refuted, '
      f'{counts[verdicts.NOT_SEPARABLE]} not separable, '
      f'{counts[verdicts.PENDING]} pending). Rule: {rule.describe()} '
      '(docs/results.md, "Paper-length campaign").',
      '',
      claims_table(claims),
      '',
      '\n\n'.join(blocks),
    ]
  )
  run_files.write_text_atomically(
    os.path.join(report_dir, SUMMARY_NAME), summary + '\n'
  )
  run_files.write_text_atomically(
    os.path.join(report_dir, REPORT_NAME),
    '# The paper-length campaign: what its finished runs show\n\n'
    + summary
    + '\n',
  )
  data = {
    'command': report_command,
    'protocol': protocol.describe(),
    'rule': dataclasses.asdict(rule),
    'runs': [
      {
        'run': s.name,
        'epochs_done': states[s].epochs_done,
        'num_epochs': states[s].num_epochs,
        'finished': states[s].finished,
        'in_training': states[s].trained_by is not None,
      }
      for s in specs
    ],
    'tables': made,
    'curves': curves is not None,
    'twin_fingerprints': twins,
    'claims': claims,
    'verdicts': counts,
    'probe_twin_fingerprints': probe_twins,
    'probe_claims': probe_rows,
    'beyond_twin_fingerprints': beyond_twins,
    'beyond_claims': beyond_rows,
    'versions': writers.versions(),
  }
  writers.write_json(os.path.join(report_dir, 'report.json'), data)
  run_files.write_text_atomically(
    os.path.join(report_dir, 'README.md'), _readme(report_command)
  )
  log(f'report in {report_dir}: {counts}')
  return data


def _probe_block(rows: Sequence[dict[str, Any]], twins: Sequence[str]) -> str:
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


def _beyond_block(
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


def _readme(report_command: str) -> str:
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
