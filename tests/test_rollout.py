"""The fast rollout engine reproduces the composer environment exactly."""

import numpy as np
import pytest

import rat_suite
from rat_suite import rollout
from rat_suite.ars import normalizer
from rat_suite.ars import policy


def _composer_episode(env, theta, stats, seed, steps):
  """The same policy run through the standard dm_env interface."""
  mean, inv_std = normalizer.normalization_arrays(stats)
  env.random_state.seed(seed)
  time_step = env.reset()
  rewards, states = [], []
  while not time_step.last() and len(rewards) < steps:
    state = rat_suite.flat_state(time_step.observation)
    states.append(state)
    action = policy.policy_action(theta, mean, inv_std, state)
    time_step = env.step(action)
    rewards.append(time_step.reward)
  return np.array(rewards), np.array(states)


@pytest.mark.parametrize('controller, include_phases', [
    ('bezier', False), ('joint', True)])
def test_matches_composer_environment(controller, include_phases):
  kwargs = dict(controller=controller, include_phases=include_phases,
                episode_steps=150)
  env = rat_suite.load('flat', seed=0, **kwargs)
  engine = rollout.RolloutEngine(rat_suite.load('flat', seed=0, **kwargs))
  size = engine.state_size
  rng = np.random.default_rng(0)
  theta = rng.normal(0, 0.2, (size, engine.action_size))
  stats = normalizer.stats_from_batch(rng.normal(0, 1, (50, size)))
  rewards, states = _composer_episode(env, theta, stats, seed=4, steps=150)
  result = engine.run(theta, stats, seed=4)
  assert result.steps == len(rewards)
  assert result.total_reward == pytest.approx(rewards.sum(), rel=0, abs=1e-9)
  expected_stats = normalizer.stats_from_batch(states)
  np.testing.assert_allclose(result.observation_stats.mean,
                             expected_stats.mean, atol=1e-12)


def test_same_seed_same_result_and_metrics():
  engine = rollout.RolloutEngine(rat_suite.load('flat', episode_steps=200))
  theta = policy.init_theta(27, 12)
  stats = normalizer.empty_stats(27)
  first = engine.run(theta, stats, seed=3)
  second = engine.run(theta, stats, seed=3)
  assert first.total_reward == second.total_reward
  assert first.metrics == second.metrics
  assert first.steps == 200 and not first.fell
  assert first.metrics.max_advance >= first.metrics.advance_distance


def test_stops_at_a_fall():
  """A policy that folds the legs drops the trunk to the ground."""
  engine = rollout.RolloutEngine(
      rat_suite.load('flat', controller='joint', episode_steps=2000))
  theta = policy.init_theta(23, 8)
  stats = normalizer.empty_stats(23)
  # The state's constant-ish quaternion w (index 8 + 1 + 6) is about 1:
  # weights on it push every joint target to the limit.
  theta[15, :] = [3.0, -3.0] * 4
  result = engine.run(theta, stats, seed=0)
  assert result.fell
  assert result.steps < 2000


def test_bad_inputs_are_clear_errors():
  engine = rollout.RolloutEngine(rat_suite.load('flat', episode_steps=10))
  with pytest.raises(ValueError, match=r'theta has shape \(3, 3\).*\(27, 12\)'):
    engine.run(np.zeros((3, 3)), normalizer.empty_stats(27), seed=0)
  with pytest.raises(ValueError, match='27'):
    engine.run(np.zeros((27, 12)), normalizer.empty_stats(5), seed=0)
  with pytest.raises(TypeError):
    rollout.RolloutEngine(object())
