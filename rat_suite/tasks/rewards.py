"""The paper's reward (Eq. 7) as a pure function of the forward velocity."""

import dataclasses
from typing import Mapping

import numpy as np


@dataclasses.dataclass(frozen=True)
class RewardConfig:
  """Weights of Eq. 7; defaults are the paper's Table III.

  Attributes:
    velocity_weight: W_vel, reward per m/s of forward velocity.
    velocity_threshold: T_vel in m/s; at or above it the reward is -r_p.
    overspeed_penalty: r_p > 0, the penalty for going too fast.
  """
  velocity_weight: float = 4.0
  velocity_threshold: float = 0.35
  overspeed_penalty: float = 0.1

  def __post_init__(self):
    if not self.overspeed_penalty >= 0:
      raise ValueError('overspeed_penalty (r_p) must be >= 0, got '
                       f'{self.overspeed_penalty!r}.')
    if not self.velocity_threshold > 0:
      raise ValueError('velocity_threshold (T_vel) must be > 0 m/s, got '
                       f'{self.velocity_threshold!r}.')
    if not self.velocity_weight >= 0:
      raise ValueError('velocity_weight (W_vel) must be >= 0, got '
                       f'{self.velocity_weight!r}.')


def reward_terms_batch(forward_velocities: np.ndarray,
                       config: RewardConfig = RewardConfig()
                       ) -> dict[str, np.ndarray]:
  """The named terms of Eq. 7 for a batch (B,); the reward is their sum.

  The one reward rule: every path, single or batched, comes here.

  Args:
    forward_velocities: v = V_vel . u_dir, the torso's world-frame velocity
      along the goal direction, in m/s, shape (B,).
    config: the reward's weights.

  Returns:
    {'forward_velocity': W_vel * v where v < T_vel else 0,
     'overspeed_penalty': -r_p where v >= T_vel else 0}, each (B,).
  """
  v = np.asarray(forward_velocities, dtype=np.float64)
  below = v < config.velocity_threshold
  return {'forward_velocity': np.where(below, config.velocity_weight * v, 0.0),
          'overspeed_penalty': np.where(below, 0.0,
                                        -config.overspeed_penalty)}


def thresholded_velocity_rewards(forward_velocities: np.ndarray,
                                 config: RewardConfig = RewardConfig()
                                 ) -> np.ndarray:
  """Eq. 7 for a batch (B,): W_vel * v where v < T_vel, else -r_p."""
  terms = reward_terms_batch(forward_velocities, config)
  # Exactly one term is non-zero, so the sum is that term, bit for bit.
  return terms['forward_velocity'] + terms['overspeed_penalty']


def reward_terms(forward_velocity: float,
                 config: RewardConfig = RewardConfig()) -> Mapping[str, float]:
  """The named terms of Eq. 7 for one velocity (see `reward_terms_batch`)."""
  return {name: float(value[0]) for name, value in
          reward_terms_batch(np.array([forward_velocity]), config).items()}


def thresholded_velocity_reward(forward_velocity: float,
                                config: RewardConfig = RewardConfig()) -> float:
  """Eq. 7 for one velocity: W_vel * v when v < T_vel, else -r_p."""
  return float(thresholded_velocity_rewards(np.array([forward_velocity]),
                                            config)[0])
