"""Bernstein basis, Bezier curves, the stance curve, the power basis."""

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
  # Degree 11 at s = 0.5: every term is C(11, i) / 2^11, and row 11 of
  # Pascal's triangle is 1 11 55 165 330 462 462 330 165 55 11 1 (sum 2048).
  pascal_11 = [1, 11, 55, 165, 330, 462, 462, 330, 165, 55, 11, 1]
  np.testing.assert_allclose(
    bezier.bernstein_basis(0.5), np.array(pascal_11) / 2048.0
  )
  # Degree 3 at s = 0.25 is not symmetric, so a reversed s shows:
  # (0.75^3, 3 * 0.25 * 0.75^2, 3 * 0.25^2 * 0.75, 0.25^3) = (27, 27, 9, 1) / 64.
  np.testing.assert_allclose(
    bezier.bernstein_basis(0.25, 3), np.array([27, 27, 9, 1]) / 64.0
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


def test_quadratic_and_cubic_curves_hand_worked():
  # Quadratic over (0, 0), (1, 2), (2, 0): weights (1 - s)^2, 2 s (1 - s), s^2.
  # s = 0.25: (0.5625, 0.375, 0.0625) -> x = 0.375 + 2 * 0.0625 = 0.5,
  #   y = 2 * 0.375 = 0.75.
  # s = 0.5: (0.25, 0.5, 0.25) -> x = 0.5 + 0.5 = 1, y = 2 * 0.5 = 1.
  quadratic = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]])
  np.testing.assert_allclose(
    bezier.bezier_curve(quadratic, [0.0, 0.25, 0.5, 1.0]),
    [[0.0, 0.0], [0.5, 0.75], [1.0, 1.0], [2.0, 0.0]],
    atol=1e-15,
  )
  # Cubic over (0, 0), (1, 3), (2, 0), (6, 0) at s = 0.25, weights
  # (27, 27, 9, 1) / 64: x = (27 * 1 + 9 * 2 + 1 * 6) / 64 = 51 / 64,
  # y = 27 * 3 / 64 = 81 / 64. At s = 0.5, weights (1, 3, 3, 1) / 8:
  # x = (3 + 6 + 6) / 8 = 15 / 8, y = 9 / 8.
  cubic = np.array([[0.0, 0.0], [1.0, 3.0], [2.0, 0.0], [6.0, 0.0]])
  np.testing.assert_allclose(
    bezier.bezier_curve(cubic, [0.25, 0.5]),
    [[51 / 64, 81 / 64], [15 / 8, 9 / 8]],
  )


def test_derivative_hand_worked():
  # B(s) over (0, 0), (1, 2), (2, 0): B'(s) = 2 (1 - s) (P1 - P0)
  # + 2 s (P2 - P1) = 2 (1 - s) (1, 2) + 2 s (1, -2).
  # s = 0: (2, 4); s = 0.5: (2, 0) (the apex); s = 1: (2, -4).
  quadratic = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]])
  np.testing.assert_allclose(
    bezier.bezier_derivative(quadratic, [0.0, 0.5, 1.0]),
    [[2.0, 4.0], [2.0, 0.0], [2.0, -4.0]],
    atol=1e-15,
  )
  # A single point does not move.
  np.testing.assert_array_equal(
    bezier.bezier_derivative([[3.0, 4.0]], [0.0, 0.5]), np.zeros((2, 2))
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


def test_stance_curve_at_a_quarter_of_stance():
  # S = 0.25: 1 - 2S = 0.5, so x = 0.5 L = 0.015 and
  # y = depth * cos(pi / 4) = -0.006 * 0.7071068 = -0.0042426.
  np.testing.assert_allclose(
    bezier.stance_curve(0.25, 0.03, -0.006), [0.015, -0.0042426407], rtol=1e-8
  )
  # S = 0.75 mirrors it: x = -0.015, same height.
  np.testing.assert_allclose(
    bezier.stance_curve(0.75, 0.03, -0.006),
    [-0.015, -0.0042426407],
    rtol=1e-8,
  )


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


def test_power_basis_hand_worked():
  # Degree 2: (1 - s)^2 P0 + 2 s (1 - s) P1 + s^2 P2
  #   = P0 + s (-2 P0 + 2 P1) + s^2 (P0 - 2 P1 + P2).
  np.testing.assert_array_equal(
    bezier.power_basis_matrix(2), [[1, 0, 0], [-2, 2, 0], [1, -2, 1]]
  )
  # Degree 3: (1 - s)^3 = 1 - 3s + 3s^2 - s^3, 3s (1 - s)^2 = 3s - 6s^2 + 3s^3,
  # 3s^2 (1 - s) = 3s^2 - 3s^3, s^3; row j collects the s^j coefficients.
  np.testing.assert_array_equal(
    bezier.power_basis_matrix(3),
    [[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]],
  )


def test_negative_degree_raises():
  with pytest.raises(ValueError, match='degree'):
    bezier.bernstein_basis(0.5, -1)


def test_a_curve_of_one_control_point_is_that_point():
  # Degree 0: one Bernstein weight, C(0, 0) s^0 (1 - s)^0 = 1 everywhere.
  np.testing.assert_array_equal(
    bezier.bernstein_basis([0.0, 0.3, 1.0], 0), [[1.0], [1.0], [1.0]]
  )
  np.testing.assert_array_equal(
    bezier.bezier_curve([[0.2, -0.1]], [0.0, 0.5]), [[0.2, -0.1]] * 2
  )
  # Its derivative is 0; a line's is the constant P1 - P0 (degree 1 * diff).
  np.testing.assert_array_equal(
    bezier.bezier_derivative([[0.2, -0.1]], [0.0, 0.5]), np.zeros((2, 2))
  )
  np.testing.assert_array_equal(
    bezier.bezier_derivative([[0.0, 0.0], [2.0, 4.0]], [0.0, 0.5, 1.0]),
    [[2.0, 4.0]] * 3,
  )


@pytest.mark.parametrize(
  'control_points, shape',
  [([1.0, 2.0, 3.0], r'\(3,\)'), (np.zeros((0, 2)), r'\(0, 2\)')],
)
def test_control_points_must_be_a_column_of_points(control_points, shape):
  with pytest.raises(
    ValueError,
    match=r'control_points must have shape \(n \+ 1, dim\), got ' + shape,
  ):
    bezier.bezier_curve(control_points, 0.5)
