"""The per-step controller rule, compiled once for every path (numba).

The controller runs at every 2 ms step for every rat; as numpy over a batch it
cost about 30 array calls, each a few microseconds of overhead, against about
17 us of physics per rat. Here each rule is a plain scalar function (the
phase of one leg, the foot target of one leg, the IK of one leg) and a batch
kernel loops over rats and legs in compiled code. The composer task (a batch
of one) and the batched environment call the same kernels, so a rat gives
the same bits alone and in any batch; the scalar functions also run as plain
Python, where tests compare them with the direct generator functions.

No fast-math: every operation rounds as IEEE says, row by row.
"""

import math

import numba
import numpy as np

from rat_suite.control import kinematics

_BELOW_ONE = math.nextafter(1.0, 0.0)
_BELOW_TWO = math.nextafter(2.0, 0.0)


def jit(function):
  """`function` compiled as it stands (cached: once per machine, not once
  per worker process). The per-step rules of every module go through here."""
  return numba.njit(cache=True, nogil=True)(function)


_jit = jit


def leg_phase(
  time_s: float, period_s: float, duty_factor: float, cycle_shift: float
) -> float:
  """Phase S in [0, 2) of one leg (see `phase` for the reading of Eq. 2)."""
  cycle = (time_s / period_s + cycle_shift) % 1.0
  if cycle >= 1.0:  # `x % 1.0` returns 1.0 for tiny negative x.
    cycle = 0.0
  if cycle < duty_factor:
    return min(cycle / duty_factor, _BELOW_ONE)
  return min(1.0 + (cycle - duty_factor) / (1.0 - duty_factor), _BELOW_TWO)


_leg_phase = _jit(leg_phase)
_leg_ik = _jit(kinematics.leg_inverse_kinematics)

# Curve-vector layout (see `fast_path`): 12 x coefficients, 12 y coefficients
# (power basis, highest power first), half stride, depth, 4 (x, y) bases.
_COEFFICIENTS = 12
_HALF_STRIDE = 2 * _COEFFICIENTS
_DEPTH = _HALF_STRIDE + 1
_BASES = _DEPTH + 1


def _foot_target_py(vector, phase, leg):
  if phase < 1.0:
    along = 1.0 - 2.0 * phase
    x = vector[_HALF_STRIDE] * along
    y = vector[_DEPTH] * math.cos(0.5 * math.pi * along)
  else:
    s = phase - 1.0
    x = 0.0
    y = 0.0
    for k in range(_COEFFICIENTS):
      x = x * s + vector[k]
      y = y * s + vector[_COEFFICIENTS + k]
  return vector[_BASES + 2 * leg] + x, vector[_BASES + 2 * leg + 1] + y


_foot_target = _jit(_foot_target_py)


def _phases_kernel_py(times_s, period_s, duty_factor, cycle_shifts, out):
  """out[b, leg] = phase of `leg` at times_s[b]."""
  for b in range(times_s.shape[0]):
    for leg in range(cycle_shifts.shape[0]):
      out[b, leg] = _leg_phase(
        times_s[b], period_s, duty_factor, cycle_shifts[leg]
      )


phases_kernel = _jit(_phases_kernel_py)


def _affine_py(matrix, offset, action, out):
  """out = matrix @ action + offset, each row summed in column order."""
  for r in range(matrix.shape[0]):
    total = 0.0
    for c in range(matrix.shape[1]):
      total += matrix[r, c] * action[c]
    out[r] = total + offset[r]


_affine = _jit(_affine_py)


def _curve_vectors_kernel_py(actions, matrix, offset, out):
  """out[b] = matrix @ actions[b] + offset."""
  for b in range(actions.shape[0]):
    _affine(matrix, offset, actions[b], out[b])


curve_vectors_kernel = _jit(_curve_vectors_kernel_py)


def _foot_targets_kernel_py(vectors, phases, out):
  """out[b, leg] = (x, y) foot target relative to the hip."""
  for b in range(vectors.shape[0]):
    for leg in range(phases.shape[1]):
      x, y = _foot_target(vectors[b], phases[b, leg], leg)
      out[b, leg, 0] = x
      out[b, leg, 1] = y


foot_targets_kernel = _jit(_foot_targets_kernel_py)


def _joint_targets_kernel_py(
  feet, knee_signs, thigh_length, shank_length, joints_out, clamped_out
):
  """IK of feet (B, legs, 2): joints_out (B, 2 legs), clamped_out (B, legs)."""
  for b in range(feet.shape[0]):
    for leg in range(feet.shape[1]):
      hip, knee, clamped = _leg_ik(
        feet[b, leg, 0],
        feet[b, leg, 1],
        knee_signs[leg],
        thigh_length,
        shank_length,
      )
      joints_out[b, 2 * leg] = hip
      joints_out[b, 2 * leg + 1] = knee
      clamped_out[b, leg] = clamped


joint_targets_kernel = _jit(_joint_targets_kernel_py)


def _curve_joint_targets_kernel_py(
  actions,
  times_s,
  matrix,
  offset,
  period_s,
  duty_factor,
  cycle_shifts,
  knee_signs,
  thigh_length,
  shank_length,
  latch,
  swing_actions,
  in_swing,
  joints_out,
  clamped_out,
):
  """The whole curve-interface step for a batch, in one call:

  action -> curve vector -> phases -> foot targets -> IK -> servo targets.

  With `latch` ('at_lift_off') each leg's swing curve is held from its
  lift-off: a leg entering swing stores the action in swing_actions[b, leg]
  and follows that action's curve until touch-down; in stance it follows the
  current action. swing_actions (B, legs, n) and in_swing (B, legs) are then
  updated in place; without `latch` they are not read (pass empty arrays).
  """
  vector = np.empty(matrix.shape[0])
  held = np.empty(matrix.shape[0])
  for b in range(actions.shape[0]):
    _affine(matrix, offset, actions[b], vector)
    for leg in range(cycle_shifts.shape[0]):
      phase = _leg_phase(times_s[b], period_s, duty_factor, cycle_shifts[leg])
      if latch and phase >= 1.0:
        if not in_swing[b, leg]:
          swing_actions[b, leg, :] = actions[b]
          in_swing[b, leg] = True
        _affine(matrix, offset, swing_actions[b, leg], held)
        x, y = _foot_target(held, phase, leg)
      else:
        if latch:
          in_swing[b, leg] = False
        x, y = _foot_target(vector, phase, leg)
      hip, knee, clamped = _leg_ik(
        x, y, knee_signs[leg], thigh_length, shank_length
      )
      joints_out[b, 2 * leg] = hip
      joints_out[b, 2 * leg + 1] = knee
      clamped_out[b, leg] = clamped


curve_joint_targets_kernel = _jit(_curve_joint_targets_kernel_py)
