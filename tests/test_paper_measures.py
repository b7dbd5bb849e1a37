"""Table IV's deviation and Table V's obstacle clearance on hand-built cases."""

import math

import numpy as np
import pytest

from rat_suite import metrics


def _path(points):
  points = np.asarray(points, dtype=np.float64)
  return metrics.progress_along(points, np.array([1.0, 0.0]))


def test_a_straight_walk_and_a_gentle_drift_do_not_deviate():
  assert not metrics.deviated(*_path([[0, 0], [1, 0.05], [2, 0.1]]))
  # 20 degrees off for 2 m: 0.73 m to the side, inside the 30 degree wedge.
  angle = math.radians(20)
  drift = [[d * math.cos(angle), d * math.sin(angle)] for d in (0, 1, 2)]
  assert not metrics.deviated(*_path(drift))
  # Little sideways motion at the start is tolerated: inside 0.2 m.
  assert not metrics.deviated(*_path([[0, 0], [0.05, 0.15], [1, 0.2]]))


def test_turning_across_the_path_or_backing_away_deviates():
  # 0.3 m ahead, then 0.5 m to the left: 59 degrees off the goal line.
  assert metrics.deviated(*_path([[0, 0], [0.3, 0], [0.3, 0.5]]))
  # Behind the start and 0.25 m to the side.
  assert metrics.deviated(*_path([[0, 0], [-0.1, -0.25]]))
  # 35 degrees off at 1 m: outside the wedge and past the lateral limit.
  assert metrics.deviated(*_path([[0, 0], [1, 0.7]]))
  # The limits are parameters.
  assert not metrics.deviated(*_path([[0, 0], [1, 0.7]]), angle_limit_deg=40)
  assert not metrics.deviated(*_path([[0, 0], [0.3, 0.5]]), lateral_limit=0.6)


def test_episode_metrics_report_deviation():
  def episode(points):
    points = np.asarray(points, dtype=np.float64)
    return metrics.episode_metrics(
      points,
      heights=np.full(len(points), 0.05),
      accelerations=np.zeros((len(points) - 1, 3)),
      goal_direction=np.array([1.0, 0.0]),
      fell=False,
      control_timestep=0.1,
    )

  assert not episode([[0, 0], [0.5, 0], [1.0, 0.1]]).deviated
  turned = episode([[0, 0], [0.2, 0.1], [0.2, 0.6]])
  assert turned.deviated and turned.as_dict()['deviated'] is True


def test_clearance_of_a_foot_stepping_over_a_plank():
  # One foot, 1 cm plank between x = 0.2 and 0.3; the foot's lowest point
  # (x, height) and whether it touches, step by step.
  steps = [  # x, foot height, touching
    (0.10, 0.000, True),  # stance on the floor
    (0.15, 0.030, False),  # swinging high over the floor: not counted
    (0.22, 0.025, False),  # over the plank: 0.015 above it
    (0.26, 0.018, False),  # over the plank: 0.008
    (0.28, 0.010, True),  # standing on the plank: not counted
    (0.35, 0.012, False),  # past the plank, over the floor
  ]
  x = np.array([s[0] for s in steps])
  feet = np.array([[s[1]] for s in steps])
  touching = np.array([[s[2]] for s in steps])
  ground = np.where((x >= 0.2) & (x <= 0.3), 0.01, 0.0)[:, None]
  clearances = metrics.obstacle_clearances(feet, ground, touching)
  np.testing.assert_allclose(
    clearances[:, 0], [np.nan, np.nan, 0.015, 0.008, np.nan, np.nan]
  )
  assert metrics.max_obstacle_clearance(feet, ground, touching) == (
    pytest.approx(0.015)
  )


def test_clearance_over_a_slope_and_on_flat():
  # Two feet over a hill whose height under each foot is known.
  feet = np.array([[0.05, 0.02], [0.06, 0.03]])
  ground = np.array([[0.04, 0.0], [0.02, 0.001]])  # Foot 2: floor (1 mm).
  touching = np.zeros((2, 2), dtype=bool)
  assert metrics.max_obstacle_clearance(feet, ground, touching) == (
    pytest.approx(0.04)
  )
  # No obstacle under any foot (flat): undefined, not 0.
  assert math.isnan(
    metrics.max_obstacle_clearance(feet, np.zeros((2, 2)), touching)
  )
  # A raised floor is no obstacle.
  assert math.isnan(
    metrics.max_obstacle_clearance(
      feet + 0.1, np.full((2, 2), 0.1), touching, floor_height=0.1
    )
  )
  with pytest.raises(ValueError, match='same shape'):
    metrics.obstacle_clearances(feet, ground, touching[:1])
