"""Planar leg IK / FK: round trips, both branches, clamping, conventions."""

import math

import numpy as np
import pytest

from rat_suite.control import kinematics
from rat_suite.walkers import rat_constants as consts

L1, L2 = consts.THIGH_LENGTH, consts.SHANK_LENGTH
INNER, OUTER = abs(L1 - L2), L1 + L2


def _random_reachable(rng, count):
  # Uniform over the annulus, kept off its boundary circles, where acos is
  # ill-conditioned.
  radius = np.sqrt(rng.uniform((INNER + 1e-4) ** 2, (OUTER - 1e-4) ** 2, count))
  angle = rng.uniform(-np.pi, np.pi, count)
  return np.stack([radius * np.sin(angle), -radius * np.cos(angle)], axis=-1)


def test_forward_kinematics_hand_worked():
  # Straight leg hanging down; thigh forward and shank down; knee at 90 deg.
  np.testing.assert_allclose(
    kinematics.forward_kinematics([0.0, 0.0]), [0.0, -OUTER], atol=1e-15
  )
  np.testing.assert_allclose(
    kinematics.forward_kinematics([math.pi / 2, -math.pi / 2]),
    [L1, -L2],
    atol=1e-15,
  )
  np.testing.assert_allclose(
    kinematics.forward_kinematics([0.0, math.pi / 2]), [L2, -L1], atol=1e-15
  )


@pytest.mark.parametrize('knee_sign', [1.0, -1.0])
def test_ik_then_fk_returns_the_target(knee_sign):
  targets = _random_reachable(np.random.default_rng(0), 2000)
  for start in range(0, len(targets), 4):
    legs = targets[start : start + 4]
    solution = kinematics.inverse_kinematics(legs, [knee_sign] * 4)
    assert not solution.clamped.any()
    np.testing.assert_allclose(
      kinematics.forward_kinematics(solution.angles), legs, atol=1e-9
    )
    knees = solution.angles[:, 1]
    assert np.all(knees * knee_sign >= 0)


def test_rat_branches_fore_knee_positive_hind_negative():
  solution = kinematics.inverse_kinematics(consts.NEUTRAL_FOOT_POSITION)
  assert np.all(solution.angles[:2, 1] > 0)
  assert np.all(solution.angles[2:, 1] < 0)
  # Fore knee points backward, hind knee forward.
  knees = kinematics.knee_positions(solution.angles)
  assert np.all(knees[:2, 0] < 0) and np.all(knees[2:, 0] > 0)


def test_batch_equals_scalar():
  rng = np.random.default_rng(1)
  targets = rng.uniform(-0.08, 0.08, size=(250, 4, 2))
  batch = kinematics.inverse_kinematics_batch(targets, consts.KNEE_SIGN)
  for index in range(len(targets)):
    single = kinematics.inverse_kinematics(targets[index])
    np.testing.assert_allclose(batch.angles[index], single.angles, atol=1e-12)
    np.testing.assert_array_equal(batch.clamped[index], single.clamped)


@pytest.mark.parametrize(
  'target',
  [
    (0.1, -0.1),
    (0.0, -0.2),
    (0.5, 0.3),
    (-0.001, 0.0005),
    (0.0, 0.0),
    (1e300, -1e300),
    (0.0, -0.002),
  ],
)
def test_unreachable_targets_clamp_onto_the_boundary(target):
  solution = kinematics.inverse_kinematics(np.array([target] * 4))
  assert np.all(np.isfinite(solution.angles))
  assert solution.clamped.all()
  feet = kinematics.forward_kinematics(solution.angles)
  radius = np.hypot(feet[:, 0], feet[:, 1])
  expected = OUTER if math.hypot(*target) > OUTER else INNER
  np.testing.assert_allclose(radius, expected, atol=1e-9)
  if target != (0.0, 0.0):
    # The direction from the hip is kept.
    direction = np.array(target) / math.hypot(*target)
    np.testing.assert_allclose(
      feet / radius[:, None], np.tile(direction, (4, 1)), atol=1e-6
    )
  else:
    np.testing.assert_allclose(feet, [[0.0, -INNER]] * 4, atol=1e-9)


def test_clamp_to_workspace_keeps_reachable_targets():
  targets = _random_reachable(np.random.default_rng(2), 100)
  clamped, moved = kinematics.clamp_to_workspace(targets)
  np.testing.assert_array_equal(clamped, targets)
  assert not moved.any()


def test_clip_to_joint_ranges():
  clipped = kinematics.clip_to_joint_ranges(np.full(8, 3.0))
  np.testing.assert_array_equal(clipped, [r[1] for r in consts.JOINT_RANGES])
  clipped = kinematics.clip_to_joint_ranges(np.full(8, -3.0))
  np.testing.assert_array_equal(clipped, [r[0] for r in consts.JOINT_RANGES])


def test_bad_inputs_raise():
  with pytest.raises(ValueError, match='shape'):
    kinematics.inverse_kinematics(np.zeros(8))
  with pytest.raises(ValueError, match='knee sign'):
    kinematics.inverse_kinematics(np.zeros((4, 2)), [1.0, 1.0])
  with pytest.raises(ValueError, match='positive'):
    kinematics.workspace_radii(0.0, 0.03)
