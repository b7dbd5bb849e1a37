"""The campaign's results so far: its finished runs measured, nothing trained.

The campaign (`campaign`) trains for many hours across sessions; this module
reads what it has made and writes, for each experiment its cells feed, the
tables, figures and verdicts that the finished runs give:

  fig5    Fig. 5: ours, Rahme et al., ARS-end, ARS-pos, PPO-end and PPO-pos
          on the four scenes (the runs of cells 'compared', 'scenes', 'ppo'
          and 'fig5_*'; PPO by episodes on the axis of ARS's epochs);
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
validation stream by the trainer), measured on the test stream, through
the same pipeline as `reproduce` (`pipeline`: read the runs, measure
their needs, derive, write).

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

import numpy as np

from rat_suite.arenas import random_prisms
from rat_suite.arenas import scenes
from rat_suite.common import run_files
from rat_suite.common import seeding
from rat_suite.common import stops
from rat_suite.experiments import campaign as campaign_lib
from rat_suite.experiments import claims as claims_lib
from rat_suite.experiments import figures
from rat_suite.experiments import measure as measure_lib
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import montage
from rat_suite.experiments import paper
from rat_suite.experiments import pipeline
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import report_text
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import tables
from rat_suite.experiments import verdicts
from rat_suite.experiments import writers

SCENES = protocol_lib.SCENES
RANDOM = protocol_lib.RANDOM
REPORT_NAME = report_text.REPORT_NAME
SUMMARY_NAME = report_text.SUMMARY_NAME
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


def campaign_scores(
  ctx: pipeline.Context,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
) -> scores_lib.Scores:
  """The scores of the campaign's finished runs (in the cells' order), its
  other runs pending; nothing measured yet."""
  finished, pending = split(list(states), states)
  return ctx.read_runs(finished, pending)


# ---------------------------------------------------------- the tables --
@dataclasses.dataclass(frozen=True)
class Table:
  """One experiment of `paper` on the campaign's runs.

  Attributes:
    name: The experiment's name (`paper.EXPERIMENTS`), and its folder here.
    title: Its heading in the report.
  """

  name: str
  title: str
  extra_methods: tuple[str, ...] = ()
  """Methods the report adds beside the experiment's own, on its tasks
  (Fig. 5's PPO, which `reproduce` trains for the 'ppo' experiment)."""

  def specs(self, seeds: Sequence[int]) -> list[runs_lib.RunSpec]:
    """The runs it needs, from the protocol's seeds."""
    own = paper.required_runs(self.name, seeds)
    tasks = paper.get(self.name).tasks
    return own + runs_lib.specs_for(self.extra_methods, tasks, seeds)


TABLES = (
  Table('table5', "Table V: trained on 'random', tested on every scene"),
  Table('table6', 'Table VI: stability on flat'),
  Table(
    'fig5',
    'Fig. 5: ours, Rahme et al., ARS-end, ARS-pos, PPO-end and PPO-pos on '
    'the four scenes',
    extra_methods=paper.FIG5_PPO_METHODS,
  ),
  Table('table4', 'Table IV: ours trained on one scene, tested on each'),
  Table('ppo', 'PPO against ours'),
)
"""The report's tables, in the order of the cells that feed them."""


def table_result(
  ctx: pipeline.Context,
  table: Table,
  scores: scores_lib.Scores,
  command: str,
) -> dict[str, Any] | None:
  """Experiment `table.name` on the finished runs alone (None when none is
  finished), with the runs it pooled and those pending; its figure still
  to draw ('figure')."""
  specs = table.specs(ctx.protocol.seeds)
  own = scores.only(specs)
  if not own.runs:
    return None
  result = pipeline.derive(table.name, own, ctx.measurer())
  result.update(pipeline.result_facts(table.name, command, own))
  result.update(
    runs_finished=[s.name for s in own.runs],
    runs_pending=[p.describe() for p in scores.pending_of(specs)],
  )
  return result


# --------------------------------------------- curves and curriculum --
def curves_result(scores: scores_lib.Scores) -> dict[str, Any] | None:
  """Max advance per epoch of every finished ARS run of the campaign, mean
  and std over its finished seeds, per training task; None when no ARS run
  is finished."""
  curves, rows = paper.training_curves(
    scores, CURVE_METHODS, (RANDOM,) + SCENES
  )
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


def curriculum_result(scores: scores_lib.Scores) -> dict[str, Any] | None:
  """Each finished curriculum run's level per epoch (its progress): the
  obstacle height it trained at and the share of rollouts that passed;
  None when none is finished."""
  methods = [method for method, _ in claims_lib.CURRICULUM_METHODS]
  finished = [s for s in scores.specs() if s.method in methods]
  if not finished:
    return None
  runs: list[dict[str, Any]] = []
  rows: list[dict[str, Any]] = []
  for spec in finished:
    progress = scores.progress(spec)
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


# ------------------------------------------------ where the climb stops --
CLIMB_SCENE = 'logs'
CLIMB_METHODS = paper.FIG5_METHODS + tuple(
  m for m, _ in claims_lib.CURRICULUM_METHODS
)
"""Trained on logs, each traced there beside the pure Bezier gait: the ARS
methods of Fig. 5 and the curriculum (PPO keeps no validation-best policy
to choose a seed by)."""


def climb_sources(scores: scores_lib.Scores) -> list[scores_lib.Source]:
  """The pure Bezier gait, then each of `CLIMB_METHODS` with a finished run
  on logs: its validation-best run (`montage.chosen_run`: no test episode
  looks)."""
  return [montage.BASELINE_POLICY] + [
    montage.chosen_run(scores, method, CLIMB_SCENE)
    for method in CLIMB_METHODS
    if scores.specs(method, CLIMB_SCENE)
  ]


def stall_facts(
  trace: measure_lib.EpisodeTrace,
  episode: dict[str, Any],
  bump_ends: np.ndarray,
) -> dict[str, float | int | bool]:
  """Where one traced episode on logs got to: how far the torso went and
  rose, how far both front feet and both hind feet reached (the lower of
  the pair's farthest x, a foot's lowest point), and so how many of the
  logs (their bumps ending at `bump_ends`, x in metres) each pair got past;
  whether it deviated and how far its torso went to the side, from the
  same episode's test metrics (the task's own goal direction).

  Args:
    trace: The episode (its torso (T + 1, 3) and feet (T + 1, 4, 3), in
      the order FL, FR, RL, RR).
    episode: The same episode's test metrics (`metrics.EpisodeMetrics`
      as a dict).
    bump_ends: x where each log's bump meets the floor again.

  Raises:
    ValueError: If `episode` is not the traced one (its advance or its
      steps differ).
  """
  if episode['steps'] != trace.steps or not math.isclose(
    episode['advance_distance'], trace.advance_distance, abs_tol=1e-9
  ):
    raise ValueError(
      f'the test episode ({episode["steps"]} steps, advance '
      f'{episode["advance_distance"]:.6f} m) is not the traced one '
      f'({trace.steps} steps, advance {trace.advance_distance:.6f} m)'
    )
  reach = trace.feet[:, :, 0].max(axis=0)
  front, hind = float(min(reach[:2])), float(min(reach[2:]))
  return {
    'steps': int(trace.steps),
    'fell': bool(trace.fell),
    # The logs are 1 m long across the path: a rat that deviated may have
    # walked round them, its feet past them in x without climbing.
    'deviated': bool(episode['deviated']),
    'torso_max_side_m': float(episode['max_lateral_offset']),
    'advance_distance': float(trace.advance_distance),
    'torso_end_x': float(trace.torso[-1, 0]),
    'torso_rise_cm': float(100 * (trace.torso[:, 2].max() - trace.torso[0, 2])),
    'front_feet_reach_x': front,
    'hind_feet_reach_x': hind,
    'front_feet_past_logs': int(np.sum(bump_ends < front)),
    'hind_feet_past_logs': int(np.sum(bump_ends < hind)),
  }


def crossings(
  per_seed: Sequence[scores_lib.Episodes],
) -> dict[str, int]:
  """Of every test episode of a method on logs (each seed's list), how
  many crossed on course (`claims.on_course`) the first 3 cm log and all
  four (their max advance at least `claims.logs_cleared_m()`,
  `all_logs_cleared_m()`)."""
  episodes = [e for seed in per_seed for e in seed]

  def count(measure: str) -> int:
    return sum(claims_lib.crossed(e, measure) for e in episodes)

  return {
    'test_episodes': len(episodes),
    'crossed_first_on_course': count(claims_lib.PAST_FIRST_3CM_LOG),
    'crossed_all_on_course': count(claims_lib.PAST_ALL_3CM_LOGS),
  }


def climb_result(
  scores: scores_lib.Scores, measurer: scores_lib.Measurer
) -> dict[str, Any] | None:
  """Test episode 0 on logs of the pure Bezier gait and each of
  `CLIMB_METHODS` with runs there (`climb_sources`), traced, and how many
  of each method's test episodes crossed (`crossings`): where each stops and its
  torso and left feet seen from the side; None when no run trained on logs
  is finished."""
  sources = climb_sources(scores)
  if len(sources) == 1:
    return None
  # Each traced policy's test episode 0, and every test episode of its
  # method (all its seeds) for the crossings.
  every_seed = {
    s.method: [s]
    if isinstance(s, scores_lib.Fixed)
    else scores.specs(s.method, CLIMB_SCENE)
    for s in sources
  }
  needs = [
    scores_lib.Need(s, CLIMB_SCENE, scores_lib.EPISODE_TRACE) for s in sources
  ] + scores_lib.test_needs(
    [s for seeds in every_seed.values() for s in seeds], [CLIMB_SCENE]
  )
  scores_lib.measure(scores, needs, measurer)
  logs = scenes.Logs()
  tall = logs.proud_heights == logs.proud_heights.max()
  rows, panels = [], []
  for source in sources:
    trace = scores.get(source, CLIMB_SCENE, scores_lib.EPISODE_TRACE)
    label = methods_lib.get(source.method).label
    run = None if isinstance(source, scores_lib.Fixed) else source.name
    # The trace is test episode 0 (`EPISODE_TRACE`): its metrics say
    # whether it deviated, as every test episode's do.
    test_episode = scores.episodes([source], CLIMB_SCENE)[0][0]
    rows.append(
      {'method': source.method, 'run': run}
      | stall_facts(trace, test_episode, logs.bump_ends[tall])
      | crossings(scores.episodes(every_seed[source.method], CLIMB_SCENE))
    )
    feet = trace.feet
    went_aside = ', deviated' if rows[-1]['deviated'] else ''
    panels.append(
      (
        f'{label} ({run or "fixed"}{went_aside})',
        [
          ('torso centre', 'k', trace.torso[:, 0], trace.torso[:, 2]),
          ('front-left foot', 'C0', feet[:, 0, 0], feet[:, 0, 2]),
          ('rear-left foot', 'C3', feet[:, 2, 0], feet[:, 2, 2]),
        ],
      )
    )
  lines = [line for _, group in panels for line in group]
  profile = montage.terrain_profile(CLIMB_SCENE, lines)
  return {
    'test_episode': 0,
    'seed': seeding.test_seed(scores.protocol.evaluation_seed, 0),
    # Each bump spans its axis plus and minus half the chord.
    'tall_log_bumps_m': [
      [float(2 * axis - end), float(end)]
      for axis, end in zip(logs.log_positions[tall], logs.bump_ends[tall])
    ],
    'rows': rows,
    'figure': lambda path: figures.side_paths(
      panels,
      profile,
      path,
      'logs, test episode 0: the torso and the left feet',
    ),
  }


# ---------------------------------------------------------- the report --
def twin_fingerprints(
  scores: scores_lib.Scores, specs: Sequence[runs_lib.RunSpec]
) -> list[str]:
  """The distinct twin fingerprints of the finished runs among `specs`:
  one, or the report pools runs of different physics."""
  return tables.twins_of(scores.summary(s) for s in scores.only(specs).runs)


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


def judged(
  claims: Sequence[claims_lib.Claim],
  scores: scores_lib.Scores,
  ctx: pipeline.Context,
  rule: verdicts.Rule,
) -> list[dict[str, Any]]:
  """`claims` measured (their needs) and judged."""
  scores_lib.measure(scores, claims_lib.needs(claims, scores), ctx.measurer())
  return claims_lib.claim_rows(claims, scores, rule)


@dataclasses.dataclass
class _Parts:
  """The report's tables, curves and levels derived, not yet written."""

  blocks: list[str]
  """Markdown blocks, in the report's order."""
  made: dict[str, Any]
  """Each table's finished and pending runs (None: not computed)."""
  to_write: list[pipeline.Derived]
  has_curves: bool


def _derive_tables(
  ctx: pipeline.Context,
  scores: scores_lib.Scores,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
  report_command: str,
) -> _Parts:
  """Every table of `TABLES` on the finished runs, the curves and the
  curriculum's levels: their blocks and their files to write."""
  protocol, report_dir, log = ctx.protocol, ctx.results_dir, ctx.log
  blocks = []
  made: dict[str, Any] = {}
  to_write: list[pipeline.Derived] = []
  for table in TABLES:
    finished, pending = split(table.specs(protocol.seeds), states)
    log(
      f'{table.name}: {len(finished)} of {len(finished) + len(pending)} '
      'runs finished.'
    )
    result = table_result(ctx, table, scores, report_command)
    status = report_text.status_line(finished, pending)
    if result is None:
      blocks.append(f'**{table.title}.** {status} Not computed yet.')
      made[table.name] = None
      continue
    folder = os.path.join(report_dir, table.name)
    made[table.name] = {
      'finished': result['runs_finished'],
      'pending': result['runs_pending'],
    }
    blocks.append(
      f'**{table.title}.** {status}\n\n{paper.get(table.name).table(result)}'
      f'\n\nFiles: `{folder}/{table.name}.{{json,csv,png}}`.'
    )
    to_write.append(
      pipeline.derived(
        table.name, scores.only(table.specs(protocol.seeds)), result
      )
    )
  curves = curves_result(scores)
  if curves is not None:
    # The curves' points in the CSV only: the JSON has them as 'curves'.
    to_write.append(pipeline.derived('curves', scores, curves, json_rows=False))
    blocks.insert(
      0,
      report_text.curves_block(
        curves,
        protocol.num_epochs,
        os.path.join(report_dir, 'curves', 'curves.png'),
      ),
    )
  curriculum = curriculum_result(scores)
  if curriculum is not None:
    summary_rows = curriculum['summary']
    to_write.append(
      pipeline.derived('curriculum', scores, curriculum, json_rows=False)
    )
    blocks.append(
      report_text.curriculum_block(
        summary_rows,
        os.path.join(report_dir, 'curriculum', 'curriculum.png'),
      )
    )
  climb = climb_result(scores, ctx.measurer())
  if climb is not None:
    to_write.append(pipeline.derived('climb', scores, climb, json_rows=True))
    blocks.append(
      report_text.climb_block(
        climb['rows'],
        climb['tall_log_bumps_m'],
        os.path.join(report_dir, 'climb', 'climb.png'),
      )
    )
  return _Parts(blocks, made, to_write, curves is not None)


def _summary(
  report_command: str,
  root: str,
  protocol: protocol_lib.Protocol,
  states: dict[runs_lib.RunSpec, runs_lib.RunStatus],
  twins: Sequence[str],
  claims: Sequence[dict[str, Any]],
  rule: verdicts.Rule,
  blocks: Sequence[str],
) -> str:
  """The report's Markdown without its title (docs/results.md's block)."""
  counts = claims_lib.verdict_counts(claims)
  return '\n'.join(
    [
      f'_Provisional: made by `{report_command}` on '
      f'{datetime.datetime.now(datetime.UTC):%Y-%m-%d} '
      f'from the finished runs of `{root}`; {protocol.summary_line()}. '
      'A run counts only when all its epochs are done; every table names '
      'the runs it pools and those pending. Each run is tested with its '
      'validation-best policy on the test episodes; means over seeds '
      "(± sample std over seeds) of each seed's mean over its test episodes._",
      '',
      f'Where the campaign stands ({report_text.twins_text(twins)}):',
      '',
      *report_text.cells_lines(states, protocol.seeds),
      '',
      f'**Comparisons** ({len(claims)}: {counts[verdicts.CONFIRMED]} confirmed, '
      f'{counts[verdicts.REFUTED]} refuted, '
      f'{counts[verdicts.NOT_SEPARABLE]} not separable, '
      f'{counts[verdicts.PENDING]} pending). Rule: {rule.describe()} '
      '(docs/results.md, "Paper-length campaign").',
      '',
      report_text.claims_table(claims),
      '',
      '\n\n'.join(blocks),
    ]
  )


def _write_files(
  report_dir: str,
  parts: _Parts,
  claims: Sequence[dict[str, Any]],
  summary: str,
  data: dict[str, Any],
  report_command: str,
) -> None:
  """Every file of the report, as one set: a stop waits for the last."""
  to_write = parts.to_write
  with stops.deferred():
    os.makedirs(report_dir, exist_ok=True)
    for one in to_write:
      pipeline.write(one, report_dir)
    writers.write_csv(
      os.path.join(report_dir, 'claims.csv'),
      [
        {k: v for k, v in r.items() if k not in ('ours', 'theirs')}
        | {'ours_mean': r['ours']['mean'], 'theirs_mean': r['theirs']['mean']}
        for r in claims
      ],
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
    writers.write_json(os.path.join(report_dir, 'report.json'), data)
    run_files.write_text_atomically(
      os.path.join(report_dir, 'README.md'), report_text.readme(report_command)
    )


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
  ctx = pipeline.Context(
    protocol=protocol,
    root=root,
    results_dir=report_dir,
    log=log,
    cache_root=os.path.join(report_dir, 'cache'),
  )
  specs = campaign_specs(protocol.seeds)
  states = {s: runs_lib.status(root, s, protocol) for s in specs}
  scores = campaign_scores(ctx, states)
  # Everything is measured and derived first, then written as one set.
  parts = _derive_tables(ctx, scores, states, report_command)
  blocks = parts.blocks
  claims = judged(claims_lib.CLAIMS, scores, ctx, rule)
  counts = claims_lib.verdict_counts(claims)
  twins = twin_fingerprints(scores, campaign_specs(protocol.seeds, False))
  probe_rows = judged(claims_lib.PROBE_CLAIMS, scores, ctx, rule)
  probe_twins = twin_fingerprints(
    scores, cell_specs('logs_probe', protocol.seeds)
  )
  blocks.append(report_text.probe_block(probe_rows, probe_twins))
  beyond_rows = judged(claims_lib.BEYOND_CLAIMS, scores, ctx, rule)
  beyond_twins = {
    name: twin_fingerprints(scores, cell_specs(name, protocol.seeds))
    for name in ('curriculum', 'authors_servo')
  }
  blocks.append(report_text.beyond_block(beyond_rows, beyond_twins))
  summary = _summary(
    report_command, root, protocol, states, twins, claims, rule, blocks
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
    'tables': parts.made,
    'curves': parts.has_curves,
    'twin_fingerprints': twins,
    'claims': claims,
    'verdicts': counts,
    'probe_twin_fingerprints': probe_twins,
    'probe_claims': probe_rows,
    'beyond_twin_fingerprints': beyond_twins,
    'beyond_claims': beyond_rows,
    'versions': writers.versions(),
  }
  _write_files(report_dir, parts, claims, summary, data, report_command)
  log(f'report in {report_dir}: {counts}')
  return data
