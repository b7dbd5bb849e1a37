"""rat_suite.common.fixed_order: values, the written order, errors."""

import math

import numpy as np
import pytest

from rat_suite.ars import policy as policy_lib
from rat_suite.common import fixed_order


def test_matmul_of_a_hand_worked_case():
  left = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]])
  right = np.array([[1.0, 0.0], [0.0, 2.0], [4.0, -1.0]])
  np.testing.assert_array_equal(
    fixed_order.matmul(left, right), [[13.0, 1.0], [-1.0, 1.0]]
  )
  # A 1-D right side is a column, and the result a vector.
  np.testing.assert_array_equal(
    fixed_order.matmul(left, np.array([1.0, 1.0, 1.0])), [6.0, -0.5]
  )


def test_sums_run_in_ascending_index_order():
  # (1e16 + 1) rounds back to 1e16, so the order decides the result:
  # ((0 + 1e16) + 1) - 1e16 = 0, while (1e16 - 1e16) + 1 = 1.
  terms = np.array([[1e16, 1.0, -1e16]])
  ones = np.ones(3)
  assert fixed_order.matmul(terms, ones)[0] == 0.0
  assert fixed_order.dot(terms[0], ones) == 0.0
  assert fixed_order.matmul(terms[:, [0, 2, 1]], ones)[0] == 1.0


def test_norm_and_dot():
  assert fixed_order.norm([3.0, 4.0]) == 5.0
  assert fixed_order.dot([1.0, 2.0], [3.0, -1.0]) == 1.0


def test_tanh_is_the_c_librarys():
  values = np.linspace(-20.0, 20.0, 4001).reshape(1, 4001)
  expected = [math.tanh(v) for v in values.ravel()]
  np.testing.assert_array_equal(fixed_order.tanh(values).ravel(), expected)
  assert fixed_order.tanh(values).shape == values.shape


def test_linear_tanh_by_hand_and_rows_independent_of_the_batch():
  thetas = np.array([[[1.0, -1.0], [0.5, 2.0]]])  # (1, 2 obs, 2 actions)
  obs = np.array([[3.0, 1.0]])
  mean = np.array([1.0, 1.0])
  inv_std = np.array([0.5, 2.0])
  # Normalised (1, 0): theta^T (1, 0) = (1, -1).
  np.testing.assert_array_equal(
    fixed_order.linear_tanh(thetas, mean[None], inv_std[None], obs),
    [[math.tanh(1.0), math.tanh(-1.0)]],
  )
  rng = np.random.default_rng(0)
  many_thetas = rng.normal(size=(5, 27, 12))
  many_obs = rng.normal(size=(5, 27))
  shared_mean = rng.normal(size=27)
  shared_inv_std = rng.uniform(0.5, 2.0, size=27)
  together = policy_lib.policy_actions(
    many_thetas, shared_mean[None], shared_inv_std[None], many_obs
  )
  for b in range(5):
    alone = policy_lib.policy_actions(
      many_thetas[b : b + 1],
      shared_mean[None],
      shared_inv_std[None],
      many_obs[b : b + 1],
    )
    np.testing.assert_array_equal(together[b], alone[0])
  # One statistics row per policy, and a 1-D shared row, give the same.
  np.testing.assert_array_equal(
    policy_lib.policy_actions(
      many_thetas,
      np.repeat(shared_mean[None], 5, axis=0),
      np.repeat(shared_inv_std[None], 5, axis=0),
      many_obs,
    ),
    together,
  )
  np.testing.assert_array_equal(
    fixed_order.linear_tanh(many_thetas, shared_mean, shared_inv_std, many_obs),
    together,
  )
  reference = np.tanh(
    np.einsum(
      'bi,bij->bj', (many_obs - shared_mean) * shared_inv_std, many_thetas
    )
  )
  np.testing.assert_allclose(together, reference, rtol=1e-13, atol=1e-15)


def test_dense_is_a_torch_linear_layer():
  inputs = np.array([[1.0, 2.0]])
  weight = np.array([[1.0, 1.0], [2.0, -1.0], [0.0, 3.0]])  # (out 3, in 2)
  bias = np.array([0.5, 0.0, -5.0])
  # Every output its own value: a loop over the wrong axis leaves one out.
  np.testing.assert_array_equal(
    fixed_order.dense(inputs, weight, bias, False), [[3.5, 0.0, 1.0]]
  )
  np.testing.assert_array_equal(
    fixed_order.dense(inputs, weight, bias, True),
    [[math.tanh(3.5), 0.0, math.tanh(1.0)]],
  )


def test_each_policy_row_takes_its_own_statistics():
  # Two policies, the same theta and observation, their own normaliser
  # rows: (3 - 1) * 0.5 = 1 and (3 - 2) * 2 = 2.
  thetas = np.ones((2, 1, 1))
  obs = np.array([[3.0], [3.0]])
  means = np.array([[1.0], [2.0]])
  inv_stds = np.array([[0.5], [2.0]])
  np.testing.assert_array_equal(
    fixed_order.linear_tanh(thetas, means, inv_stds, obs),
    [[math.tanh(1.0)], [math.tanh(2.0)]],
  )


def test_the_arithmetic_is_float64_whatever_comes_in():
  assert fixed_order.tanh(np.array([0, 1])).dtype == np.float64
  assert fixed_order.matmul(np.eye(2, dtype=int), np.ones(2, int)).dtype == (
    np.float64
  )


def test_bad_shapes_are_named():
  with pytest.raises(ValueError, match='do not chain'):
    fixed_order.matmul(np.ones((2, 3)), np.ones((2, 2)))
  with pytest.raises(ValueError, match='left must be 2-D'):
    fixed_order.matmul(np.ones(3), np.ones(3))
  with pytest.raises(ValueError, match='right must be 1-D or 2-D'):
    fixed_order.matmul(np.ones((2, 2)), np.ones((2, 2, 2)))
  with pytest.raises(ValueError, match='vectors of 2 and 3'):
    fixed_order.dot(np.ones(2), np.ones(3))
  with pytest.raises(
    ValueError, match=r'shapes \(2, 3\) and \(2, 5\) .*3 columns, right 2 rows'
  ):
    fixed_order.matmul(np.ones((2, 3)), np.ones((2, 5)))
  with pytest.raises(ValueError, match=r'shapes \(2, 3\) and \(2,\) do not'):
    fixed_order.matmul(np.ones((2, 3)), np.ones(2))
  with pytest.raises(ValueError, match='^left must be 1-D'):
    fixed_order.dot(np.ones((2, 2)), np.ones(2))
  with pytest.raises(ValueError, match='^right must be 1-D'):
    fixed_order.dot(np.ones(2), np.ones((2, 2)))
  with pytest.raises(ValueError, match='^inputs must be 2-D'):
    fixed_order.dense(np.ones(2), np.ones((3, 2)), np.ones(3), False)
  with pytest.raises(ValueError, match='^weight must be 2-D'):
    fixed_order.dense(np.ones((1, 2)), np.ones(2), np.ones(3), False)
  with pytest.raises(ValueError, match='^bias must be 1-D'):
    fixed_order.dense(np.ones((1, 2)), np.ones((3, 2)), np.ones((3, 1)), False)
  with pytest.raises(ValueError, match=r'weight is \(out, in\)'):
    fixed_order.dense(np.ones((1, 2)), np.ones((3, 3)), np.ones(3), False)
