"""The paper's reward (Eq. 7) as a pure function of the forward velocity."""

import dataclasses
from typing import Mapping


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


def reward_terms(forward_velocity: float,
                 config: RewardConfig = RewardConfig()) -> Mapping[str, float]:
  """The named terms of Eq. 7; the reward is their sum.

  Args:
    forward_velocity: v = V_vel . u_dir, the torso's world-frame velocity
      along the goal direction, in m/s.
    config: the reward's weights.

  Returns:
    {'forward_velocity': W_vel * v if v < T_vel else 0,
     'overspeed_penalty': -r_p if v >= T_vel else 0}.
  """
  if forward_velocity < config.velocity_threshold:
    return {'forward_velocity': config.velocity_weight * forward_velocity,
            'overspeed_penalty': 0.0}
  return {'forward_velocity': 0.0,
          'overspeed_penalty': -config.overspeed_penalty}


def thresholded_velocity_reward(forward_velocity: float,
                                config: RewardConfig = RewardConfig()) -> float:
  """Eq. 7: W_vel * v when v < T_vel, else -r_p."""
  if forward_velocity < config.velocity_threshold:
    return config.velocity_weight * forward_velocity
  return -config.overspeed_penalty
