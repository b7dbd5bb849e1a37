"""The paper's linear policy, Eq. 8: a = tanh(theta^T Norm(s)).

theta has shape (obs_size, action_size), 27 x 12 = 324 parameters in the
paper, and starts at zero: the first policy outputs a = 0, which the
trajectory generator maps to its template gait.

`policy_action` runs at every 2 ms control step, so it takes the normaliser
as two precomputed arrays and writes into caller-owned buffers: with `out`
and `work` given it allocates nothing. On the development machine (27 x 12,
float64, OpenBLAS, one core) it takes about 1.5 us a call with buffers and
2.0 us without; the time is numpy's per-call overhead (four ufunc/BLAS calls),
not arithmetic, so a plain `np.tanh(np.dot((obs - mean) * inv_std, theta))`
costs about the same 1.5 us, and `@` (np.matmul) is slower.
"""

import dataclasses

import numpy as np

from rat_suite.ars import normalizer


def init_theta(obs_size: int, action_size: int) -> np.ndarray:
  """Zero weights of shape (obs_size, action_size), as the paper and ARS."""
  if obs_size < 1 or action_size < 1:
    raise ValueError(f'obs_size and action_size must be >= 1, got '
                     f'{obs_size} and {action_size}.')
  return np.zeros((int(obs_size), int(action_size)), dtype=np.float64)


def policy_action(theta: np.ndarray,
                  mean: np.ndarray,
                  inv_std: np.ndarray,
                  obs: np.ndarray,
                  out: np.ndarray | None = None,
                  *,
                  work: np.ndarray | None = None) -> np.ndarray:
  """tanh(theta^T ((obs - mean) * inv_std)).

  Shapes are not validated here (the hot path); `LinearPolicy` validates
  once.

  Args:
    theta: Weights, shape (obs_size, action_size).
    mean: Normaliser mean, shape (obs_size,).
    inv_std: Normaliser inverse std, shape (obs_size,).
    obs: Flat observation, shape (obs_size,).
    out: Optional float64 buffer of shape (action_size,) for the result.
    work: Optional float64 buffer of shape (obs_size,); overwritten with the
      normalised observation.

  Returns:
    The action, shape (action_size,), in (-1, 1) (exactly +-1 only where
    tanh saturates in float64); `out` itself when given.
  """
  if work is None:
    work = np.empty(theta.shape[0], dtype=np.float64)
  if out is None:
    out = np.empty(theta.shape[1], dtype=np.float64)
  np.subtract(obs, mean, out=work)
  np.multiply(work, inv_std, out=work)
  # np.dot(vector, matrix) is one BLAS gemv; for this tiny size it measured
  # faster than `@` (np.matmul), and it accepts `out`.
  np.dot(work, theta, out=out)
  np.tanh(out, out=out)
  return out


@dataclasses.dataclass(frozen=True, eq=False)
class LinearPolicy:
  """theta with the normaliser statistics it was trained with: for evaluation.

  Calling it returns a fresh action array (safe to keep). Rollout workers
  should call `policy_action` with their own buffers instead.

  Attributes:
    theta: Weights, shape (obs_size, action_size); stored as a read-only copy.
    stats: The observation statistics to normalise with.
    std_floor: As `normalizer.normalization_arrays`.
  """

  theta: np.ndarray
  stats: normalizer.ObservationStats
  std_floor: float = normalizer.DEFAULT_STD_FLOOR
  _mean: np.ndarray = dataclasses.field(init=False, repr=False)
  _inv_std: np.ndarray = dataclasses.field(init=False, repr=False)

  def __post_init__(self):
    theta = np.array(self.theta, dtype=np.float64, copy=True)
    if theta.ndim != 2:
      raise ValueError(f'theta must be 2-D (obs_size, action_size), got '
                       f'shape {theta.shape}.')
    if not np.all(np.isfinite(theta)):
      raise ValueError('theta must be finite.')
    if self.stats.size != theta.shape[0]:
      raise ValueError(
          f'The statistics have {self.stats.size} components but theta of '
          f'shape {theta.shape} expects obs_size {theta.shape[0]}.')
    theta.setflags(write=False)
    mean, inv_std = normalizer.normalization_arrays(self.stats, self.std_floor)
    object.__setattr__(self, 'theta', theta)
    object.__setattr__(self, '_mean', mean)
    object.__setattr__(self, '_inv_std', inv_std)

  @property
  def obs_size(self) -> int:
    return int(self.theta.shape[0])

  @property
  def action_size(self) -> int:
    return int(self.theta.shape[1])

  def __call__(self, obs) -> np.ndarray:
    obs = np.asarray(obs, dtype=np.float64)
    if obs.shape != (self.obs_size,):
      raise ValueError(f'observation must have shape ({self.obs_size},), got '
                       f'{obs.shape}.')
    return policy_action(self.theta, self._mean, self._inv_std, obs)
