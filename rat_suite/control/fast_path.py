"""The per-step path: actions of a batch of rats -> their 8 servo targets.

It runs at every step for every rat in training, so it works on a whole
batch at once (numpy's cost is per call, not per element), but
computes nothing of its own: it is derived from the direct functions in
`generators` and tested against them. A single rat is a batch of one: the
composer task and the batched environment call the same functions, and every
operation is row by row, so a rat's targets never depend on its batch.

Why it is exact. For fixed phases the foot target is affine in the action: the
Bezier point is linear in the control points, the control points are affine
in the action, the stance is linear in its half stride and depth. So is the
*curve vector* that holds everything a step needs (`curve_layout`); here its
swing entries are polynomials in s, power-basis coefficients with s^11 first.

`AffineMap.from_function` builds `vector = matrix @ action + offset` once, by
evaluating the direct function at a = 0 and at each unit action (and checks
the result at another action). A step is then one small matrix-vector product
per rat, Horner's rule for the legs in swing, the cosine for those in stance,
and the IK: one compiled call for the whole batch (`kernels`).
"""

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rat_suite.common import fixed_order
from rat_suite.control import bezier
from rat_suite.control import curve_layout
from rat_suite.control import generators
from rat_suite.control import geometry
from rat_suite.control import kernels

# Power-basis coefficients, highest power first (the order Horner's rule uses).
_POWER_BASIS_HIGH_FIRST = bezier.power_basis_matrix(bezier.SWING_DEGREE)[::-1]


def curve_vector(curve: generators.FootCurve, bases: np.ndarray) -> np.ndarray:
  """The curve vector (`curve_layout`, power-basis swing) of a foot curve.

  Args:
    curve: The foot curve, relative to each leg's base point.
    bases: (legs, 2) base points: the neutral points plus any residuals.
  """
  power = fixed_order.matmul(_POWER_BASIS_HIGH_FIRST, curve.swing_points)
  return curve_layout.assemble(
    power[:, 0], power[:, 1], curve.half_stride, curve.stance_depth, bases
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
    vectors: (B, curve_layout.size(legs)) curve vectors.
    phases: (B, legs) leg phases in [0, 2): [0, 1) stance, [1, 2) swing.
  """
  out = np.empty(phases.shape + (2,))
  kernels.foot_targets_kernel(
    np.ascontiguousarray(vectors, np.float64),
    np.ascontiguousarray(phases, np.float64),
    out,
  )
  return out


def joint_targets_batch(
  feet: np.ndarray, legs: geometry.LegGeometry
) -> tuple[np.ndarray, np.ndarray]:
  """IK of foot targets (B, legs, 2): (servo targets (B, joints), clamped
  (B, legs)), servos leg by leg, hip then knee.

  The IK is `kinematics.leg_inverse_kinematics`, compiled.
  """
  joints = np.empty((len(feet), 2 * feet.shape[1]))
  clamped = np.empty((len(feet), feet.shape[1]), dtype=np.bool_)
  kernels.joint_targets_kernel(
    np.ascontiguousarray(feet, np.float64),
    legs.knee_sign_array,
    legs.thigh_length,
    legs.shank_length,
    joints,
    clamped,
  )
  return joints, clamped


def curve_kernel_arguments(
  curve_map: AffineMap, clock, legs: geometry.LegGeometry
) -> kernels.CurveStep:
  """The curve kernel's step (`kernels.curve_joint_targets_kernel`) of a
  curve map, a clock and the legs."""
  return kernels.CurveStep(
    curve_map.matrix,
    curve_map.offset,
    float(clock.period_s),
    float(clock.duty_factor),
    clock.cycle_shifts,
    legs.knee_sign_array,
    legs.thigh_length,
    legs.shank_length,
  )


def curve_joint_targets_batch(
  actions: np.ndarray,
  times_s: np.ndarray,
  step: kernels.CurveStep,
  swing_memory: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
  """The whole step of a curve interface in one compiled call: servo
  targets (B, joints) and clamped (B, legs) of actions (B, n) at times (B,).

  `step` (`curve_kernel_arguments`) is built once per interface: this runs
  at every step.

  With `swing_memory` = (swing_actions (B, legs, n), in_swing (B, legs)),
  each swing curve is held from its lift-off (`kernels`), and the memory is
  updated in place, so both must be C-contiguous float64 / bool arrays.
  """
  num_legs = len(step.knee_signs)
  if swing_memory is None:
    swing_actions = np.empty((0, num_legs, step.matrix.shape[1]))
    in_swing = np.empty((0, num_legs), dtype=np.bool_)
  else:
    swing_actions, in_swing = swing_memory
    if not (swing_actions.flags.c_contiguous and in_swing.flags.c_contiguous):
      raise ValueError(
        'swing_actions and in_swing must be C-contiguous (they '
        'are updated in place).'
      )
  joints = np.empty((len(actions), 2 * num_legs))
  clamped = np.empty((len(actions), num_legs), dtype=np.bool_)
  kernels.curve_joint_targets_kernel(
    np.ascontiguousarray(actions, np.float64),
    np.ascontiguousarray(times_s, np.float64),
    swing_memory is not None,
    swing_actions,
    in_swing,
    joints,
    clamped,
    *step,
  )
  return joints, clamped
