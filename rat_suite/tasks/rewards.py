"""The paper's reward (Eq. 7) as a pure function of the forward velocity."""

from collections.abc import Mapping
import dataclasses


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
      raise ValueError(
        f'overspeed_penalty (r_p) must be >= 0, got {self.overspeed_penalty!r}.'
      )
    if not self.velocity_threshold > 0:
      raise ValueError(
        'velocity_threshold (T_vel) must be > 0 m/s, got '
        f'{self.velocity_threshold!r}.'
      )
    if not self.velocity_weight >= 0:
      raise ValueError(
        f'velocity_weight (W_vel) must be >= 0, got {self.velocity_weight!r}.'
      )


def eq7_terms(
  forward_velocity: float,
  velocity_weight: float,
  velocity_threshold: float,
  overspeed_penalty: float,
) -> tuple[float, float]:
  """Eq. 7's two terms for one velocity: the one rule, plain floats.

  (W_vel * v, 0) when v < T_vel, else (0, -r_p); the reward is their sum
  (exactly one is non-zero, so the sum is that term, bit for bit). Compiled
  as it stands for the per-step batch kernels (`step_rule`).
  """
  if forward_velocity < velocity_threshold:
    return velocity_weight * forward_velocity, 0.0
  return 0.0, -overspeed_penalty


def reward_terms(
  forward_velocity: float, config: RewardConfig = RewardConfig()
) -> Mapping[str, float]:
  """The named terms of Eq. 7 for one velocity."""
  forward, penalty = eq7_terms(
    float(forward_velocity),
    config.velocity_weight,
    config.velocity_threshold,
    config.overspeed_penalty,
  )
  return {'forward_velocity': forward, 'overspeed_penalty': penalty}


def thresholded_velocity_reward(
  forward_velocity: float, config: RewardConfig = RewardConfig()
) -> float:
  """Eq. 7 for one velocity: W_vel * v when v < T_vel, else -r_p."""
  return sum(
    eq7_terms(
      float(forward_velocity),
      config.velocity_weight,
      config.velocity_threshold,
      config.overspeed_penalty,
    )
  )
