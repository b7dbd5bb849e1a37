"""Running mean and standard deviation of observations (the "V2" of ARS V2).

The statistics are an immutable value, `ObservationStats`, built with pure
functions:

  * each rollout computes the statistics of its own observations with
    `stats_from_batch` (exact two-pass moments of a `(T, n)` batch);
  * the trainer folds the per-rollout statistics into the running ones with
    `merge_stats` (Chan et al.'s parallel update) in a fixed order, for
    example direction 0 "+", direction 0 "-", direction 1 "+", ...

A rollout's statistics depend only on its own observations and the merge
order is fixed, so the merged result is bit-identical however the rollouts
were spread over worker processes.

During an epoch every rollout normalises with the statistics frozen at the
start of the epoch, as ARS does. The per-step work is then only
`(obs - mean) * inverse_std`, with both arrays from `normalization_arrays`,
computed once per rollout.

Degenerate statistics: for a component whose standard deviation cannot be
trusted (fewer than 2 samples, or std below `std_floor`) the normaliser
divides by 1, that is, it only centres the value. With no samples the mean is
0, so the first epoch sees raw observations, as with ARS's initial filter
(mean 0, std 1). Where this differs from the ARS reference code (Mania et al.
2018, `MeanStdFilter`): for one sample ARS uses var = mean**2, and for
std < 1e-7 it uses std = inf, which zeroes that component. Both choices leave
a constant component at 0 after centring; ours passes a component that starts
varying later through at its raw scale instead of silencing it until the
next epoch, and never builds a gain out of a one-sample "variance".

The standard deviation used for normalising is the sample one (ddof = 1), as
in ARS's `RunningStat`. `m2 / count` (`population_variance`) is what `np.var`
returns.
"""

from collections.abc import Iterable
import dataclasses

import numpy as np

DEFAULT_STD_FLOOR = 1e-7
"""ARS treats std < 1e-7 as "no spread"; we keep the same threshold."""


def _frozen_vector(values, name: str) -> np.ndarray:
  """A private read-only float64 copy, so that a frozen dataclass stays so."""
  array = np.array(values, dtype=np.float64, copy=True)
  if array.ndim != 1:
    raise ValueError(f'{name} must be a 1-D array, got shape {array.shape}.')
  array.setflags(write=False)
  return array


@dataclasses.dataclass(frozen=True, eq=False)
class ObservationStats:
  """Sufficient statistics of a set of observation vectors.

  The arrays are private read-only copies: a value can be shared between
  threads, workers and checkpoints without defensive copies.

  Attributes:
    count: Number of observations (a float, so merged counts never overflow).
    mean: Per-component mean, shape (n,); zeros when count is 0.
    m2: Per-component sum of squared deviations from the mean, shape (n,).
  """

  count: float
  mean: np.ndarray
  m2: np.ndarray

  def __post_init__(self):
    count = float(self.count)
    if not np.isfinite(count) or count < 0:
      raise ValueError(f'count must be finite and >= 0, got {self.count!r}.')
    mean = _frozen_vector(self.mean, 'mean')
    m2 = _frozen_vector(self.m2, 'm2')
    if mean.shape != m2.shape:
      raise ValueError(
        f'mean and m2 must have the same shape, got '
        f'{mean.shape} and {m2.shape}.'
      )
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(m2))):
      raise ValueError('mean and m2 must be finite.')
    if np.any(m2 < 0):
      raise ValueError('m2 (a sum of squared deviations) must be >= 0.')
    object.__setattr__(self, 'count', count)
    object.__setattr__(self, 'mean', mean)
    object.__setattr__(self, 'm2', m2)

  @property
  def size(self) -> int:
    """Number of observation components."""
    return int(self.mean.shape[0])

  @property
  def population_variance(self) -> np.ndarray:
    """m2 / count, as `np.var` computes it; zeros when count is 0."""
    if self.count == 0:
      return np.zeros_like(self.m2)
    return self.m2 / self.count

  @property
  def sample_std(self) -> np.ndarray:
    """sqrt(m2 / (count - 1)); ones when count < 2 (no spread measurable)."""
    if self.count < 2:
      return np.ones_like(self.m2)
    return np.sqrt(self.m2 / (self.count - 1.0))


def empty_stats(size: int) -> ObservationStats:
  """Statistics of no observations: count 0, mean 0, m2 0."""
  if isinstance(size, bool) or int(size) != size or size < 0:
    raise ValueError(f'size must be a non-negative integer, got {size!r}.')
  return ObservationStats(0.0, np.zeros(int(size)), np.zeros(int(size)))


def stats_from_batch(observations) -> ObservationStats:
  """Exact statistics of a batch of observations.

  Passes over the batch (the mean, its correction, then the squared
  deviations) rather than a running Welford update: vectorised, and as
  accurate as float64 allows.

  Args:
    observations: Array of shape (T, n); T may be 0.

  Returns:
    The statistics of the T observations.

  Raises:
    ValueError: for a batch that is not 2-D or holds NaN or inf.
  """
  batch = np.ascontiguousarray(observations, dtype=np.float64)
  if batch.ndim != 2:
    raise ValueError(f'observations must have shape (T, n), got {batch.shape}.')
  if not np.all(np.isfinite(batch)):
    raise ValueError(
      'observations must be finite: a NaN or inf would poison '
      'the statistics of the whole run.'
    )
  count = batch.shape[0]
  if count == 0:
    return empty_stats(batch.shape[1])
  # A corrected two-pass mean: a plain sum along axis 0 is sequential, so
  # its rounding grows with T; the mean of the residuals is small and
  # accurate. Accurate means matter because merging is first-order
  # sensitive to their errors.
  rough_mean = batch.mean(axis=0)
  mean = rough_mean + (batch - rough_mean).mean(axis=0)
  deviations = batch - mean
  # Plain ufunc reductions (not einsum or BLAS): their summation order
  # depends only on the shape, so equal batches give bit-equal statistics
  # on any worker.
  m2 = np.square(deviations).sum(axis=0)
  return ObservationStats(float(count), mean, m2)


def merge_stats(a: ObservationStats, b: ObservationStats) -> ObservationStats:
  """Statistics of the union of two sets (Chan, Golub and LeVeque 1979).

  Exact in real arithmetic. In floating point it is not commutative: fold a
  fixed sequence in a fixed order (`merge_all`) where bit-identical results
  matter.

  Args:
    a: Statistics of the first set.
    b: Statistics of the second set, of the same size.

  Returns:
    The statistics of both sets together.
  """
  if a.size != b.size:
    raise ValueError(f'Cannot merge statistics of sizes {a.size} and {b.size}.')
  # Empty operands are returned as they are, so that merging into the empty
  # start value is exactly the identity.
  if b.count == 0:
    return a
  if a.count == 0:
    return b
  count = a.count + b.count
  delta = b.mean - a.mean
  mean = a.mean + delta * (b.count / count)
  m2 = a.m2 + b.m2 + delta * delta * (a.count * b.count / count)
  return ObservationStats(count, mean, m2)


def merge_all(
  start: ObservationStats, batches: Iterable[ObservationStats]
) -> ObservationStats:
  """Left fold of `merge_stats` over `batches`, in the order given."""
  merged = start
  for stats in batches:
    merged = merge_stats(merged, stats)
  return merged


def inverse_std(
  stats: ObservationStats, std_floor: float = DEFAULT_STD_FLOOR
) -> np.ndarray:
  """1 / std per component; 1 where the std is untrustworthy (module doc)."""
  if not std_floor >= 0:
    raise ValueError(f'std_floor must be >= 0, got {std_floor!r}.')
  std = stats.sample_std
  # `std <= 0` also covers std_floor == 0 with an exactly constant component.
  untrusted = (std < std_floor) | (std <= 0.0)
  return 1.0 / np.where(untrusted, 1.0, std)


def normalization_arrays(
  stats: ObservationStats, std_floor: float = DEFAULT_STD_FLOOR
) -> tuple[np.ndarray, np.ndarray]:
  """(mean, inverse_std) for the per-step `(obs - mean) * inverse_std`.

  Compute once per rollout (not per step); both arrays are read-only.

  Args:
    stats: The statistics to normalise with.
    std_floor: Components with a sample std below it are divided by 1.

  Returns:
    The mean and the inverse standard deviation, each of shape (n,).
  """
  inverse = inverse_std(stats, std_floor)
  inverse.setflags(write=False)
  return stats.mean, inverse


def normalize(
  stats: ObservationStats, observation, std_floor: float = DEFAULT_STD_FLOOR
) -> np.ndarray:
  """(observation - mean) / std of one (n,) vector or a (T, n) batch.

  A convenience for evaluation and tests: the rollout loop should precompute
  `normalization_arrays` instead of calling this at every step.
  """
  mean, inverse = normalization_arrays(stats, std_floor)
  observation = np.asarray(observation, dtype=np.float64)
  if observation.shape[-1:] != mean.shape:
    raise ValueError(
      f'observation has shape {observation.shape}, the '
      f'statistics have {stats.size} components.'
    )
  return (observation - mean) * inverse
