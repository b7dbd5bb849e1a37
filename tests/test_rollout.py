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


@pytest.mark.parametrize('task, controller, include_phases, extra, scale', [
    ('flat', 'bezier', False, {}, 0.2),
    ('flat', 'joint', True, {}, 0.2),
    ('random', 'bezier', False, dict(control_timestep=0.01), 0.2),
    ('logs', 'rahme', False, {}, 0.2),
    # Large weights throw the rat over: the episode ends in a fall.
    ('flat', 'joint', False, {}, 5.0),
])
def test_matches_composer_environment(task, controller, include_phases, extra,
                                      scale):
  kwargs = dict(controller=controller, include_phases=include_phases,
                episode_steps=150, **extra)
  env = rat_suite.load(task, seed=0, **kwargs)
  engine = rollout.RolloutEngine(rat_suite.load(task, seed=0, **kwargs))
  size = engine.state_size
  rng = np.random.default_rng(0)
  theta = rng.normal(0, scale, (size, engine.action_size))
  stats = normalizer.stats_from_batch(rng.normal(0, 1, (50, size)))
  rewards, states = _composer_episode(env, theta, stats, seed=4, steps=150)
  result = engine.run(theta, stats, seed=4)
  assert result.steps == len(rewards)
  assert result.total_reward == pytest.approx(rewards.sum(), rel=0, abs=1e-9)
  assert result.fell == (env.task.fallen and len(rewards) < 150)
  if scale > 1:
    assert result.fell and result.steps < 150
  expected_stats = normalizer.stats_from_batch(states)
  assert result.observation_stats.count == expected_stats.count
  np.testing.assert_allclose(result.observation_stats.mean,
                             expected_stats.mean, rtol=0, atol=1e-12)
  np.testing.assert_allclose(result.observation_stats.m2, expected_stats.m2,
                             rtol=1e-12, atol=1e-9)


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


def test_diverged_physics_raises_like_composer():
  from dm_control.rl import control  # pylint: disable=g-import-not-at-top
  unstable = dict(controller='joint', episode_steps=50, settle_steps=0,
                  walker_kwargs=dict(servo_gain=1e7, servo_force_limit=1e7))
  engine = rollout.RolloutEngine(rat_suite.load('flat', **unstable))
  with pytest.raises(rollout.PhysicsDivergedError, match='BADQACC'):
    engine.run(np.zeros((23, 8)), normalizer.empty_stats(23), seed=0,
               constant_action=np.ones(8))
  env = rat_suite.load('flat', **unstable)
  with pytest.raises(control.PhysicsError):
    env.reset()
    for _ in range(50):
      env.step(np.ones(8))
