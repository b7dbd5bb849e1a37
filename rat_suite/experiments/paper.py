"""The paper's experiments, one function each, and the one table of them.

Each experiment (`EXPERIMENTS`) names the trained methods and tasks whose
runs it needs; `run_experiment` trains them (`runs.ensure_runs`: finished
ones are skipped, unfinished ones resumed), hands them to the experiment's
function, which measures them on the protocol's test episodes, and writes
`<results_dir>/<name>/<name>.json` (everything, with the protocol and the
command), `<name>.csv` (the table's rows) and `<name>.png` (its figure); the
policies it used are copied to `<results_dir>/policies/<method>/<task>/
seed_<n>/`. The paper's own numbers are in `paper_numbers`, the pooling over
seeds in `statistics`, the files' formats in `writers`.

  fig5    training curves on the four scenes: ours, Rahme et al., ARS-end,
          ARS-pos (+ any method added to FIG5_METHODS); the pure Bezier
          gait's test advance dashed.
  table4  ours trained on each scene, tested on each scene: final advance,
          or "fall down" / "deviation" (`metrics` defines them).
  table5  ours and Rahme et al. trained on 'random', tested on every scene:
          maximum advance and maximum obstacle clearance.
  table6  ours and Rahme et al. trained on flat and on 'random', tested on
          flat: maximum lateral offset and accelerometer std.
  fig6    a montage on planks: pure Bezier, ours, Rahme et al. (trained on
          'random'), one row each.
  fig7    the front-left foot's measured path on planks for the same three.
  ppo     PPO-end and PPO-pos (Stable-Baselines3) against ours on flat and
          'random', at the ARS runs' number of environment steps: curves by
          environment steps, test advance, cost.
  ablation
          the readings that differ between ours and Rahme et al.'s
          generator, one factor at a time (`ablation.VARIANTS`), trained on
          'random': test advance on 'random' and the four scenes, falls, gait.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import json
import os
import time
from typing import Any

import numpy as np

from rat_suite.common import seeding
from rat_suite.common import stops
from rat_suite.experiments import ablation as ablation_lib
from rat_suite.experiments import figures
from rat_suite.experiments import measure
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import paper_numbers
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables
from rat_suite.experiments import writers

SCENES = protocol_lib.SCENES
RANDOM = protocol_lib.RANDOM

FIG5_METHODS = ('ours', 'rahme', 'ars_end', 'ars_pos')
"""Trained methods of Fig. 5; add a new learner's name here (e.g. PPO)."""
TABLE4_METHOD = 'ours'
COMPARED = ('ours', 'rahme')
"""Tables V, VI and Figs. 6, 7 compare these two (with the pure Bezier gait
in the figures)."""
BASELINE = 'pure_bezier'
TABLE5_SCENES = (RANDOM,) + SCENES
CLEARANCE_SCENES = ('planks', 'hills', 'logs')
TABLE6_TRAINED_ON = ('flat', RANDOM)
MONTAGE_SCENE = 'planks'
PPO_METHODS = ('ours', 'ppo_end', 'ppo_pos')
"""The PPO comparison: PPO on the paper's two PPO interfaces against ours."""
PPO_TASKS = ('flat', RANDOM)

Runs = Sequence[runs_lib.RunSpec]


@dataclasses.dataclass
class Context:
  """Where an experiment runs and writes, and how.

  Attributes:
    protocol: Epochs, seeds and episodes.
    root: The protocol's folder of the work directory (runs, caches).
    results_dir: Where the results go (e.g. results/short).
    execution: The rollout backend of training.
    log: Receives progress lines.
    camera: The view of Fig. 6.
    montage_frames: Pictures per row of Fig. 6.
    cache_root: Where the test measurements are cached
      (`<cache_root>/runs/<method>/<task>/seed_<n>/test/<scene>.json`, and
      `<cache_root>/fixed/<method>/`); None: beside the runs in `root`. A
      report on runs that another process owns (the campaign's) caches
      elsewhere, so that it never writes into their folders.
  """

  protocol: protocol_lib.Protocol
  root: str
  results_dir: str
  execution: methods_lib.Execution = methods_lib.Execution()
  log: Callable[[str], None] = print
  camera: measure.Camera = measure.Camera()
  montage_frames: int = 6
  cache_root: str | None = None

  def command(self, experiment: str) -> str:
    """The command that reproduces `experiment` into these runs."""
    return reproduce_command(experiment, self.protocol.name, self.workdir)

  @property
  def workdir(self) -> str:
    """The --workdir that holds `root` (`<workdir>/<protocol>`)."""
    return os.path.dirname(os.path.normpath(self.root)) or '.'

  @property
  def episode_steps(self) -> int:
    return self.protocol.steps_per_episode


# --------------------------------------------------------------- helpers --
def reproduce_command(experiment: str, protocol: str, workdir: str) -> str:
  """The command line that reproduces `experiment` under `protocol` with
  its runs in `workdir` (the one rule for every place that prints it)."""
  return (
    f'python -m rat_suite.scripts.reproduce --experiment={experiment} '
    f'--protocol={protocol} --workdir={_shown_path(workdir)}'
  )


def _shown_path(path: str) -> str:
  """`path` relative to the working folder when it lies inside it (so that
  a committed command runs from a clone), else as given."""
  relative = os.path.relpath(os.path.abspath(path))
  return path if relative.startswith('..') else relative


def _dir(ctx: Context, spec: runs_lib.RunSpec) -> str:
  return runs_lib.run_dir(ctx.root, spec)


def _trainer(spec: runs_lib.RunSpec) -> methods_lib.Trainer:
  return methods_lib.trainer_of(spec.method)


def _policy(ctx: Context, method: str, spec: runs_lib.RunSpec | None):
  """(policy, policy id, cache folder) of a run, or of a fixed method."""
  cache_root = ctx.cache_root or ctx.root
  if spec is None:
    fixed = methods_lib.get(method)
    return (
      fixed.fixed(),
      f'fixed:{method}',
      os.path.join(cache_root, 'fixed', method),
    )
  run = _dir(ctx, spec)
  trainer = _trainer(spec)
  policy_id = json.dumps(trainer.summary(run), sort_keys=True)
  return trainer.policy(run), policy_id, runs_lib.run_dir(cache_root, spec)


def measured(
  ctx: Context, method: str, spec: runs_lib.RunSpec | None, task: str
) -> list[dict[str, Any]]:
  """The protocol's test episodes of a run (or fixed method) on `task`."""
  policy, policy_id, folder = _policy(ctx, method, spec)
  return measure.measure_test_episodes(
    policy, policy_id, task, ctx.protocol, os.path.join(folder, 'test')
  )


def traced(
  ctx: Context, method: str, spec: runs_lib.RunSpec | None, task: str
) -> list[dict[str, Any]]:
  policy, policy_id, folder = _policy(ctx, method, spec)
  return measure.trace_test_episodes(
    policy, policy_id, task, ctx.protocol, os.path.join(folder, 'traces')
  )


def _chosen_run(ctx: Context, method: str, task: str) -> runs_lib.RunSpec:
  """The seed of `method` on `task` with the best validation advance: chosen
  without looking at a test episode."""

  def score(seed):
    summary = _trainer(runs_lib.RunSpec(method, task, seed)).summary(
      _dir(ctx, runs_lib.RunSpec(method, task, seed))
    )
    value = summary.get('best_validation_advance')
    return -np.inf if value is None else value

  best = max(ctx.protocol.seeds, key=score)
  return runs_lib.RunSpec(method, task, best)


def training_curve(
  ctx: Context, seeds: Sequence[runs_lib.RunSpec]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
  """Max advance per epoch of runs of one method and task, mean and std
  over their seeds, up to the shortest run: the curve and its CSV rows."""
  method, task = seeds[0].method, seeds[0].task
  progress = [_trainer(s).progress(_dir(ctx, s)) for s in seeds]
  length = min(len(p['max_advance']) for p in progress)
  mean, std = statistics.over_seeds(
    [p['max_advance'][:length] for p in progress]
  )
  curve = {
    'method': method,
    'task': task,
    'epochs': list(range(1, length + 1)),
    'mean': mean.tolist(),
    'std': std.tolist(),
    'seeds': len(seeds),
  }
  rows = [
    {
      'method': method,
      'task': task,
      'epoch': e + 1,
      'max_advance_mean': mean[e],
      'max_advance_std': std[e],
      'seeds': len(seeds),
    }
    for e in range(length)
  ]
  return curve, rows


# ----------------------------------------------------------- experiments --
def fig5(ctx: Context, specs: Runs) -> dict[str, Any]:
  """Training curves per scene and method (max advance per epoch).

  A (method, scene) without runs in `specs` is left out (a report on part
  of the runs: `campaign_report`); the curve of one with fewer seeds is the
  mean over those it has, and says how many.
  """
  curves, rows, end_points = [], [], []
  baselines = {}
  for task in SCENES:
    baseline = statistics.outcome(
      [measured(ctx, BASELINE, None, task)], 'advance_distance'
    )
    baselines[task] = baseline
    for method in FIG5_METHODS:
      seeds = [s for s in specs if s.method == method and s.task == task]
      if not seeds:
        continue
      curve, curve_rows = training_curve(ctx, seeds)
      curves.append(curve)
      rows += curve_rows
      length = len(curve['epochs'])
      tests = statistics.outcome(
        [measured(ctx, method, s, task) for s in seeds], 'advance_distance'
      )
      end_points.append(
        {
          'method': method,
          'task': task,
          'epochs': length,
          'final_max_advance_mean': float(curve['mean'][-1]),
          'final_max_advance_std': float(curve['std'][-1]),
          'test_advance': tests,
          'seeds': len(seeds),
        }
      )
  return {
    'curves': curves,
    'rows': rows,
    'end_points': end_points,
    'baseline': {'method': BASELINE, 'by_task': baselines},
    'figure': lambda path: figures.training_curves(
      curves,
      {t: b['mean'] for t, b in baselines.items()},
      path,
      labels=methods_lib.labels(),
      colors=methods_lib.colors(),
    ),
  }


def table4(ctx: Context, specs: Runs) -> dict[str, Any]:
  """Ours trained on each scene, tested on each scene."""
  rows = []
  for trained in SCENES:
    seeds = [s for s in specs if s.task == trained]
    for tested in SCENES:
      cell = statistics.outcome(
        [measured(ctx, TABLE4_METHOD, s, tested) for s in seeds],
        'advance_distance',
      )
      rows.append(
        {
          'trained_on': trained,
          'tested_on': tested,
          **cell,
          'paper': paper_numbers.TABLE4[trained][tested],
        }
      )
  return {
    'rows': rows,
    'figure': lambda path: figures.transfer_grid(rows, SCENES, path),
  }


def table5(ctx: Context, specs: Runs) -> dict[str, Any]:
  """Ours and Rahme et al. trained on 'random', tested on every scene."""
  rows = []
  for tested in TABLE5_SCENES:
    for method in COMPARED:
      seeds = [s for s in specs if s.method == method]
      advance = statistics.outcome(
        [measured(ctx, method, s, tested) for s in seeds], 'max_advance'
      )
      clearance = None
      if tested in CLEARANCE_SCENES:
        clearance = statistics.outcome(
          [traced(ctx, method, s, tested) for s in seeds],
          'max_obstacle_clearance',
        )
      paper_advance, paper_clearance = paper_numbers.TABLE5[tested][method]
      rows.append(
        {
          'tested_on': tested,
          'method': method,
          'max_advance': advance,
          'max_obstacle_clearance': clearance,
          'paper_max_advance': paper_advance,
          'paper_max_clearance': paper_clearance,
        }
      )
  return {
    'rows': rows,
    'figure': lambda path: figures.obstacle_bars(
      rows,
      TABLE5_SCENES,
      COMPARED,
      path,
      labels=methods_lib.labels(),
      colors=methods_lib.colors(),
    ),
  }


def table6(ctx: Context, specs: Runs) -> dict[str, Any]:
  """Stability on flat of ours and Rahme et al., trained on flat / random."""
  rows = []
  for trained in TABLE6_TRAINED_ON:
    for method in COMPARED:
      seeds = [s for s in specs if s.method == method and s.task == trained]
      tests = [measured(ctx, method, s, 'flat') for s in seeds]
      row: dict[str, Any] = {'trained_on': trained, 'method': method}
      for k, measure_name in enumerate(paper_numbers.TABLE6_MEASURES):
        row[measure_name] = statistics.outcome(tests, measure_name)
        row['paper_' + measure_name] = paper_numbers.TABLE6[trained][method][k]
      rows.append(row)
  return {
    'rows': rows,
    'figure': lambda path: figures.stability_bars(
      rows,
      paper_numbers.TABLE6_MEASURES,
      path,
      labels=methods_lib.labels(),
      colors=methods_lib.colors(),
    ),
  }


def _montage_policies(
  ctx: Context,
) -> list[tuple[str, runs_lib.RunSpec | None]]:
  """(method, run spec or None) of Figs. 6 and 7: the pure Bezier gait, then
  each compared method's validation-best run on 'random'."""
  chosen: list[tuple[str, runs_lib.RunSpec | None]] = [(BASELINE, None)]
  chosen += [(m, _chosen_run(ctx, m, RANDOM)) for m in COMPARED]
  return chosen


def fig6(ctx: Context, specs: Runs) -> dict[str, Any]:
  """Montage on planks: one row per method, test episode 0."""
  del specs  # The runs of `_montage_policies`.
  steps = ctx.episode_steps
  frame_steps = [round(s) for s in np.linspace(0, steps, ctx.montage_frames)]
  seed = seeding.test_seed(ctx.protocol.evaluation_seed, 0)
  rows, strips = [], []
  for method, spec in _montage_policies(ctx):
    policy, _, _ = _policy(ctx, method, spec)
    trace = measure.trace_episode(
      measure.protocol_policy(policy, ctx.protocol),
      MONTAGE_SCENE,
      seed,
      frame_steps,
      ctx.camera,
    )
    rows.append(
      {
        'method': method,
        'run': spec.name if spec else None,
        'test_episode': 0,
        'seed': seed,
        'steps': trace.steps,
        'fell': trace.fell,
        'advance_distance': trace.advance_distance,
        'frame_times_s': [s * trace.dt for s in frame_steps],
      }
    )
    strips.append((methods_lib.get(method).label, trace.frames, trace.dt))
  return {
    'rows': rows,
    'figure': lambda path: figures.montage(strips, path),
  }


def fig7(ctx: Context, specs: Runs) -> dict[str, Any]:
  """The front-left foot's measured path on planks, test episode 0."""
  del specs  # The runs of `_montage_policies`.
  seed = seeding.test_seed(ctx.protocol.evaluation_seed, 0)
  rows, paths, summary = [], [], []
  foot = measure.FRONT_LEFT
  for method, spec in _montage_policies(ctx):
    policy, _, _ = _policy(ctx, method, spec)
    trace = measure.trace_episode(
      measure.protocol_policy(policy, ctx.protocol), MONTAGE_SCENE, seed
    )
    clearances = trace.clearances()[:, foot]
    summary.append(
      {
        'method': method,
        'run': spec.name if spec else None,
        'test_episode': 0,
        'seed': seed,
        'steps': trace.steps,
        'fell': trace.fell,
        'advance_distance': trace.advance_distance,
        'front_left_max_clearance': (
          float(np.nanmax(clearances))
          if np.any(np.isfinite(clearances))
          else None
        ),
      }
    )
    # Every 5th step (10 ms): the path's shape at a fifth of the size.
    for t in range(0, trace.steps + 1, 5):
      rows.append(
        {
          'method': method,
          'time_s': t * trace.dt,
          'x': trace.feet[t, foot, 0],
          'z': trace.feet[t, foot, 2],
          'ground': trace.ground[t, foot],
          'touching': bool(trace.touching[t, foot]),
        }
      )
    paths.append(
      (
        methods_lib.get(method).label,
        methods_lib.get(method).color,
        trace.feet[:, foot, 0],
        trace.feet[:, foot, 2],
      )
    )
  profile = _terrain_profile(MONTAGE_SCENE, paths)
  return {
    'rows': rows,
    'summary': summary,
    'figure': lambda path: figures.foot_paths(paths, profile, path),
  }


def ppo(ctx: Context, specs: Runs) -> dict[str, Any]:
  """PPO-end, PPO-pos and ours on flat and 'random', at the protocol's
  budgets (`short`: equal steps; `paper`: the paper's 500 PPO episodes
  against ARS's 500 epochs, 35 times fewer steps).

  Curves: each run's per-update (PPO) or per-epoch (ARS) maximum advance of
  its training episodes (Fig. 5's measure, not a best-so-far: a collapse
  shows), against its cumulative environment steps, averaged over seeds on
  a grid of 50 points up to the method's own budget
  (`statistics.on_step_grid`), so that no curve is drawn past the steps its
  runs took; the figure's step axis is logarithmic where the budgets differ
  tenfold or more. Tests: each run's
  policy (ARS: the validation-best; PPO: the last) on the protocol's test
  episodes of the task it trained on. Cost: each run's training wall time
  and steps per second. A (method, task) without runs in `specs` is left
  out.
  """
  budget = methods_lib.ars_budget_steps(ctx.protocol)
  ppo_budget = methods_lib.ppo_budget_steps(ctx.protocol)
  curves, rows, cells = [], [], []
  for task in PPO_TASKS:
    for method in PPO_METHODS:
      seeds = [s for s in specs if s.method == method and s.task == task]
      if not seeds:
        continue
      method_budget = methods_lib.budget_steps(method, ctx.protocol)
      grid = np.linspace(0, method_budget, 51)[1:]
      seed_curves = []
      for spec in seeds:
        progress = _trainer(spec).progress(_dir(ctx, spec))
        seed_curves.append(
          statistics.on_step_grid(
            progress['total_steps'], progress['max_advance'], grid
          )
        )
      mean, std = statistics.nan_over_seeds(seed_curves)
      curves.append(
        {
          'method': method,
          'task': task,
          'steps': grid.tolist(),
          'mean': mean.tolist(),
          'std': std.tolist(),
        }
      )
      rows += [
        {
          'method': method,
          'task': task,
          'steps': int(grid[k]),
          'max_advance_mean': mean[k],
          'max_advance_std': std[k],
          'seeds': len(seeds),
        }
        for k in range(len(grid))
      ]
      summaries = [_trainer(s).summary(_dir(ctx, s)) for s in seeds]
      steps_done = [
        _total_steps(_trainer(s).progress(_dir(ctx, s))) for s in seeds
      ]
      wall = [f['wall_time_s'] for f in summaries]
      cells.append(
        {
          'method': method,
          'task': task,
          'test_advance': statistics.outcome(
            [measured(ctx, method, s, task) for s in seeds], 'advance_distance'
          ),
          'steps_per_run': float(np.mean(steps_done)),
          'wall_time_s_per_run': float(np.mean(wall)),
          'steps_per_second': float(np.sum(steps_done) / np.sum(wall)),
        }
      )
  return {
    'curves': curves,
    'rows': rows,
    'cells': cells,
    'budget_steps': budget,
    'ppo_budget_steps': ppo_budget,
    'figure': lambda path: figures.training_curves(
      curves,
      {},
      path,
      labels=methods_lib.labels(),
      colors=methods_lib.colors(),
      x_key='steps',
      log_x=max(budget, ppo_budget) >= 10 * min(budget, ppo_budget),
    ),
  }


def ablation(ctx: Context, specs: Runs) -> dict[str, Any]:
  """One table per factor: the baselines and each reading of the factor,
  trained on 'random', tested on 'random' and the four scenes."""

  def row(method: str, factor: str, reading: str) -> dict[str, Any]:
    seeds = [s for s in specs if s.method == method]
    out: dict[str, Any] = {
      'factor': factor,
      'method': method,
      'reading': reading,
      'label': methods_lib.get(method).label,
    }
    for tested in ablation_lib.TESTS:
      out[f'advance_{tested}'] = statistics.outcome(
        [measured(ctx, method, s, tested) for s in seeds], 'advance_distance'
      )
    on_random = [measured(ctx, method, s, RANDOM) for s in seeds]
    for measure_name in ablation_lib.GAIT_MEASURES:
      out[measure_name] = statistics.outcome(on_random, 'gait.' + measure_name)
    out['best_epoch'] = [
      _trainer(s).summary(_dir(ctx, s))['best_epoch'] for s in seeds
    ]
    return out

  rows = []
  for factor in ablation_lib.FACTORS:
    variants = [v for v in ablation_lib.VARIANTS if v.factor == factor]
    bases = sorted(
      {v.base for v in variants} | {'ours', 'rahme'},
      key=ablation_lib.BASELINES.index,
    )
    for base in bases:
      rows.append(
        row(
          base,
          factor,
          ablation_lib.BASE_READINGS[factor]
          if base == 'ours' or any(v.base == base for v in variants)
          else 'as configured (reference)',
        )
      )
    rows += [row(v.method, factor, v.reading) for v in variants]
  return {
    'rows': rows,
    'factors': ablation_lib.FACTORS,
    'figure': lambda path: figures.ablation_bars(rows, path),
  }


def _total_steps(progress: dict[str, np.ndarray]) -> float:
  steps = progress.get('total_steps')
  return float(steps[-1]) if steps is not None and len(steps) else 0.0


def _terrain_profile(task: str, paths) -> tuple[np.ndarray, np.ndarray]:
  """The scene's height along the path at the front-left foot's mean y."""
  import rat_suite  # pylint: disable=g-import-not-at-top

  env = rat_suite.load(task)
  env.reset()
  lo = min(float(x.min()) for _, _, x, _ in paths) - 0.05
  hi = max(float(x.max()) for _, _, x, _ in paths) + 0.05
  xs = np.linspace(lo, hi, 600)
  # The front-left foot walks at y = +0.036 m, well inside the obstacles.
  heights = np.array([env.task.arena.ground_height(x, 0.036) for x in xs])
  env.close()
  return xs, heights


# ----------------------------------------------------------- the table --
@dataclasses.dataclass(frozen=True)
class Experiment:
  """One experiment: what it trains, how it measures, how it prints.

  Attributes:
    name: Its name on the command line and its results folder.
    run: Measures its runs (`runs`, trained by then) and returns the
      results: 'rows' (the CSV), 'figure' (draws the PNG at a path) and
      anything else the JSON keeps.
    methods: The trained methods whose runs it needs, each trained on each
      of `tasks` with every seed of the protocol.
    tasks: Their training tasks.
    table: Its Markdown table from its JSON (`tables`; the results page).
    json_rows: Whether the JSON keeps 'rows' too (Fig. 7's path is in the
      CSV only).
  """

  name: str
  run: Callable[[Context, Runs], dict[str, Any]]
  methods: tuple[str, ...]
  tasks: tuple[str, ...]
  table: Callable[[dict[str, Any]], str]
  json_rows: bool = True

  def runs(self, seeds: Sequence[int]) -> list[runs_lib.RunSpec]:
    """The training runs it needs."""
    return runs_lib.specs_for(self.methods, self.tasks, seeds)


EXPERIMENTS = {
  e.name: e
  for e in (
    Experiment('fig5', fig5, FIG5_METHODS, SCENES, tables.fig5),
    Experiment('table4', table4, (TABLE4_METHOD,), SCENES, tables.table4),
    Experiment('table5', table5, COMPARED, (RANDOM,), tables.table5),
    Experiment('table6', table6, COMPARED, TABLE6_TRAINED_ON, tables.table6),
    Experiment('fig6', fig6, COMPARED, (RANDOM,), tables.fig6),
    Experiment('fig7', fig7, COMPARED, (RANDOM,), tables.fig7, json_rows=False),
    Experiment('ppo', ppo, PPO_METHODS, PPO_TASKS, tables.ppo),
    Experiment(
      'ablation',
      ablation,
      ablation_lib.methods(),
      (ablation_lib.TASK,),
      tables.ablation,
    ),
  )
}
"""Every experiment, by its name on the command line, in the order `all`
runs them."""


def get(name: str) -> Experiment:
  """The named experiment; a ValueError lists the names."""
  if name not in EXPERIMENTS:
    raise ValueError(
      f'Unknown experiment {name!r}; allowed: {", ".join(EXPERIMENTS)}.'
    )
  return EXPERIMENTS[name]


def required_runs(name: str, seeds: Sequence[int]) -> list[runs_lib.RunSpec]:
  """The training runs experiment `name` needs."""
  return get(name).runs(seeds)


# ---------------------------------------------------------------- output --
@dataclasses.dataclass
class _Measured:
  """An experiment measured, its results not yet written."""

  name: str
  specs: list[runs_lib.RunSpec]
  result: dict[str, Any]
  rows: list[dict[str, Any]]
  draw: Callable[[str], object]


def _measure(name: str, ctx: Context) -> _Measured:
  """Trains what experiment `name` lacks and measures it (cached)."""
  experiment = get(name)
  started = time.perf_counter()
  specs = experiment.runs(ctx.protocol.seeds)
  runs_lib.ensure_runs(ctx.root, specs, ctx.protocol, ctx.execution, ctx.log)
  result = experiment.run(ctx, specs)
  draw = result.pop('figure')
  run_facts = [
    dict(run=s.name, **_trainer(s).summary(_dir(ctx, s))) for s in specs
  ]
  result.update(
    experiment=name,
    command=ctx.command(name),
    protocol=ctx.protocol.describe(),
    runs=run_facts,
    training_wall_time_s=float(sum(f['wall_time_s'] for f in run_facts)),
    wall_time_s=time.perf_counter() - started,
    measures='rat_suite/metrics.py; docs/reproduce.md',
    seed_spread=statistics.SEED_SPREAD,
    versions=writers.versions(),
  )
  rows = result['rows'] if experiment.json_rows else result.pop('rows')
  return _Measured(name, specs, result, rows, draw)


def _write(measured: _Measured, ctx: Context) -> None:
  """The policies, figure, CSV and JSON of a measured experiment; callers
  hold a stop off around it (`stops.deferred`)."""
  for spec in measured.specs:
    writers.copy_policy(
      ctx.results_dir, spec, _trainer(spec).policy_files(_dir(ctx, spec))
    )
  folder = os.path.join(ctx.results_dir, measured.name)
  writers.write_result_files(
    folder, measured.name, measured.result, measured.rows, measured.draw
  )
  ctx.log(
    f'{measured.name}: results in {folder} '
    f'({protocol_lib.format_seconds(measured.result["wall_time_s"])}).'
  )


def run_experiment(name: str, ctx: Context) -> dict[str, Any]:
  """Runs experiment `name` and writes its results; returns the JSON data.
  The results are one set: a stop waits for the last file (seconds)."""
  measured = _measure(name, ctx)
  with stops.deferred():
    _write(measured, ctx)
  return measured.result


def run_experiments(names: Sequence[str], ctx: Context) -> None:
  """Runs the experiments `names` in order. With several, every run is
  trained and every experiment measured before any result is written, and
  the writes are one set under a deferred stop: experiments share runs and
  their policies, so writing each as it is done would leave a stopped run
  of several with new policies beside the tables of old ones. A stop or a
  file error notes where it came."""
  if len(names) == 1:
    with stops.noted(f'in experiment {names[0]}'):
      run_experiment(names[0], ctx)
    return
  specs = [
    spec for name in names for spec in required_runs(name, ctx.protocol.seeds)
  ]
  ctx.log(
    f'{len(names)} experiments: training their {len(set(specs))} runs, then '
    'measuring each; no result is written until all are measured.'
  )
  with stops.noted(f'while training the runs of {", ".join(names)}'):
    runs_lib.ensure_runs(ctx.root, specs, ctx.protocol, ctx.execution, ctx.log)
  measured = []
  for name in names:
    with stops.noted(f'in experiment {name}'):
      measured.append(_measure(name, ctx))
  with stops.noted('while writing the results'), stops.deferred():
    for one in measured:
      _write(one, ctx)
