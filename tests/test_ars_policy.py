"""Tests of the Eq. 8 linear tanh policy."""

import pickle

import numpy as np
import pytest

from rat_suite.ars import normalizer
from rat_suite.ars import policy

OBS_SIZE, ACTION_SIZE = 27, 12


def _stats(seed: int = 0) -> normalizer.ObservationStats:
  rng = np.random.default_rng(seed)
  return normalizer.stats_from_batch(
    rng.normal(loc=2.0, scale=3.0, size=(200, OBS_SIZE))
  )


def test_init_theta_is_zero_with_the_paper_shape():
  theta = policy.init_theta(OBS_SIZE, ACTION_SIZE)
  assert theta.shape == (27, 12) and theta.dtype == np.float64
  assert not theta.any()
  with pytest.raises(ValueError, match='must be >= 1'):
    policy.init_theta(0, 12)


def test_zero_theta_gives_zero_action_of_the_action_shape():
  theta = policy.init_theta(OBS_SIZE, ACTION_SIZE)
  mean, inv_std = normalizer.normalization_arrays(_stats())
  action = policy.policy_action(theta, mean, inv_std, np.full(OBS_SIZE, 5.0))
  assert action.shape == (ACTION_SIZE,)
  np.testing.assert_array_equal(action, np.zeros(ACTION_SIZE))


def test_action_stays_within_tanh_bounds():
  rng = np.random.default_rng(1)
  mean, inv_std = normalizer.normalization_arrays(_stats())
  for scale in (0.01, 1.0, 1e3):
    theta = scale * rng.normal(size=(OBS_SIZE, ACTION_SIZE))
    obs = rng.normal(loc=2.0, scale=30.0, size=OBS_SIZE)
    action = policy.policy_action(theta, mean, inv_std, obs)
    assert np.all(np.abs(action) <= 1.0)
  # Saturated: tanh(1000) is 1 in float64, tanh(-1000) is -1.
  theta = np.array([[1000.0, -1000.0]])
  np.testing.assert_array_equal(
    policy.policy_action(theta, np.zeros(1), np.ones(1), np.ones(1)),
    [1.0, -1.0],
  )


def test_batched_rows_do_not_depend_on_the_batch():
  # Every rollout of an ARS batch runs its own theta; a rollout's actions, and
  # so its whole trajectory, must not change with its batch mates or size.
  rng = np.random.default_rng(2)
  batch = 33
  thetas = rng.normal(size=(batch, OBS_SIZE, ACTION_SIZE))
  mean, inv_std = normalizer.normalization_arrays(_stats())
  obs = rng.normal(size=(batch, OBS_SIZE))
  actions = policy.policy_actions(thetas, mean[None], inv_std[None], obs)
  for i in range(batch):
    np.testing.assert_array_equal(
      actions[i], policy.policy_action(thetas[i], mean, inv_std, obs[i])
    )
  np.testing.assert_array_equal(
    actions[5:9],
    policy.policy_actions(thetas[5:9], mean[None], inv_std[None], obs[5:9]),
  )


def test_hand_worked_action():
  theta = np.array([[1.0], [-2.0]])
  mean, inv_std = np.array([1.0, 0.0]), np.array([0.5, 2.0])
  # ((3 - 1) * 0.5) * 1 + ((0.25 - 0) * 2) * -2 = 1 - 1 = 0 -> tanh 0.
  assert (
    policy.policy_action(theta, mean, inv_std, np.array([3.0, 0.25]))[0] == 0.0
  )
  # ((2 - 1) * 0.5) * 1 = 0.5 -> tanh(0.5).
  assert policy.policy_action(theta, mean, inv_std, np.array([2.0, 0.0]))[
    0
  ] == pytest.approx(0.46211715726, abs=1e-11)  # tanh(0.5).
  # (0 - 1) * 0.5 * 1 + (1 - 0) * 2 * -2 = -0.5 - 4 = -4.5, tanh(-4.5) =
  # -0.99975321. A mean added instead of subtracted would give 0.5 - 4 =
  # -3.5; dividing by inv_std instead of multiplying, -2 - 1 = -3.
  assert policy.policy_action(theta, mean, inv_std, np.array([0.0, 1.0]))[
    0
  ] == pytest.approx(-0.99975321, abs=1e-8)


def test_hand_worked_action_of_two_outputs():
  # theta (obs 2, actions 2) = [[1, 0.5], [-1, 2]]: action_j =
  # sum_i theta[i, j] * norm_i. norm = (1, 0.5):
  #   a0 = 1 * 1 + 0.5 * -1 = 0.5 -> tanh 0.46211716,
  #   a1 = 1 * 0.5 + 0.5 * 2 = 1.5 -> tanh 0.90514825;
  # theta used untransposed would give (1.25, 0) instead.
  theta = np.array([[1.0, 0.5], [-1.0, 2.0]])
  action = policy.policy_action(
    theta, np.zeros(2), np.ones(2), np.array([1.0, 0.5])
  )
  np.testing.assert_allclose(action, [0.46211716, 0.90514825], atol=1e-8)


def test_linear_policy_hand_worked():
  # Statistics of (-1, 0), (0, 2), (1, 4): mean (0, 2); m2 (1 + 0 + 1,
  # 4 + 0 + 4) = (2, 8); sample variance (2 / 2, 8 / 2) = (1, 4), std (1, 2).
  stats = normalizer.stats_from_batch(
    np.array([[-1.0, 0.0], [0.0, 2.0], [1.0, 4.0]])
  )
  # obs (1, 3) normalises to ((1 - 0) / 1, (3 - 2) / 2) = (1, 0.5); with
  # theta [[1, 0.5], [-1, 2]] the actions are tanh(0.5), tanh(1.5).
  linear = policy.LinearPolicy(np.array([[1.0, 0.5], [-1.0, 2.0]]), stats)
  np.testing.assert_allclose(
    linear(np.array([1.0, 3.0])), [0.46211716, 0.90514825], atol=1e-8
  )
  # At the mean the state is 0 and so is the action.
  np.testing.assert_array_equal(linear(np.array([0.0, 2.0])), [0.0, 0.0])


def test_linear_policy_call():
  rng = np.random.default_rng(4)
  theta = rng.normal(size=(OBS_SIZE, ACTION_SIZE))
  stats = _stats()
  linear = policy.LinearPolicy(theta, stats)
  obs = rng.normal(size=OBS_SIZE)
  first = linear(obs)
  assert first.shape == (ACTION_SIZE,) and np.all(np.abs(first) < 1.0)
  second = linear(obs)
  assert first is not second  # Fresh arrays: safe to keep.
  assert linear.obs_size == OBS_SIZE and linear.action_size == ACTION_SIZE
  # theta is a private read-only copy.
  theta[0, 0] = 1e6
  np.testing.assert_array_equal(linear(obs), first)
  with pytest.raises(ValueError):
    linear.theta[0, 0] = 0.0


def test_linear_policy_validation():
  stats = _stats()
  with pytest.raises(ValueError, match=r'shape \(27,\)'):
    policy.LinearPolicy(np.zeros((OBS_SIZE, ACTION_SIZE)), stats)(np.zeros(26))
  with pytest.raises(ValueError, match='27 components'):
    policy.LinearPolicy(np.zeros((31, ACTION_SIZE)), stats)
  with pytest.raises(ValueError, match='2-D'):
    policy.LinearPolicy(np.zeros(OBS_SIZE), stats)
  with pytest.raises(ValueError, match='finite'):
    policy.LinearPolicy(np.full((OBS_SIZE, ACTION_SIZE), np.nan), stats)


def test_linear_policy_survives_pickling():
  rng = np.random.default_rng(5)
  linear = policy.LinearPolicy(
    rng.normal(size=(OBS_SIZE, ACTION_SIZE)), _stats()
  )
  copy = pickle.loads(pickle.dumps(linear))
  obs = rng.normal(size=OBS_SIZE)
  np.testing.assert_array_equal(copy(obs), linear(obs))


def test_init_theta_of_one_input_and_one_output():
  np.testing.assert_array_equal(policy.init_theta(1, 1), [[0.0]])
  for sizes in ((0, 1), (1, 0)):
    with pytest.raises(
      ValueError,
      match=r'obs_size and action_size must be >= 1, got '
      f'{sizes[0]} and {sizes[1]}\\.',
    ):
      policy.init_theta(*sizes)


def test_linear_policy_messages_and_settings():
  stats = normalizer.stats_from_batch(np.array([[0.0, 0.0], [1.0, 2.0]]))
  with pytest.raises(
    ValueError,
    match=r'The statistics have 2 components but theta of shape \(3, 1\) '
    r'expects obs_size 3\.',
  ):
    policy.LinearPolicy(np.zeros((3, 1)), stats)
  with pytest.raises(ValueError, match=r'^theta must be finite\.$'):
    policy.LinearPolicy(np.array([[np.inf], [0.0]]), stats)
  # theta given in ints is stored as float64.
  linear = policy.LinearPolicy([[1], [0]], stats)
  assert linear.theta.dtype == np.float64
  # Sample stds sqrt(0.5) and sqrt(2) (means 0.5 and 1); a floor of 1.0 only
  # centres the first: a = tanh(1 * (1.5 - 0.5)) = tanh(1).
  floored = policy.LinearPolicy([[1.0], [0.0]], stats, std_floor=1.0)
  np.testing.assert_allclose(floored(np.array([1.5, 0.0])), [np.tanh(1.0)])
