"""The paper's experiments, each a pure function of the scores, and their table.

Each experiment (`EXPERIMENTS`) names the trained methods and tasks whose
runs it needs, what it measures of them (`Experiment.needs`: a list of
`scores.Need`) and how it derives its results from the `scores.Scores`
(`Experiment.derive`): a dict with 'rows' (its CSV), 'figure' (draws its
PNG at a path) and anything else its JSON keeps. Nothing here reads a run
folder or steps a physics; `pipeline` measures and writes, for `reproduce`
and the campaign report alike. The paper's own numbers are in
`paper_numbers`, the pooling over seeds in `statistics`, the Markdown in
`tables`.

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

A derivation sees only the runs its scores hold: a (method, task) without
runs is left out (a report on part of the runs), and a curve of fewer seeds
is the mean over those it has, and says how many.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
from typing import Any

import numpy as np

from rat_suite.experiments import ablation as ablation_lib
from rat_suite.experiments import figures
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import montage
from rat_suite.experiments import paper_numbers
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables

SCENES = protocol_lib.SCENES
RANDOM = protocol_lib.RANDOM

FIG5_METHODS = ('ours', 'rahme', 'ars_end', 'ars_pos')
"""Trained methods of Fig. 5; add a new learner's name here."""
FIG5_PPO_METHODS = ('ppo_end', 'ppo_pos')
"""PPO in Fig. 5's panels where the scores hold its runs (the campaign's
cells 'ppo' and 'fig5_ppo'), by its episodes on the axis of ARS's epochs:
the paper's 500 PPO episodes beside 500 ARS epochs. `reproduce`'s fig5
trains the ARS methods only (its PPO runs are the 'ppo' experiment's)."""
TABLE4_METHOD = 'ours'
COMPARED = montage.COMPARED
BASELINE = montage.BASELINE
TABLE5_SCENES = (RANDOM,) + SCENES
CLEARANCE_SCENES = ('planks', 'hills', 'logs')
TABLE6_TRAINED_ON = ('flat', RANDOM)
MONTAGE_SCENE = montage.MONTAGE_SCENE
FIG5_GAIT_MEASURES = (
  'dominant_frequency_hz',
  'airborne_fraction',
  'peak_speed_ratio',
  'foot_slip_m',
  'mean_power_w',
  'cost_of_transport',
)
"""How each Fig. 5 method walks (`metrics.GaitRealism`), on the same test
episodes as its end point: the gait cycle, the hop, the servos' strain."""
PPO_METHODS = ('ours', 'ppo_end', 'ppo_pos')
"""The PPO comparison: PPO on the paper's two PPO interfaces against ours."""
PPO_TASKS = ('flat', RANDOM)

Scores = scores_lib.Scores
Need = scores_lib.Need
Fixed = scores_lib.Fixed
BASELINE_POLICY = montage.BASELINE_POLICY


# --------------------------------------------------------------- helpers --
def _on_own_scene(
  scores: Scores, methods: Sequence[str], tasks: Sequence[str]
) -> list[Need]:
  """Each run of `methods` trained on one of `tasks`, tested there."""
  return [
    Need(s, s.task)
    for s in scores.specs()
    if s.method in methods and s.task in tasks
  ]


def training_curve(
  scores: Scores, seeds: Sequence[runs_lib.RunSpec]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
  """Max advance per epoch of runs of one method and task, mean and std
  over their seeds, up to the shortest run: the curve and its CSV rows."""
  method, task = seeds[0].method, seeds[0].task
  progress = [scores.progress(s) for s in seeds]
  length = min(len(p['max_advance']) for p in progress)
  mean, std = statistics.over_seeds(
    [p['max_advance'][:length] for p in progress]
  )
  return _curve(method, task, mean, std, len(seeds))


def _curve(
  method: str, task: str, mean: np.ndarray, std: np.ndarray, seeds: int
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
  """A curve over epochs 1, 2, ... (PPO's: episodes) and its CSV rows."""
  curve = {
    'method': method,
    'task': task,
    'epochs': list(range(1, len(mean) + 1)),
    'mean': mean.tolist(),
    'std': std.tolist(),
    'seeds': seeds,
  }
  rows = [
    {
      'method': method,
      'task': task,
      'epoch': e + 1,
      'max_advance_mean': mean[e],
      'max_advance_std': std[e],
      'seeds': seeds,
    }
    for e in range(len(mean))
  ]
  return curve, rows


def training_curves(
  scores: Scores, methods: Sequence[str], tasks: Sequence[str]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
  """`training_curve` of each (task, method) that has runs, tasks outer:
  the curves and their CSV rows."""
  curves, rows = [], []
  for task in tasks:
    for method in methods:
      seeds = scores.specs(method, task)
      if seeds:
        curve, curve_rows = training_curve(scores, seeds)
        curves.append(curve)
        rows += curve_rows
  return curves, rows


# ----------------------------------------------------------- experiments --
def episode_curve(
  scores: Scores, seeds: Sequence[runs_lib.RunSpec]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
  """`training_curve` of PPO runs by episode: at episode n, the max advance
  of the last update that ended by n episodes' worth of steps
  (`statistics.on_step_grid`), up to the protocol's PPO budget; mean and
  std over seeds where they have a value."""
  method, task = seeds[0].method, seeds[0].task
  per_episode = scores.protocol.steps_per_episode
  episodes = methods_lib.ppo_budget_steps(scores.protocol) // per_episode
  grid = per_episode * np.arange(1, episodes + 1, dtype=float)
  mean, std = statistics.nan_over_seeds(
    [
      statistics.on_step_grid(
        scores.progress(s)['total_steps'],
        scores.progress(s)['max_advance'],
        grid,
      )
      for s in seeds
    ]
  )
  return _curve(method, task, mean, std, len(seeds))


def fig5_needs(scores: Scores) -> list[Need]:
  return scores_lib.test_needs([BASELINE_POLICY], SCENES) + _on_own_scene(
    scores, FIG5_METHODS + FIG5_PPO_METHODS, SCENES
  )


def fig5_gait(
  scores: Scores,
  method: str,
  sources: Sequence[scores_lib.Source],
  task: str,
) -> dict[str, Any]:
  """Each of `FIG5_GAIT_MEASURES` of `sources`' test episodes on `task`
  (`statistics.outcome`: the mean over seeds of each seed's mean)."""
  episodes = scores.episodes(sources, task)
  return {
    'method': method,
    'task': task,
    'seeds': len(sources),
    **{
      measure: statistics.outcome(episodes, 'gait.' + measure)
      for measure in FIG5_GAIT_MEASURES
    },
  }


def fig5(scores: Scores) -> dict[str, Any]:
  """Training curves per scene and method (max advance per epoch; PPO's
  per episode, `episode_curve`), each curve's end point and its runs' test
  advance, the pure Bezier gait's test advance on each scene, and how each
  walks on those test episodes (`fig5_gait`)."""
  curves, rows, end_points, gaits = [], [], [], []
  baselines = {}
  for task in SCENES:
    baselines[task] = scores.outcome(
      [BASELINE_POLICY], task, 'advance_distance'
    )
    gaits.append(fig5_gait(scores, BASELINE, [BASELINE_POLICY], task))
    task_curves, task_rows = training_curves(scores, FIG5_METHODS, (task,))
    for method in FIG5_PPO_METHODS:
      if scores.specs(method, task):
        curve, curve_rows = episode_curve(scores, scores.specs(method, task))
        task_curves.append(curve)
        task_rows += curve_rows
    curves += task_curves
    rows += task_rows
    for curve in task_curves:
      seeds = scores.specs(curve['method'], task)
      end_points.append(
        {
          'method': curve['method'],
          'task': task,
          'epochs': len(curve['epochs']),
          'final_max_advance_mean': float(curve['mean'][-1]),
          'final_max_advance_std': float(curve['std'][-1]),
          'test_advance': scores.outcome(seeds, task, 'advance_distance'),
          'seeds': len(seeds),
        }
      )
      gaits.append(fig5_gait(scores, curve['method'], seeds, task))
  return {
    'curves': curves,
    'rows': rows,
    'end_points': end_points,
    'gait': gaits,
    'baseline': {'method': BASELINE, 'by_task': baselines},
    # Fig. 5 prints no numbers: its end points for ours are Table IV's
    # diagonal (the same runs, the final advance), for no other method.
    'paper_ours_final_advance': {
      task: paper_numbers.TABLE4[task][task] for task in SCENES
    },
    'figure': lambda path: figures.training_curves(
      curves,
      {t: b['mean'] for t, b in baselines.items()},
      path,
      labels=methods_lib.labels(),
      colors=methods_lib.colors(),
      x_label=(
        'epoch (ARS) / episode (PPO)'
        if any(c['method'] in FIG5_PPO_METHODS for c in curves)
        else None
      ),
    ),
  }


def table4_needs(scores: Scores) -> list[Need]:
  return scores_lib.test_needs(scores.specs(TABLE4_METHOD), SCENES)


def table4(scores: Scores) -> dict[str, Any]:
  """Ours trained on each scene, tested on each scene."""
  rows = []
  for trained in SCENES:
    seeds = scores.specs(TABLE4_METHOD, trained)
    for tested in SCENES:
      rows.append(
        {
          'trained_on': trained,
          'tested_on': tested,
          **scores.outcome(seeds, tested, 'advance_distance'),
          'paper': paper_numbers.TABLE4[trained][tested],
        }
      )
  return {
    'rows': rows,
    'figure': lambda path: figures.transfer_grid(rows, SCENES, path),
  }


def table5_needs(scores: Scores) -> list[Need]:
  compared = [s for m in COMPARED for s in scores.specs(m, RANDOM)]
  return scores_lib.test_needs(compared, TABLE5_SCENES) + scores_lib.test_needs(
    compared, CLEARANCE_SCENES, scores_lib.TRACES
  )


def table5(scores: Scores) -> dict[str, Any]:
  """Ours and Rahme et al. trained on 'random', tested on every scene."""
  rows = []
  for tested in TABLE5_SCENES:
    for method in COMPARED:
      seeds = scores.specs(method, RANDOM)
      clearance = None
      if tested in CLEARANCE_SCENES:
        clearance = scores.outcome(
          seeds, tested, 'max_obstacle_clearance', scores_lib.TRACES
        )
      paper_advance, paper_clearance = paper_numbers.TABLE5[tested][method]
      rows.append(
        {
          'tested_on': tested,
          'method': method,
          'max_advance': scores.outcome(seeds, tested, 'max_advance'),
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


def table6_needs(scores: Scores) -> list[Need]:
  return scores_lib.test_needs(
    [s for s in scores.specs() if s.method in COMPARED], ('flat',)
  )


def table6(scores: Scores) -> dict[str, Any]:
  """Stability on flat of ours and Rahme et al., trained on flat / random."""
  rows = []
  for trained in TABLE6_TRAINED_ON:
    for method in COMPARED:
      seeds = scores.specs(method, trained)
      row: dict[str, Any] = {'trained_on': trained, 'method': method}
      for k, measure_name in enumerate(paper_numbers.TABLE6_MEASURES):
        row[measure_name] = scores.outcome(seeds, 'flat', measure_name)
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


def ppo_needs(scores: Scores) -> list[Need]:
  return _on_own_scene(scores, PPO_METHODS, PPO_TASKS)


def ppo(scores: Scores) -> dict[str, Any]:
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
  and steps per second.
  """
  protocol = scores.protocol
  budget = methods_lib.ars_budget_steps(protocol)
  ppo_budget = methods_lib.ppo_budget_steps(protocol)
  curves, rows, cells = [], [], []
  for task in PPO_TASKS:
    for method in PPO_METHODS:
      seeds = scores.specs(method, task)
      if not seeds:
        continue
      method_budget = methods_lib.budget_steps(method, protocol)
      grid = np.linspace(0, method_budget, 51)[1:]
      seed_curves = [
        statistics.on_step_grid(
          scores.progress(s)['total_steps'],
          scores.progress(s)['max_advance'],
          grid,
        )
        for s in seeds
      ]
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
      steps_done = [_total_steps(scores.progress(s)) for s in seeds]
      wall = [scores.summary(s)['wall_time_s'] for s in seeds]
      cells.append(
        {
          'method': method,
          'task': task,
          'test_advance': scores.outcome(seeds, task, 'advance_distance'),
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


def ablation_needs(scores: Scores) -> list[Need]:
  return scores_lib.test_needs(scores.specs(), ablation_lib.TESTS)


def ablation(scores: Scores) -> dict[str, Any]:
  """One table per factor: the baselines and each reading of the factor,
  trained on 'random', tested on 'random' and the four scenes."""

  def row(method: str, factor: str, reading: str) -> dict[str, Any]:
    seeds = scores.specs(method)
    out: dict[str, Any] = {
      'factor': factor,
      'method': method,
      'reading': reading,
      'label': methods_lib.get(method).label,
    }
    for tested in ablation_lib.TESTS:
      out[f'advance_{tested}'] = scores.outcome(
        seeds, tested, 'advance_distance'
      )
    on_random = scores.episodes(seeds, RANDOM)
    for measure_name in ablation_lib.GAIT_MEASURES:
      out[measure_name] = statistics.outcome(on_random, 'gait.' + measure_name)
    out['best_epoch'] = [scores.summary(s)['best_epoch'] for s in seeds]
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


# ----------------------------------------------------------- the table --
@dataclasses.dataclass(frozen=True)
class Experiment:
  """One experiment: what it trains, measures, derives and prints.

  Attributes:
    name: Its name on the command line and its results folder.
    derive: Its results from the scores of its runs (`needs` measured):
      'rows' (the CSV), 'figure' (draws the PNG at a path) and anything
      else the JSON keeps.
    needs: What it measures of the runs its scores hold.
    methods: The trained methods whose runs it needs, each trained on each
      of `tasks` with every seed of the protocol.
    tasks: Their training tasks.
    table: Its Markdown table from its JSON (`tables`; the results page).
    json_rows: Whether the JSON keeps 'rows' too (Fig. 5's curve points and
      Fig. 7's path are in the CSV only: the JSON has the curves as lists).
  """

  name: str
  derive: Callable[[Scores], dict[str, Any]]
  needs: Callable[[Scores], list[Need]]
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
    # Curves: their points in the CSV only (the JSON has them as 'curves').
    Experiment(
      'fig5',
      fig5,
      fig5_needs,
      FIG5_METHODS,
      SCENES,
      tables.fig5,
      json_rows=False,
    ),
    Experiment(
      'table4', table4, table4_needs, (TABLE4_METHOD,), SCENES, tables.table4
    ),
    Experiment(
      'table5', table5, table5_needs, COMPARED, (RANDOM,), tables.table5
    ),
    Experiment(
      'table6', table6, table6_needs, COMPARED, TABLE6_TRAINED_ON, tables.table6
    ),
    Experiment(
      'fig6', montage.fig6, montage.fig6_needs, COMPARED, (RANDOM,), tables.fig6
    ),
    Experiment(
      'fig7',
      montage.fig7,
      montage.fig7_needs,
      COMPARED,
      (RANDOM,),
      tables.fig7,
      json_rows=False,
    ),
    Experiment('ppo', ppo, ppo_needs, PPO_METHODS, PPO_TASKS, tables.ppo),
    Experiment(
      'ablation',
      ablation,
      ablation_needs,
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
