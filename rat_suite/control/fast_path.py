"""The per-step path: action -> 8 servo targets in a few microseconds.

It runs every 2 ms of simulated time in training, so it is built for speed but
computes nothing of its own: it is derived from the direct functions in
`generators` and tested against them.

Why it is exact. For fixed phases the foot target is affine in the action: the
Bezier point is linear in the control points, the control points are affine
in the action, the stance is linear in its half stride and depth. So is a
*curve vector* that holds everything a step needs:

  [0:12]   swing x as a polynomial in s: power-basis coefficients, s^11 first
  [12:24]  swing y, likewise
  [24]     stance half stride L
  [25]     stance depth
  [26:34]  (x, y) of each leg's base point: neutral point + residual

`AffineMap.from_function` builds `vector = matrix @ action + offset` once, by
evaluating the direct function at a = 0 and at each unit action (and checks
the result at another action). A step is then one small matrix-vector product,
Horner's rule for the legs in swing, the cosine for those in stance, and the
scalar IK: plain floats, no per-step numpy beyond the product.
"""

import math
from typing import Callable, NamedTuple, Sequence

import numpy as np

from rat_suite.control import bezier
from rat_suite.control import generators
from rat_suite.control import kinematics
from rat_suite.walkers import rat_constants

NUM_LEGS = len(rat_constants.LEG_NAMES)
_DEGREE = bezier.SWING_DEGREE
_X_SLICE = slice(0, _DEGREE + 1)
_Y_SLICE = slice(_DEGREE + 1, 2 * (_DEGREE + 1))
_HALF_STRIDE = 2 * (_DEGREE + 1)
_DEPTH = _HALF_STRIDE + 1
_BASES = slice(_DEPTH + 1, _DEPTH + 1 + 2 * NUM_LEGS)
CURVE_VECTOR_SIZE = _DEPTH + 1 + 2 * NUM_LEGS

# Power-basis coefficients, highest power first (the order Horner's rule uses).
_POWER_BASIS_HIGH_FIRST = bezier.power_basis_matrix(_DEGREE)[::-1]

_NEUTRAL = np.asarray(rat_constants.NEUTRAL_FOOT_POSITION, dtype=np.float64)


def curve_vector(curve: generators.FootCurve,
                 leg_offsets=None) -> np.ndarray:
  """The curve vector (see the module doc) of a foot curve.

  Args:
    curve: The foot curve, relative to the neutral points.
    leg_offsets: Optional (4, 2) per-leg residuals added to every target.
  """
  bases = _NEUTRAL if leg_offsets is None else _NEUTRAL + leg_offsets
  power = _POWER_BASIS_HIGH_FIRST @ curve.swing_points
  return np.concatenate([power[:, 0], power[:, 1],
                         [curve.half_stride, curve.stance_depth],
                         np.ravel(bases)])


class AffineMap(NamedTuple):
  """output = matrix @ action + offset."""
  matrix: np.ndarray
  offset: np.ndarray

  @classmethod
  def from_function(cls, function: Callable[[np.ndarray], np.ndarray],
                    input_size: int) -> 'AffineMap':
    """The affine map equal to `function`, which must be affine.

    Raises:
      ValueError: if `function` is not affine (checked at one more action).
    """
    offset = np.asarray(function(np.zeros(input_size)), dtype=np.float64)
    columns = [function(unit) - offset for unit in np.eye(input_size)]
    affine = cls(np.stack(columns, axis=-1), offset)
    probe = np.linspace(-0.9, 0.7, input_size)
    expected = np.asarray(function(probe))
    if not np.allclose(affine(probe), expected, rtol=1e-9, atol=1e-12):
      raise ValueError('function is not affine in its input.')
    return affine

  def __call__(self, action) -> np.ndarray:
    return self.matrix @ action + self.offset


def foot_targets_list(vector: Sequence[float],
                      phases: Sequence[float]) -> list[float]:
  """Foot targets relative to the hips, flat [x0, y0, x1, y1, ...]."""
  x_coefficients = vector[_X_SLICE]
  y_coefficients = vector[_Y_SLICE]
  half_stride = vector[_HALF_STRIDE]
  depth = vector[_DEPTH]
  bases = vector[_BASES]
  targets = []
  for leg, phase in enumerate(phases):
    if phase < 1.0:
      along = 1.0 - 2.0 * phase
      x = half_stride * along
      y = depth * math.cos(0.5 * math.pi * along)
    else:
      s = phase - 1.0
      x = y = 0.0
      for x_coefficient, y_coefficient in zip(x_coefficients, y_coefficients):
        x = x * s + x_coefficient
        y = y * s + y_coefficient
    targets.append(bases[2 * leg] + x)
    targets.append(bases[2 * leg + 1] + y)
  return targets


def joint_targets_list(
    foot_targets: Sequence[float],
    knee_signs: Sequence[float] = rat_constants.KNEE_SIGN
) -> tuple[list[float], list[bool]]:
  """Scalar IK of flat foot targets: ([hip0, knee0, ...], clamped per leg)."""
  joints = []
  clamped = []
  for leg, knee_sign in enumerate(knee_signs):
    hip, knee, was_clamped = kinematics.leg_inverse_kinematics(
        foot_targets[2 * leg], foot_targets[2 * leg + 1], knee_sign)
    joints.append(hip)
    joints.append(knee)
    clamped.append(was_clamped)
  return joints, clamped
