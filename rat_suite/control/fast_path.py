"""The per-step path: actions of a batch of rats -> their 8 servo targets.

It runs every 2 ms of simulated time for every rat in training, so it works
on a whole batch at once (numpy's cost is per call, not per element), but
computes nothing of its own: it is derived from the direct functions in
`generators` and tested against them. A single rat is a batch of one: the
composer task and the batched environment call the same functions, and every
operation is row by row, so a rat's targets never depend on its batch.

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
the result at another action). A step is then one small matrix-vector product
per rat, Horner's rule for the legs in swing, the cosine for those in stance,
and the IK: one compiled call for the whole batch (`kernels`).
"""

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rat_suite.control import bezier
from rat_suite.control import generators
from rat_suite.control import kernels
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


def curve_vector(curve: generators.FootCurve, leg_offsets=None) -> np.ndarray:
  """The curve vector (see the module doc) of a foot curve.

  Args:
    curve: The foot curve, relative to the neutral points.
    leg_offsets: Optional (4, 2) per-leg residuals added to every target.
  """
  bases = _NEUTRAL if leg_offsets is None else _NEUTRAL + leg_offsets
  power = _POWER_BASIS_HIGH_FIRST @ curve.swing_points
  return np.concatenate(
    [
      power[:, 0],
      power[:, 1],
      [curve.half_stride, curve.stance_depth],
      np.ravel(bases),
    ]
  )


class AffineMap(NamedTuple):
  """output = matrix @ action + offset."""

  matrix: np.ndarray
  offset: np.ndarray

  @classmethod
  def from_function(
    cls, function: Callable[[np.ndarray], np.ndarray], input_size: int
  ) -> 'AffineMap':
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
    return self.batch(np.asarray(action, dtype=np.float64)[None])[0]

  def batch(self, actions: np.ndarray) -> np.ndarray:
    """Outputs (B, m) of actions (B, n).

    Row by row in compiled code, each row summed in one fixed order, so row
    i is the same bits whatever B is.
    """
    out = np.empty((len(actions), len(self.offset)))
    kernels.curve_vectors_kernel(
      np.ascontiguousarray(actions, np.float64), self.matrix, self.offset, out
    )
    return out


def foot_targets_batch(vectors: np.ndarray, phases: np.ndarray) -> np.ndarray:
  """Foot targets (B, legs, 2) relative to the hips (`kernels`).

  Args:
    vectors: (B, CURVE_VECTOR_SIZE) curve vectors (see the module doc).
    phases: (B, legs) leg phases in [0, 2): [0, 1) stance, [1, 2) swing.
  """
  out = np.empty(phases.shape + (2,))
  kernels.foot_targets_kernel(
    np.ascontiguousarray(vectors, np.float64),
    np.ascontiguousarray(phases, np.float64),
    out,
  )
  return out


_KNEE_SIGNS = np.asarray(rat_constants.KNEE_SIGN, dtype=np.float64)


def joint_targets_batch(feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """IK of foot targets (B, legs, 2): (servo targets (B, 8), clamped (B, 4)).

  Servo order is `rat_constants.ACTUATOR_NAMES`: leg by leg, hip then knee.
  The IK is `kinematics.leg_inverse_kinematics`, compiled.
  """
  joints = np.empty((len(feet), 2 * feet.shape[1]))
  clamped = np.empty((len(feet), feet.shape[1]), dtype=np.bool_)
  kernels.joint_targets_kernel(
    np.ascontiguousarray(feet, np.float64),
    _KNEE_SIGNS,
    rat_constants.THIGH_LENGTH,
    rat_constants.SHANK_LENGTH,
    joints,
    clamped,
  )
  return joints, clamped


def curve_kernel_arguments(curve_map: AffineMap, clock) -> tuple:
  """`kernels.curve_joint_targets_kernel`'s arguments between the times and
  the latch flag: the curve map, the clock and the leg geometry."""
  return (
    curve_map.matrix,
    curve_map.offset,
    float(clock.period_s),
    float(clock.duty_factor),
    clock.cycle_shifts,
    _KNEE_SIGNS,
    rat_constants.THIGH_LENGTH,
    rat_constants.SHANK_LENGTH,
  )


def curve_joint_targets_batch(
  actions: np.ndarray,
  times_s: np.ndarray,
  curve_map: AffineMap,
  clock,
  swing_memory: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
  """The whole step of a curve interface in one compiled call: servo
  targets (B, 8) and clamped (B, 4) of actions (B, n) at times (B,).

  With `swing_memory` = (swing_actions (B, legs, n), in_swing (B, legs)),
  each swing curve is held from its lift-off (`kernels`), and the memory is
  updated in place, so both must be C-contiguous float64 / bool arrays.
  """
  if swing_memory is None:
    swing_actions = np.empty((0, NUM_LEGS, curve_map.matrix.shape[1]))
    in_swing = np.empty((0, NUM_LEGS), dtype=np.bool_)
  else:
    swing_actions, in_swing = swing_memory
    if not (swing_actions.flags.c_contiguous and in_swing.flags.c_contiguous):
      raise ValueError(
        'swing_actions and in_swing must be C-contiguous (they '
        'are updated in place).'
      )
  joints = np.empty((len(actions), 2 * NUM_LEGS))
  clamped = np.empty((len(actions), NUM_LEGS), dtype=np.bool_)
  kernels.curve_joint_targets_kernel(
    np.ascontiguousarray(actions, np.float64),
    np.ascontiguousarray(times_s, np.float64),
    *curve_kernel_arguments(curve_map, clock),
    swing_memory is not None,
    swing_actions,
    in_swing,
    joints,
    clamped,
  )
  return joints, clamped
