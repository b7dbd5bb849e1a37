"""Bernstein basis, Bezier curves, the stance curve, the power basis."""

import math

import numpy as np
import pytest

from rat_suite.control import bezier


def test_bernstein_weights_are_a_partition_of_unity():
  s = np.linspace(0, 1, 101)
  weights = bezier.bernstein_basis(s)
  assert weights.shape == (101, 12)
  assert np.all(weights >= 0)
  np.testing.assert_allclose(weights.sum(axis=-1), 1.0, atol=1e-12)


def test_bernstein_hand_worked():
  # Degree 2 at s = 0.25: (0.75^2, 2 * 0.25 * 0.75, 0.25^2).
  np.testing.assert_allclose(
    bezier.bernstein_basis(0.25, 2), [0.5625, 0.375, 0.0625]
  )
  # Degree 11 at s = 0.5: C(11, i) / 2^11.
  np.testing.assert_allclose(
    bezier.bernstein_basis(0.5), [math.comb(11, i) / 2**11 for i in range(12)]
  )


def test_bernstein_broadcasts_over_any_shape():
  assert bezier.bernstein_basis(np.zeros((3, 4)), 5).shape == (3, 4, 6)


def test_curve_interpolates_its_end_points():
  points = np.random.default_rng(0).normal(size=(12, 2))
  np.testing.assert_allclose(bezier.bezier_curve(points, 0.0), points[0])
  np.testing.assert_allclose(bezier.bezier_curve(points, 1.0), points[-1])


def test_linear_bezier_is_a_straight_line():
  points = np.array([[0.0, 0.0], [2.0, 4.0]])
  np.testing.assert_allclose(
    bezier.bezier_curve(points, [0.25, 0.5]), [[0.5, 1.0], [1.0, 2.0]]
  )


def test_derivative_matches_finite_difference():
  points = np.random.default_rng(1).normal(size=(12, 2))
  s, h = 0.37, 1e-6
  numeric = (
    bezier.bezier_curve(points, s + h) - bezier.bezier_curve(points, s - h)
  ) / (2 * h)
  np.testing.assert_allclose(
    bezier.bezier_derivative(points, s), numeric, rtol=1e-6, atol=1e-8
  )


def test_stance_curve_end_points_and_middle():
  half_stride, depth = 0.03, -0.006
  start, middle, end = bezier.stance_curve([0.0, 0.5, 1.0], half_stride, depth)
  np.testing.assert_allclose(start, [0.03, 0.0], atol=1e-15)
  np.testing.assert_allclose(middle, [0.0, -0.006], atol=1e-15)
  np.testing.assert_allclose(end, [-0.03, 0.0], atol=1e-15)


def test_stance_curve_presses_below_for_negative_depth():
  y = bezier.stance_curve(np.linspace(0.01, 0.99, 50), 0.03, -0.006)[:, 1]
  assert np.all(y < 0)


def test_power_basis_is_an_exact_change_of_basis():
  points = np.random.default_rng(2).normal(size=(12, 2))
  coefficients = bezier.power_basis_matrix() @ points
  s = np.linspace(0, 1, 57)
  direct = bezier.bezier_curve(points, s)
  via_power = np.stack(
    [np.polynomial.polynomial.polyval(s, coefficients[:, d]) for d in range(2)],
    axis=-1,
  )
  np.testing.assert_allclose(via_power, direct, atol=1e-12)


def test_negative_degree_raises():
  with pytest.raises(ValueError, match='degree'):
    bezier.bernstein_basis(0.5, -1)
