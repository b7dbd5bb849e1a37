"""The per-step path equals the direct evaluation."""

import numpy as np
import pytest

from rat_suite.control import fast_path
from rat_suite.control import generators
from rat_suite.control import interfaces
from rat_suite.control import kinematics
from rat_suite.walkers import rat_constants as consts

_NEUTRAL = np.asarray(consts.NEUTRAL_FOOT_POSITION)


def _times():
  return np.concatenate([np.arange(0, 400) * 0.002, [3.1234, 0.8, 1e4]])


@pytest.mark.parametrize('convention', generators.CONVENTIONS)
@pytest.mark.parametrize('continuity', generators.CONTINUITY_OPTIONS)
def test_bezier_fast_path_equals_direct(convention, continuity):
  interface = interfaces.BezierInterface(
    convention=convention, continuity=continuity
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
      direct_joints = kinematics.inverse_kinematics_batch(direct_feet)
      joints, clamped = interface.joint_targets_and_clamped(action, time_s)
      np.testing.assert_allclose(
        joints, direct_joints.angles.ravel(), atol=1e-9
      )
      np.testing.assert_array_equal(clamped, direct_joints.clamped)


def test_rahme_fast_path_equals_direct():
  interface = interfaces.RahmeInterface()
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
