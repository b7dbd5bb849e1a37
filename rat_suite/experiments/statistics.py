"""Pooling test episodes and training curves over a method's run seeds.

A table cell is an `outcome`: each seed's mean over its test episodes, then
the mean and std of those over seeds, with the falls and deviations counted
over every episode. Curves are pooled the same way, point by point
(`over_seeds`); PPO's, whose iterations end at different environment steps
in each run, are first read on a common grid of steps (`on_step_grid`).
"""

from collections.abc import Sequence
import math
from typing import Any
import warnings

import numpy as np

from rat_suite.experiments import paper_numbers

FALL = paper_numbers.FALL
DEVIATION = paper_numbers.DEVIATION


def _value(episode: dict[str, Any], key: str):
  if key.startswith('gait.'):
    return (episode.get('gait') or {}).get(key[len('gait.') :])
  if key.startswith('accelerometer_std_'):
    return episode['accelerometer_std']['xyz'.index(key[-1])]
  return episode[key]


SEED_SPREAD = 'sample std'
"""What `seed_std` is, as the results' JSON records it (`seed_spread`) and
their captions name it; results made before it was recorded have the
population std (ddof 0)."""


def seed_std(values: Sequence[float]) -> float | None:
  """The spread over run seeds: the sample std (ddof 1), None below two
  values. Every "± std over seeds" of the tables and curves, and the
  verdicts' standard errors, are this one."""
  if len(values) < 2:
    return None
  return float(np.std(np.asarray(values, float), ddof=1))


def seed_mean(episodes: Sequence[dict[str, Any]], key: str) -> float | None:
  """One run seed's mean of measure `key` over its test episodes; None when
  no episode has it.

  Missing (None) and undefined (NaN, e.g. a cost of transport without any
  advance) values are left out, not averaged in.
  """
  values = [
    v
    for v in (_value(e, key) for e in episodes)
    if v is not None and not (isinstance(v, float) and math.isnan(v))
  ]
  return float(np.mean(values)) if values else None


def outcome(
  per_seed: Sequence[Sequence[dict[str, Any]]], key: str
) -> dict[str, Any]:
  """Pools test episodes over seeds into one table cell.

  Args:
    per_seed: For each run seed, its test episodes' metric dicts.
    key: The measure (a field of `EpisodeMetrics.as_dict`, a trace summary,
      'gait.<field>' or 'accelerometer_std_x/y/z').

  Returns:
    episodes, falls and deviations counted over all episodes; mean (over
    seeds of each seed's mean over its episodes, missing values left out)
    and std over seeds; label: 'fall down' when more than half of the
    episodes fell, else 'deviation' when more than half deviated, else the
    mean (None when no episode has the measure).
  """
  episodes = [e for seed in per_seed for e in seed]
  falls = sum(bool(e.get('fell')) for e in episodes)
  deviations = sum(bool(e.get('deviated')) for e in episodes)
  means = [
    m for m in (seed_mean(seed, key) for seed in per_seed) if m is not None
  ]
  mean = float(np.mean(means)) if means else None
  std: float | None = None
  if means:
    # An infinite mean (a cost of transport with no advance) has no spread.
    finite = all(math.isfinite(m) for m in means)
    std = seed_std(means) if finite else math.nan
  label: str | float | None
  if 2 * falls > len(episodes):
    label = FALL
  elif 2 * deviations > len(episodes):
    label = DEVIATION
  else:
    label = mean
  return {
    'episodes': len(episodes),
    'falls': falls,
    'deviations': deviations,
    'mean': mean,
    'std_over_seeds': std,
    'seeds': len(means),
    'label': label,
  }


def over_seeds(curves) -> tuple[np.ndarray, np.ndarray]:
  """(mean, std) over seeds, point by point, of (seeds, points) curves; the
  std is `seed_std`'s, 0 with one seed (a band of no width)."""
  values = np.asarray(curves, float)
  if len(values) < 2:
    return values.mean(axis=0), np.zeros(values.shape[1:])
  return values.mean(axis=0), values.std(axis=0, ddof=1)


def nan_over_seeds(curves) -> tuple[np.ndarray, np.ndarray]:
  """`over_seeds` leaving out NaN points: NaN where every seed has one; the
  std 0 where one seed has a value."""
  values = np.asarray(curves, float)
  counts = np.sum(~np.isnan(values), axis=0)
  with warnings.catch_warnings():  # The points with fewer than 2 values.
    warnings.simplefilter('ignore', RuntimeWarning)
    mean = np.nanmean(values, axis=0)
    std = np.nanstd(values, axis=0, ddof=1)
  return mean, np.where(counts == 1, 0.0, std)


def on_step_grid(steps, values, grid) -> np.ndarray:
  """A run's per-iteration values read at environment-step grid points.

  Each grid point takes the value of the last iteration that ended at or
  before it; an iteration without a value (NaN: no PPO episode ended in it)
  keeps the one before; NaN before the first value, and NaN after the
  run's last iteration (a run is not drawn past the steps it ran).

  Args:
    steps: (n,) cumulative environment steps at the end of each iteration,
      increasing.
    values: (n,) the iteration's value, NaN where it has none.
    grid: (m,) environment steps to read at.
  """
  steps = np.asarray(steps, dtype=float)
  values = np.asarray(values, dtype=float)
  filled = values.copy()
  for k in range(1, len(filled)):
    if not np.isfinite(filled[k]):
      filled[k] = filled[k - 1]
  grid = np.asarray(grid, dtype=float)
  index = np.searchsorted(steps, grid, side='right')
  out = np.full(len(index), np.nan)
  seen = (index > 0) & (grid <= (steps[-1] if len(steps) else -np.inf))
  out[seen] = filled[index[seen] - 1]
  return out
