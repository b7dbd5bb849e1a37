"""Eq. 7's reward and its settings as pure functions (no environment)."""

import pytest

from rat_suite.tasks import rewards


@pytest.mark.parametrize(
  'velocity, expected',
  [
    (0.1, 0.4),  # Below T_vel: W_vel * v.
    (-0.2, -0.8),  # Going backward is punished linearly.
    (0.35, -0.1),  # At T_vel: the penalty.
    (0.5, -0.1),  # Above T_vel: the penalty.
  ],
)
def test_reward_formula(velocity, expected):
  assert rewards.thresholded_velocity_reward(velocity) == pytest.approx(
    expected
  )
  terms = rewards.reward_terms(velocity)
  assert sum(terms.values()) == pytest.approx(expected)


def test_reward_with_a_config_of_its_own():
  # W_vel 2, T_vel 1, r_p 0.5: 0.5 m/s earns 2 * 0.5 = 1; 1.2 m/s costs 0.5.
  config = rewards.RewardConfig(
    velocity_weight=2.0, velocity_threshold=1.0, overspeed_penalty=0.5
  )
  assert rewards.thresholded_velocity_reward(0.5, config) == 1.0
  assert rewards.thresholded_velocity_reward(1.2, config) == -0.5
  assert rewards.reward_terms(0.5, config) == {
    'forward_velocity': 1.0,
    'overspeed_penalty': 0.0,
  }
  assert rewards.reward_terms(1.2, config) == {
    'forward_velocity': 0.0,
    'overspeed_penalty': -0.5,
  }


def test_reward_config_validates():
  with pytest.raises(ValueError, match='overspeed_penalty'):
    rewards.RewardConfig(overspeed_penalty=-1)


@pytest.mark.parametrize(
  'field, value, message',
  [
    (
      'overspeed_penalty',
      -1e-9,
      r'overspeed_penalty \(r_p\) must be >= 0, got -1e-09\.',
    ),
    (
      'velocity_threshold',
      0.0,
      r'velocity_threshold \(T_vel\) must be > 0 m/s, got 0\.0\.',
    ),
    ('velocity_threshold', -0.35, r'must be > 0 m/s, got -0\.35\.'),
    (
      'velocity_threshold',
      float('nan'),
      r'velocity_threshold \(T_vel\) must be > 0 m/s, got nan\.',
    ),
    (
      'velocity_weight',
      -1e-9,
      r'velocity_weight \(W_vel\) must be >= 0, got -1e-09\.',
    ),
  ],
)
def test_reward_config_edges_are_refused_with_the_rule(field, value, message):
  with pytest.raises(ValueError, match=message):
    rewards.RewardConfig(**{field: value})


def test_reward_config_edges_that_are_allowed():
  # No penalty and no velocity weight are settings, not errors.
  free = rewards.RewardConfig(overspeed_penalty=0.0, velocity_weight=0.0)
  assert rewards.reward_terms(1.0, free) == {
    'forward_velocity': 0.0,
    'overspeed_penalty': 0.0,
  }
  # Any positive threshold and weight, however small, are settings too.
  small = rewards.RewardConfig(velocity_weight=0.5, velocity_threshold=1e-6)
  assert rewards.reward_terms(1e-7, small)['forward_velocity'] == 5e-8
  # At exactly T_vel the penalty applies (Eq. 7: v < T_vel earns W_vel v).
  config = rewards.RewardConfig()
  assert rewards.eq7_terms(0.35, 4.0, 0.35, 0.1) == (0.0, -0.1)
  assert rewards.eq7_terms(0.25, 4.0, 0.35, 0.1) == (1.0, 0.0)
  assert rewards.reward_terms(-0.5, config)['forward_velocity'] == -2.0
