"""Bezier curves (Eq. 1) and the stance curve (Eq. 3 / Eq. 5), vectorised.

The swing trajectory is a Bezier curve of degree n over n + 1 control points,

  B(s) = sum_i P_i C(n, i) (1 - s)^(n - i) s^i,    0 <= s <= 1,

and the stance trajectory is the half cosine of Eq. 3 / Eq. 5,

  x = L (1 - 2 S),    y = depth * cos(pi (1 - 2 S) / 2),    0 <= S < 1,

which runs from (L, 0) at touch-down to (-L, 0) at lift-off through
(0, depth) at mid-stance. `depth` is the paper's a[11], in [-0.2 k, 0]: a
negative depth presses the foot below the neutral line, which pushes the body
up and keeps the foot loaded.

Everything here is linear in the control points (and in L and depth), which is
what lets `fast_path` precompute the per-step map; `power_basis_matrix` is the
exact change of basis it uses.
"""

import math

import numpy as np

from rat_suite.common import fixed_order

SWING_DEGREE = 11
"""Hyun et al.'s swing curve: degree 11, 12 control points."""


def _binomials(degree: int) -> np.ndarray:
  if degree < 0:
    raise ValueError(f'degree must be a non-negative integer, got {degree!r}.')
  return np.array(
    [math.comb(degree, i) for i in range(degree + 1)], dtype=np.float64
  )


def bernstein_basis(s, degree: int = SWING_DEGREE) -> np.ndarray:
  """Bernstein weights C(n, i) (1 - s)^(n - i) s^i of every control point.

  Args:
    s: Curve parameter(s), any shape; meaningful on [0, 1].
    degree: Degree n of the curve (n + 1 control points).

  Returns:
    Array of shape s.shape + (degree + 1,). On [0, 1] the weights are
    non-negative and sum to 1.
  """
  s = np.asarray(s, dtype=np.float64)
  binomials = _binomials(degree)
  up = _powers(s, degree)
  down = _powers(1.0 - s, degree)[..., ::-1]
  return binomials * up * down


def _powers(x: np.ndarray, degree: int) -> np.ndarray:
  """x^0 .. x^degree along a new last axis, each the one before times x.

  Repeated products, not numpy's array power, whose SIMD pow rounds
  differently by CPU (`common.fixed_order`).
  """
  powers = np.empty(x.shape + (degree + 1,))
  powers[..., 0] = 1.0
  for k in range(1, degree + 1):
    powers[..., k] = powers[..., k - 1] * x
  return powers


def bezier_curve(control_points, s) -> np.ndarray:
  """Points of the Bezier curve over `control_points` at parameter(s) `s`.

  Args:
    control_points: Array of shape (n + 1, dim); the degree is n.
    s: Curve parameter(s), any shape, on [0, 1].

  Returns:
    Array of shape s.shape + (dim,).
  """
  control_points = np.asarray(control_points, dtype=np.float64)
  if control_points.ndim != 2 or control_points.shape[0] < 1:
    raise ValueError(
      f'control_points must have shape (n + 1, dim), got '
      f'{control_points.shape}.'
    )
  degree = control_points.shape[0] - 1
  basis = bernstein_basis(s, degree)
  # In fixed order, not BLAS: the per-step path's curve map is built from
  # these points (`fast_path`), so their last bits reach every result.
  flat = fixed_order.matmul(basis.reshape(-1, degree + 1), control_points)
  return flat.reshape(basis.shape[:-1] + control_points.shape[1:])


def bezier_derivative(control_points, s) -> np.ndarray:
  """dB/ds: the Bezier curve of degree n - 1 over n (P_(i+1) - P_i)."""
  control_points = np.asarray(control_points, dtype=np.float64)
  degree = control_points.shape[0] - 1
  if degree < 1:
    return np.zeros(np.shape(s) + control_points.shape[1:])
  return bezier_curve(degree * np.diff(control_points, axis=0), s)


def stance_curve(phase, half_stride: float, depth: float) -> np.ndarray:
  """Foot offset (x, y) during stance, Eq. 3 / Eq. 5.

  Args:
    phase: Stance phase(s) S in [0, 1), any shape.
    half_stride: L (the paper's a[10]); the foot moves from x = L to x = -L.
    depth: Height at mid-stance (the paper's a[11]); depth <= 0 presses the
      foot below the neutral line.

  Returns:
    Array of shape phase.shape + (2,).
  """
  along = 1.0 - 2.0 * np.asarray(phase, dtype=np.float64)
  return np.stack(
    [half_stride * along, depth * np.cos(0.5 * np.pi * along)], axis=-1
  )


def power_basis_matrix(degree: int = SWING_DEGREE) -> np.ndarray:
  """Matrix M with B(s) = sum_j (M @ P)_j s^j for control points P.

  The change from the Bernstein to the monomial basis is exact and linear:
  c_j = C(n, j) sum_{i <= j} (-1)^(j - i) C(j, i) P_i. Evaluating the
  polynomial with Horner's rule then costs n multiply-adds a coordinate,
  which is what the per-step path wants.
  """
  binomials = _binomials(degree)
  matrix = np.zeros((degree + 1, degree + 1))
  for j in range(degree + 1):
    for i in range(j + 1):
      matrix[j, i] = binomials[j] * (-1) ** (j - i) * math.comb(j, i)
  return matrix
