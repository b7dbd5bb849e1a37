"""Figs. 6 and 7: the pure Bezier gait, ours and Rahme et al. on planks.

Each picks, per compared method, the run with the best validation advance on
'random' (`chosen_run`: no test episode looks), and traces test episode 0 on
planks: Fig. 6 as a montage of pictures, Fig. 7 as the front-left foot's
measured path over the scene's profile. Pure functions of the scores, like
every experiment of `paper`.
"""

from typing import Any

import numpy as np

from rat_suite.common import seeding
from rat_suite.experiments import figures
from rat_suite.experiments import measure
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import scores as scores_lib

RANDOM = protocol_lib.RANDOM
COMPARED = ('ours', 'rahme')
"""Tables V, VI and Figs. 6, 7 compare these two (with the pure Bezier gait
in the figures): `paper.COMPARED`."""
BASELINE = 'pure_bezier'
"""The untrained gait beside them: `paper.BASELINE`."""
BASELINE_POLICY = scores_lib.Fixed(BASELINE)
MONTAGE_SCENE = 'planks'

Scores = scores_lib.Scores
Need = scores_lib.Need
Fixed = scores_lib.Fixed


def chosen_run(scores: Scores, method: str, task: str) -> runs_lib.RunSpec:
  """The run of `method` on `task` with the best validation advance: chosen
  without looking at a test episode (the first of equals, in seed order)."""

  def score(spec: runs_lib.RunSpec) -> float:
    value = scores.summary(spec).get('best_validation_advance')
    return -np.inf if value is None else value

  return max(scores.specs(method, task), key=score)


def montage_sources(scores: Scores) -> list[scores_lib.Source]:
  """Figs. 6 and 7's policies: the pure Bezier gait, then each compared
  method's validation-best run on 'random'."""
  return [BASELINE_POLICY] + [chosen_run(scores, m, RANDOM) for m in COMPARED]


def _episode_facts(
  source: scores_lib.Source, protocol: protocol_lib.Protocol, trace
) -> dict[str, Any]:
  """What Figs. 6 and 7 say of the traced test episode 0 of `source`."""
  return {
    'method': source.method,
    'run': None if isinstance(source, Fixed) else source.name,
    'test_episode': 0,
    'seed': seeding.test_seed(protocol.evaluation_seed, 0),
    'steps': trace.steps,
    'fell': trace.fell,
    'advance_distance': trace.advance_distance,
  }


def fig6_needs(scores: Scores) -> list[Need]:
  return [
    Need(s, MONTAGE_SCENE, scores_lib.MONTAGE) for s in montage_sources(scores)
  ]


def fig6(scores: Scores) -> dict[str, Any]:
  """Montage on planks: one row per method, test episode 0."""
  rows, strips = [], []
  for source in montage_sources(scores):
    pictures = scores.get(source, MONTAGE_SCENE, scores_lib.MONTAGE)
    trace = pictures.trace
    rows.append(
      _episode_facts(source, scores.protocol, trace)
      | {'frame_times_s': [s * trace.dt for s in pictures.frame_steps]}
    )
    strips.append(
      (methods_lib.get(source.method).label, trace.frames, trace.dt)
    )
  return {
    'rows': rows,
    'figure': lambda path: figures.montage(strips, path),
  }


def fig7_needs(scores: Scores) -> list[Need]:
  return [
    Need(s, MONTAGE_SCENE, scores_lib.EPISODE_TRACE)
    for s in montage_sources(scores)
  ]


def fig7(scores: Scores) -> dict[str, Any]:
  """The front-left foot's measured path on planks, test episode 0."""
  rows, paths, summary = [], [], []
  foot = measure.FRONT_LEFT
  for source in montage_sources(scores):
    method = source.method
    trace = scores.get(source, MONTAGE_SCENE, scores_lib.EPISODE_TRACE)
    clearances = trace.clearances()[:, foot]
    summary.append(
      _episode_facts(source, scores.protocol, trace)
      | {
        'front_left_max_clearance': (
          float(np.nanmax(clearances))
          if np.any(np.isfinite(clearances))
          else None
        )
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
  return {
    'rows': rows,
    'summary': summary,
    'figure': lambda path: figures.foot_paths(
      paths, terrain_profile(MONTAGE_SCENE, paths), path
    ),
  }


def terrain_profile(task: str, paths) -> tuple[np.ndarray, np.ndarray]:
  """The scene's height along the x that `paths` ((label, colour, x, z)
  each) span, at the front-left foot's y (drawn under Figs. 7 and the
  climb's paths: read from the scene, not from a run)."""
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
