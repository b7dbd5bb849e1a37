"""The per-step controller rule, compiled once for every path (numba).

The controller runs at every step for every rat, and numpy's cost is per
call, not per element, so each rule is a plain scalar function (the phase of
one leg, the foot target of one leg, the IK of one leg) and a batch kernel
loops over rats and legs in compiled code. The composer task (a batch of one)
and the batched environment call the same kernels, so a rat gives the same
bits alone and in any batch; tests hold them to the direct functions of
`phase`, `generators` and `kinematics`.

Each function is compiled by `name = jit(name)` under its plain definition
rather than by a decorator: mutmut, the project's mutation tester, leaves
decorated functions alone, and under `NUMBA_DISABLE_JIT=1` this form lets it
mutate the kernels' bodies (docs/development.md). The kernels call one
another by their module names, which numba resolves when it compiles one, so
they get the compiled versions.

No fast-math: every operation rounds as IEEE says, row by row.

A kernel that takes a structure (a NamedTuple such as `CurveStep`) takes
its fields as its last, star parameter and names them in its first line,
`step = CurveStep(*step_fields)`; callers splat the structure. So the list
of its fields is written once, in the NamedTuple, and numba types each
field as a plain argument, at C speed (a NamedTuple argument it types in
Python at every call).
"""

import math
from typing import NamedTuple

import numba
import numpy as np

from rat_suite.control import curve_layout
from rat_suite.control import kinematics

# Floating-point guards: the divisions in `leg_phase` can round up onto the
# end of their interval; the largest float below the end keeps S in its
# half-open interval.
_BELOW_ONE = math.nextafter(1.0, 0.0)
_BELOW_TWO = math.nextafter(2.0, 0.0)


def jit(function):
  """`function` compiled as it stands (cached: once per machine, not once
  per worker process). The per-step rules of every module go through here."""
  return numba.njit(cache=True, nogil=True)(function)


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


leg_phase = jit(leg_phase)
leg_inverse_kinematics = jit(kinematics.leg_inverse_kinematics)

# The curve vector's positions (`curve_layout`), as module constants: numba
# freezes them into the compiled code.
_COEFFICIENTS = curve_layout.SWING_POINTS
_SWING_X = curve_layout.SWING_X.start
_SWING_Y = curve_layout.SWING_Y.start
_HALF_STRIDE = curve_layout.HALF_STRIDE
_DEPTH = curve_layout.DEPTH
_BASES = curve_layout.BASES


def foot_target(vector, phase, leg):
  """(x, y) of `leg` at `phase` from a curve vector (power-basis swing)."""
  if phase < 1.0:
    along = 1.0 - 2.0 * phase
    x = vector[_HALF_STRIDE] * along
    y = vector[_DEPTH] * math.cos(0.5 * math.pi * along)
  else:
    s = phase - 1.0
    x = 0.0
    y = 0.0
    for k in range(_COEFFICIENTS):
      x = x * s + vector[_SWING_X + k]
      y = y * s + vector[_SWING_Y + k]
  return vector[_BASES + 2 * leg] + x, vector[_BASES + 2 * leg + 1] + y


foot_target = jit(foot_target)


def phases_kernel(times_s, period_s, duty_factor, cycle_shifts, out):
  """out[b, leg] = phase of `leg` at times_s[b]."""
  for b in range(times_s.shape[0]):
    for leg in range(cycle_shifts.shape[0]):
      out[b, leg] = leg_phase(
        times_s[b], period_s, duty_factor, cycle_shifts[leg]
      )


phases_kernel = jit(phases_kernel)


def affine(matrix, offset, action, out):
  """out = matrix @ action + offset, each row summed in column order."""
  for r in range(matrix.shape[0]):
    total = 0.0
    for c in range(matrix.shape[1]):
      total += matrix[r, c] * action[c]
    out[r] = total + offset[r]


affine = jit(affine)


def curve_vectors_kernel(actions, matrix, offset, out):
  """out[b] = matrix @ actions[b] + offset."""
  for b in range(actions.shape[0]):
    affine(matrix, offset, actions[b], out[b])


curve_vectors_kernel = jit(curve_vectors_kernel)


def foot_targets_kernel(vectors, phases, out):
  """out[b, leg] = (x, y) foot target relative to the hip."""
  for b in range(vectors.shape[0]):
    for leg in range(phases.shape[1]):
      x, y = foot_target(vectors[b], phases[b, leg], leg)
      out[b, leg, 0] = x
      out[b, leg, 1] = y


foot_targets_kernel = jit(foot_targets_kernel)


def joint_targets_kernel(
  feet, knee_signs, thigh_length, shank_length, joints_out, clamped_out
):
  """IK of feet (B, legs, 2): joints_out (B, 2 legs), clamped_out (B, legs)."""
  for b in range(feet.shape[0]):
    for leg in range(feet.shape[1]):
      hip, knee, clamped = leg_inverse_kinematics(
        feet[b, leg, 0],
        feet[b, leg, 1],
        knee_signs[leg],
        thigh_length,
        shank_length,
      )
      joints_out[b, 2 * leg] = hip
      joints_out[b, 2 * leg + 1] = knee
      clamped_out[b, leg] = clamped


joint_targets_kernel = jit(joint_targets_kernel)


class CurveStep(NamedTuple):
  """What a curve interface's compiled step is made of: its curve map, its
  clock and the leg geometry (`fast_path.curve_kernel_arguments` builds
  it once per interface)."""

  matrix: np.ndarray
  offset: np.ndarray
  """The curve vector of an action: matrix @ action + offset."""
  period_s: float
  duty_factor: float
  cycle_shifts: np.ndarray
  """(legs,) each leg's phase offset in cycles."""
  knee_signs: np.ndarray
  thigh_length: float
  shank_length: float


def curve_joint_targets_kernel(
  actions,
  times_s,
  latch,
  swing_actions,
  in_swing,
  joints_out,
  clamped_out,
  *step_fields,
):
  """The whole curve-interface step for a batch, in one call:

  action -> curve vector -> phases -> foot targets -> IK -> servo targets.

  `step_fields` are a `CurveStep`'s fields, in order (see the module doc).
  With `latch` ('at_lift_off') each leg's swing curve is held from its
  lift-off: a leg entering swing stores the action in swing_actions[b, leg]
  and follows that action's curve until touch-down; in stance it follows the
  current action. swing_actions (B, legs, n) and in_swing (B, legs) are then
  updated in place; without `latch` they are not read (pass empty arrays).
  """
  step = CurveStep(*step_fields)
  matrix, offset = step.matrix, step.offset
  vector = np.empty(matrix.shape[0])
  held = np.empty(matrix.shape[0])
  for b in range(actions.shape[0]):
    affine(matrix, offset, actions[b], vector)
    for leg in range(step.cycle_shifts.shape[0]):
      phase = leg_phase(
        times_s[b], step.period_s, step.duty_factor, step.cycle_shifts[leg]
      )
      if latch and phase >= 1.0:
        if not in_swing[b, leg]:
          swing_actions[b, leg, :] = actions[b]
          in_swing[b, leg] = True
        affine(matrix, offset, swing_actions[b, leg], held)
        x, y = foot_target(held, phase, leg)
      else:
        if latch:
          in_swing[b, leg] = False
        x, y = foot_target(vector, phase, leg)
      hip, knee, clamped = leg_inverse_kinematics(
        x, y, step.knee_signs[leg], step.thigh_length, step.shank_length
      )
      joints_out[b, 2 * leg] = hip
      joints_out[b, 2 * leg + 1] = knee
      clamped_out[b, leg] = clamped


curve_joint_targets_kernel = jit(curve_joint_targets_kernel)
