"""The per-step path equals the direct evaluation."""

import numpy as np
import pytest

from rat_suite.control import curve_layout
from rat_suite.control import fast_path
from rat_suite.control import generators
from rat_suite.control import interfaces
from rat_suite.control import kernels
from rat_suite.control import kinematics
from rat_suite.walkers import rat_constants as consts

LEGS = consts.LEG_GEOMETRY
"""The rat's legs, for every interface built here."""

_NEUTRAL = np.asarray(consts.NEUTRAL_FOOT_POSITION)


def _times():
  return np.concatenate([np.arange(0, 400) * 0.002, [3.1234, 0.8, 1e4]])


@pytest.mark.parametrize('convention', generators.CONVENTIONS)
@pytest.mark.parametrize('continuity', generators.CONTINUITY_OPTIONS)
def test_bezier_fast_path_equals_direct(convention, continuity):
  interface = interfaces.BezierInterface(
    LEGS, convention=convention, continuity=continuity
  )
  rng = np.random.default_rng(0)
  low, high = generators.action_bounds(convention).T
  for action in rng.uniform(-1, 1, (10, 12)):
    curve = generators.paper_curve(
      generators.action_to_parameters(
        np.clip(action, low, high), generators.parameter_map(convention)
      ),
      continuity,
    )
    for time_s in _times()[::7]:
      phases = interface.leg_phases(time_s)
      direct_feet = _NEUTRAL + generators.foot_offsets(phases, curve)
      np.testing.assert_allclose(
        interface.foot_targets(action, time_s), direct_feet, atol=1e-12
      )
      direct_joints = kinematics.inverse_kinematics_batch(
        direct_feet, consts.KNEE_SIGN, consts.THIGH_LENGTH, consts.SHANK_LENGTH
      )
      joints, clamped = interface.joint_targets_and_clamped(action, time_s)
      np.testing.assert_allclose(
        joints, direct_joints.angles.ravel(), atol=1e-9
      )
      np.testing.assert_array_equal(clamped, direct_joints.clamped)


def test_rahme_fast_path_equals_direct():
  interface = interfaces.RahmeInterface(LEGS)
  for action in np.random.default_rng(1).uniform(-1, 1, (10, 10)):
    curve = interface.curve(action)
    residuals = interface.residuals(action)
    for time_s in _times()[::11]:
      phases = interface.leg_phases(time_s)
      direct = _NEUTRAL + residuals + generators.foot_offsets(phases, curve)
      np.testing.assert_allclose(
        interface.foot_targets(action, time_s), direct, atol=1e-12
      )


def test_affine_map_refuses_a_non_affine_function():
  with pytest.raises(ValueError, match='not affine'):
    fast_path.AffineMap.from_function(lambda a: a**2, 3)


def test_affine_map_reproduces_an_affine_function():
  matrix = np.arange(6.0).reshape(3, 2)
  affine = fast_path.AffineMap.from_function(
    lambda a: matrix @ a + np.array([1.0, 2.0, 3.0]), 2
  )
  np.testing.assert_allclose(affine.matrix, matrix)
  np.testing.assert_allclose(affine.offset, [1.0, 2.0, 3.0])


def test_jit_compiles_cached_and_without_the_gil(monkeypatch):
  # Cached: compiled once per machine; nogil: rats may step in threads.
  calls = []

  def fake_njit(**options):
    calls.append(options)
    return lambda function: ('compiled', function)

  monkeypatch.setattr(kernels.numba, 'njit', fake_njit)

  def rule(x):
    return x

  assert kernels.jit(rule) == ('compiled', rule)
  assert calls == [{'cache': True, 'nogil': True}]


def _float32_vectors_and_phases():
  rng = np.random.default_rng(0)
  vectors = rng.uniform(-0.02, 0.02, (3, curve_layout.size(LEGS.num_legs)))
  phases = rng.uniform(0.0, 2.0, (3, 4))
  return vectors.astype(np.float32), phases.astype(np.float32)


def test_foot_targets_of_float32_inputs_are_computed_in_float64():
  # The same values as float64 give the same bits: nothing rounds to
  # float32 on the way (float32 arithmetic differs by about 1e-9 here).
  vectors, phases = _float32_vectors_and_phases()
  np.testing.assert_array_equal(
    fast_path.foot_targets_batch(vectors, phases),
    fast_path.foot_targets_batch(
      vectors.astype(np.float64), phases.astype(np.float64)
    ),
  )


def test_joint_targets_of_float32_feet_are_computed_in_float64():
  # Row 0 near the neutral points; row 1 out of reach (1.5 times the
  # stretched leg), where the IK scales the target back, in float32 it
  # would round differently.
  reach = consts.THIGH_LENGTH + consts.SHANK_LENGTH
  angles = np.linspace(-2.5, 0.5, 4)
  far = 1.5 * reach * np.stack([np.sin(angles), -np.cos(angles)], axis=-1)
  near = _NEUTRAL + np.linspace(-0.01, 0.01, 8).reshape(4, 2)
  feet = np.stack([near, far]).astype(np.float32)
  joints, clamped = fast_path.joint_targets_batch(feet, LEGS)
  expected, expected_clamped = fast_path.joint_targets_batch(
    feet.astype(np.float64), LEGS
  )
  np.testing.assert_array_equal(joints, expected)
  assert clamped.dtype == np.bool_
  assert clamped.tolist() == [[False] * 4, [True] * 4]
  np.testing.assert_array_equal(clamped, expected_clamped)


def test_joint_targets_batch_hand_worked_ik():
  # A foot straight below the hip at thigh + shank (leg stretched): hip and
  # knee angle 0, not clamped; twice as far: clamped to the same pose.
  reach = consts.THIGH_LENGTH + consts.SHANK_LENGTH
  feet = np.zeros((2, 4, 2))
  feet[0, :, 1] = -reach
  feet[1, :, 1] = -2.0 * reach
  joints, clamped = fast_path.joint_targets_batch(feet, LEGS)
  np.testing.assert_allclose(joints, 0.0, atol=1e-7)
  assert clamped.tolist() == [[False] * 4, [True] * 4]


def _curve_step(actions, times_s, swing_memory=None):
  interface = interfaces.BezierInterface(LEGS)
  return fast_path.curve_joint_targets_batch(
    actions,
    times_s,
    interface.compiled_step(),
    swing_memory,
  )


def test_curve_step_of_float32_inputs_is_computed_in_float64():
  actions = np.random.default_rng(2).uniform(-1, 1, (3, 12))
  times = np.array([0.0134, 0.2718, 0.5])
  joints, clamped = _curve_step(
    actions.astype(np.float32), times.astype(np.float32)
  )
  expected, expected_clamped = _curve_step(
    actions.astype(np.float32).astype(np.float64),
    times.astype(np.float32).astype(np.float64),
  )
  np.testing.assert_array_equal(joints, expected)
  assert clamped.dtype == np.bool_ and clamped.shape == (3, 4)
  np.testing.assert_array_equal(clamped, expected_clamped)


@pytest.mark.parametrize('strided', ['swing_actions', 'in_swing'])
def test_curve_step_refuses_a_memory_it_cannot_update_in_place(strided):
  swing_actions = np.zeros((1, 4, 12))
  in_swing = np.zeros((1, 4), dtype=bool)
  if strided == 'swing_actions':
    swing_actions = np.zeros((1, 4, 24))[:, :, ::2]
  else:
    in_swing = np.zeros((1, 8), dtype=bool)[:, ::2]
  with pytest.raises(
    ValueError,
    match=(
      r'^swing_actions and in_swing must be C-contiguous \(they are updated '
      r'in place\)\.$'
    ),
  ):
    _curve_step(np.zeros((1, 12)), np.zeros(1), (swing_actions, in_swing))


def test_affine_map_refusal_message():
  with pytest.raises(
    ValueError, match=r'^function is not affine in its input\.$'
  ):
    fast_path.AffineMap.from_function(np.abs, 3)


def test_affine_map_accepts_a_function_affine_on_the_actions_box():
  # Actions lie in [-1, 1]; a clip at the box's faces changes nothing there,
  # so the map is the identity: matrix I, offset 0.
  affine = fast_path.AffineMap.from_function(lambda a: np.clip(a, -1.0, 1.0), 3)
  np.testing.assert_array_equal(affine.matrix, np.eye(3))
  np.testing.assert_array_equal(affine.offset, np.zeros(3))


@pytest.mark.parametrize(
  'function',
  [
    # Off affine by 1e-7 a^2 of values near 1: a relative 1e-7, over the
    # map's 1e-9 (numpy's default 1e-5 would pass it).
    lambda a: a + 1e-7 * a**2,
    # Off by 1e-10 a^2 of values near 0: over the 1e-12 absolute tolerance
    # (numpy's default 1e-8 would pass it).
    lambda a: 1e-10 * a**2,
  ],
)
def test_affine_map_refuses_a_slightly_curved_function(function):
  with pytest.raises(ValueError, match='not affine'):
    fast_path.AffineMap.from_function(function, 3)


def test_affine_map_of_integer_outputs_is_float64():
  # A constant map of integers: zero matrix, offset 1, 2 as float64 (what
  # the compiled kernels take).
  affine = fast_path.AffineMap.from_function(lambda a: np.array([1, 2]), 3)
  assert affine.offset.dtype == np.float64
  np.testing.assert_array_equal(affine.offset, [1.0, 2.0])
  np.testing.assert_array_equal(affine.matrix, np.zeros((2, 3)))
  np.testing.assert_array_equal(affine([5, 6, 7]), [1.0, 2.0])


def test_leg_phase_at_lift_off_is_the_start_of_swing():
  # Duty 0.5, period 1 s: at 0.5 s the cycle is exactly the duty factor, the
  # first instant of swing (phase 1), not the last of stance.
  assert kernels.leg_phase(0.5, 1.0, 0.5, 0.0) == 1.0
  assert kernels.leg_phase(0.25, 1.0, 0.5, 0.0) == 0.5


def test_leg_phase_just_before_zero_wraps_to_the_start_of_stance():
  # -1e-20 % 1.0 rounds to 1.0, which is the next cycle's start: phase 0,
  # not the end of swing.
  assert (-1e-20) % 1.0 == 1.0
  assert kernels.leg_phase(-1e-20, 1.0, 0.5, 0.0) == 0.0


def _kernel_step(offset, times_s, actions, latch, swing_actions, in_swing):
  """curve_joint_targets_kernel for one leg (shift 0, knee sign +1) with a
  zero curve matrix, a 1 s period, duty factor 0.5, thigh 1 m, shank 2 m."""
  joints = np.empty((len(times_s), 2))
  clamped = np.empty((len(times_s), 1), dtype=bool)
  kernels.curve_joint_targets_kernel(
    actions,
    times_s,
    latch,
    swing_actions,
    in_swing,
    joints,
    clamped,
    *kernels.CurveStep(
      matrix=np.zeros((offset.size, actions.shape[1])),
      offset=offset,
      period_s=1.0,
      duty_factor=0.5,
      cycle_shifts=np.array([0.0]),
      knee_signs=np.array([1.0]),
      thigh_length=1.0,
      shank_length=2.0,
    ),
  )
  return joints, clamped


def test_kernels_use_the_given_link_lengths():
  # Thigh 1 m, shank 2 m (not the rat's): a foot 3 m straight below the hip
  # is the stretched leg, in reach (hip and knee 0, not clamped); the rat's
  # own shank could not reach it.
  feet = np.array([[[0.0, -3.0]]])
  joints = np.empty((1, 2))
  clamped = np.empty((1, 1), dtype=bool)
  kernels.joint_targets_kernel(feet, np.array([1.0]), 1.0, 2.0, joints, clamped)
  assert clamped.tolist() == [[False]]
  np.testing.assert_allclose(joints, 0.0, atol=1e-12)
  # The curve step: a zero matrix and a zero stride and depth leave the foot
  # at its base, here (0, -3), at phase 0 (t = 0).
  offset = np.zeros(curve_layout.size(1))
  offset[-1] = -3.0
  joints, clamped = _kernel_step(
    offset,
    np.array([0.0]),
    np.zeros((1, 1)),
    False,
    np.zeros((1, 1, 1)),
    np.zeros((1, 1), dtype=bool),
  )
  assert clamped.tolist() == [[False]]
  np.testing.assert_allclose(joints, 0.0, atol=1e-12)


def test_curve_kernel_latches_a_leg_at_its_lift_off_step():
  # t = 0.5 s of a 1 s period, duty factor 0.5: phase exactly 1.0, the first
  # step of swing (see test_leg_phase_at_lift_off_is_the_start_of_swing);
  # the leg stores this step's action and counts as in swing.
  offset = np.zeros(curve_layout.size(1))
  offset[-1] = -2.0
  swing_actions = np.zeros((1, 1, 1))
  in_swing = np.zeros((1, 1), dtype=bool)
  _kernel_step(
    offset,
    np.array([0.5]),
    np.full((1, 1), 0.25),
    True,
    swing_actions,
    in_swing,
  )
  assert in_swing.tolist() == [[True]]
  assert swing_actions.tolist() == [[[0.25]]]
