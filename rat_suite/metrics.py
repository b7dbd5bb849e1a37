"""Episode metrics of the paper's evaluation (Tables IV-VI), as pure functions.

The paper names its measures but does not define them, and its code computed
only the final forward distance and the accelerometer std. The definitions
used here, everywhere in rat_suite (training logs, evaluation, benchmarks):

- advance distance: the torso's displacement along the goal direction from
  the start of the episode to its end, in metres;
- maximum advance: the largest such displacement reached during the episode
  (the "maximum distance of advance" of Table V and Fig. 5);
- maximum lateral offset: the largest distance of the torso from the straight
  line through its start along the goal direction (Table VI);
- fell: the episode ended because the rat fell (tipped past the task's
  limit or trunk on the ground; see `rat_suite.tasks.falls`);
- accelerometer std: the standard deviation over the episode of each axis of
  the IMU's accelerometer, in m/s^2, in the IMU's frame (Table VI);
- maximum climb: the largest rise of the torso above its starting height, in
  metres (a stand-in for Table V's undefined "height clearance").
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class EpisodeMetrics:
  """What one episode achieved; see the module docstring for definitions."""
  advance_distance: float
  max_advance: float
  max_lateral_offset: float
  fell: bool
  steps: int
  duration_s: float
  accelerometer_std: tuple[float, float, float]
  max_climb: float

  @property
  def mean_forward_speed(self) -> float:
    return self.advance_distance / self.duration_s if self.duration_s else 0.0

  def as_dict(self) -> dict:
    out = dataclasses.asdict(self)
    out['accelerometer_std'] = list(self.accelerometer_std)
    out['mean_forward_speed'] = self.mean_forward_speed
    return out


def progress_along(positions_xy: np.ndarray,
                   goal_direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """Displacements from the first position along and across the goal.

  Args:
    positions_xy: (T, 2) torso positions, the first at the episode's start.
    goal_direction: (2,) unit vector.

  Returns:
    (along, across), each (T,): signed distance along the goal direction and
    signed distance to its left.
  """
  positions_xy = np.asarray(positions_xy, dtype=np.float64)
  if positions_xy.ndim != 2 or positions_xy.shape[1] != 2 or not len(
      positions_xy):
    raise ValueError('positions_xy must have shape (T >= 1, 2), got '
                     f'{positions_xy.shape}.')
  u = np.asarray(goal_direction, dtype=np.float64)
  left = np.array([-u[1], u[0]])
  delta = positions_xy - positions_xy[0]
  return delta @ u, delta @ left


def episode_metrics(positions_xy: np.ndarray, heights: np.ndarray,
                    accelerations: np.ndarray, goal_direction: np.ndarray,
                    fell: bool, control_timestep: float) -> EpisodeMetrics:
  """Metrics of one episode from its recorded trajectory.

  Args:
    positions_xy: (T + 1, 2) torso (x, y) at the start and after each step.
    heights: (T + 1,) torso heights at the same instants.
    accelerations: (T, 3) accelerometer readings after each step.
    goal_direction: (2,) unit vector u_dir.
    fell: Whether the episode ended in a fall.
    control_timestep: Seconds per step.
  """
  along, across = progress_along(positions_xy, goal_direction)
  steps = len(along) - 1
  accelerations = np.asarray(accelerations, dtype=np.float64).reshape(-1, 3)
  accel_std = (tuple(float(s) for s in accelerations.std(axis=0))
               if len(accelerations) else (0.0, 0.0, 0.0))
  heights = np.asarray(heights, dtype=np.float64)
  return EpisodeMetrics(
      advance_distance=float(along[-1]),
      max_advance=float(along.max()),
      max_lateral_offset=float(np.abs(across).max()),
      fell=bool(fell),
      steps=steps,
      duration_s=steps * control_timestep,
      accelerometer_std=accel_std,
      max_climb=float(max(0.0, (heights - heights[0]).max())))
