"""The paper's linear policy, Eq. 8: a = tanh(theta^T Norm(s)).

theta has shape (obs_size, action_size), 27 x 12 = 324 parameters in the
paper, and starts at zero: the first policy outputs a = 0, which the
trajectory generator maps to its template gait.

`policy_actions` runs at every 2 ms control step for a whole batch of
rollouts, each with its own theta (ARS perturbs theta per rollout), so its
cost is a few numpy calls per batch step, not per rat; `policy_action` is
the same rule for one observation.
"""

import dataclasses

import numpy as np

from rat_suite.ars import normalizer
from rat_suite.common import fixed_order


def init_theta(obs_size: int, action_size: int) -> np.ndarray:
  """Zero weights of shape (obs_size, action_size), as the paper and ARS."""
  if obs_size < 1 or action_size < 1:
    raise ValueError(
      f'obs_size and action_size must be >= 1, got '
      f'{obs_size} and {action_size}.'
    )
  return np.zeros((int(obs_size), int(action_size)), dtype=np.float64)


def policy_action(
  theta: np.ndarray, mean: np.ndarray, inv_std: np.ndarray, obs: np.ndarray
) -> np.ndarray:
  """tanh(theta^T ((obs - mean) * inv_std)) of one observation (obs_size,)."""
  return policy_actions(theta[None], mean[None], inv_std[None], obs[None])[0]


def policy_actions(
  thetas: np.ndarray,
  means: np.ndarray,
  inv_stds: np.ndarray,
  observations: np.ndarray,
) -> np.ndarray:
  """Eq. 8 for a batch of policies, each on its own observation.

  The one policy rule of training and evaluation. Shapes are not validated
  here (the hot path); `LinearPolicy` validates once.

  Args:
    thetas: Weights, shape (B, obs_size, action_size): in ARS every rollout
      of a batch runs its own perturbation of theta.
    means: Normaliser means, shape (B, obs_size) (or broadcastable).
    inv_stds: Normaliser inverse stds, same shape as `means`.
    observations: Flat observations, shape (B, obs_size).

  Returns:
    Actions (B, action_size) in (-1, 1) (exactly +-1 only where tanh
    saturates in float64). Row i never depends on the other rows, nor on
    the machine: each product is summed in one written order and tanh is
    the C library's (`common.fixed_order`), never BLAS or numpy's SIMD.
  """
  return fixed_order.linear_tanh(thetas, means, inv_stds, observations)


@dataclasses.dataclass(frozen=True, eq=False)
class LinearPolicy:
  """theta with the normaliser statistics it was trained with: for evaluation.

  Calling it returns a fresh action array (safe to keep); rollouts call
  `policy_actions` on a whole batch instead.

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
      raise ValueError(
        f'theta must be 2-D (obs_size, action_size), got shape {theta.shape}.'
      )
    if not np.all(np.isfinite(theta)):
      raise ValueError('theta must be finite.')
    if self.stats.size != theta.shape[0]:
      raise ValueError(
        f'The statistics have {self.stats.size} components but theta of '
        f'shape {theta.shape} expects obs_size {theta.shape[0]}.'
      )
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
      raise ValueError(
        f'observation must have shape ({self.obs_size},), got {obs.shape}.'
      )
    return policy_action(self.theta, self._mean, self._inv_std, obs)
