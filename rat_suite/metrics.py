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
- fell: the rat fell at some step of the episode (tipped past the task's
  limit or stuck low; see `rat_suite.tasks.falls`), whether or not the
  episode ended there: the one meaning of "fell" of every result (the
  composer task's `Locomotion.fell`);
- accelerometer std: the standard deviation over the episode of each axis of
  the IMU's accelerometer, in m/s^2, in the IMU's frame (Table VI);
- maximum climb: the largest rise of the torso above its starting height, in
  metres (kept for old reports; it mostly measures the terrain, so Table V
  uses the obstacle clearance below instead);
- deviated (Table IV's "deviation"): at some step the torso is more than
  `DEVIATION_LATERAL_LIMIT` (0.2 m) to the side of the straight line through
  its start along the goal, and farther to the side than tan(30 deg) times
  its advance so far (`DEVIATION_ANGLE_DEG`): it has left a 30 degree wedge
  around the goal line and is well off it. A rat that drifts 20 degrees
  while walking 2 m has not deviated; one that turns to walk across the path,
  or backs off sideways, has. A fall takes precedence in the tables.
- maximum obstacle clearance (Table V's "maximum height clearance over
  obstacles", `max_obstacle_clearance`): the largest height of a swinging
  foot's lowest point above the terrain directly under it (the arena's
  `ground_height` at the foot's (x, y)), over the steps at which the ground
  under that foot is an obstacle (more than `OBSTACLE_MIN_HEIGHT`, 2 mm,
  above the floor) and the foot touches nothing; in metres. A foot that
  lifts high while over the floor does not count, and nor does one standing
  on the obstacle (it touches it). Undefined (nan) when no foot swung over an
  obstacle: the flat and random scenes in Table V ("-").

Gait realism (`gait_realism`): whether a real NeRmo could make the gait.

- peak joint speed: the largest |joint speed| of any of the 8 servos, in
  rad/s, and its ratio to the servo's no-load speed (over 1: faster than the
  servo turns by itself; a landing that pushes a joint the way its servo
  drives it can do that for a few steps, so the 99th percentile over steps of
  the fastest joint's speed is given too);
- dominant frequency: the frequency, in Hz, of the largest peak of the
  joints' summed power spectra (each angle trace less its mean, zero-padded
  to 16 times its length, so read to 1 / (16 duration)); a trot is 0.7 to
  1.5 Hz, a vibrating hop 5 to 20 Hz;
- airborne fraction: the share of steps with no foot touching anything
  (every touch reading at or below the threshold, 0 N by default);
- foot slip: the horizontal distance each foot moves between consecutive
  steps at which it is loaded at both, summed over the episode, in metres
  (the mean of the 4 feet; each foot's as well);
- mechanical energy: sum over steps and servos of |tau * omega| dt, in J,
  with tau the servo's shaft torque (`shaft_torques`): negative work costs
  as much as positive, as servos do not recover it; mean power is energy /
  duration, in W;
- cost of transport: mechanical energy / (m g distance), dimensionless; inf
  when the rat did not advance.
"""

import dataclasses
import math

import numpy as np

from rat_suite.common import fixed_order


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
  gait: 'GaitRealism | None' = None
  deviated: bool = False

  @property
  def mean_forward_speed(self) -> float:
    return self.advance_distance / self.duration_s if self.duration_s else 0.0

  def as_dict(self) -> dict:
    out = dataclasses.asdict(self)
    out['accelerometer_std'] = list(self.accelerometer_std)
    if self.gait is None:
      del out['gait']  # Reports without the gait look as they always did.
    out['mean_forward_speed'] = self.mean_forward_speed
    return out


def progress_along(
  positions_xy: np.ndarray, goal_direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
  """Displacements from the first position along and across the goal.

  Args:
    positions_xy: (T, 2) torso positions, the first at the episode's start.
    goal_direction: (2,) unit vector.

  Returns:
    (along, across), each (T,): signed distance along the goal direction and
    signed distance to its left.
  """
  positions_xy = np.asarray(positions_xy, dtype=np.float64)
  if (
    positions_xy.ndim != 2
    or positions_xy.shape[1] != 2
    or not len(positions_xy)
  ):
    raise ValueError(
      f'positions_xy must have shape (T >= 1, 2), got {positions_xy.shape}.'
    )
  u = np.asarray(goal_direction, dtype=np.float64)
  left = np.array([-u[1], u[0]])
  delta = positions_xy - positions_xy[0]
  # Fixed-order products, not BLAS's (`common.fixed_order`).
  return fixed_order.matmul(delta, u), fixed_order.matmul(delta, left)


def episode_metrics(
  positions_xy: np.ndarray,
  heights: np.ndarray,
  accelerations: np.ndarray,
  goal_direction: np.ndarray,
  fell: bool,
  control_timestep: float,
) -> EpisodeMetrics:
  """Metrics of one episode from its recorded trajectory.

  Args:
    positions_xy: (T + 1, 2) torso (x, y) at the start and after each step.
    heights: (T + 1,) torso heights at the same instants.
    accelerations: (T, 3) accelerometer readings after each step.
    goal_direction: (2,) unit vector u_dir.
    fell: Whether the rat fell at some step of the episode.
    control_timestep: Seconds per step.
  """
  along, across = progress_along(positions_xy, goal_direction)
  steps = len(along) - 1
  accelerations = np.asarray(accelerations, dtype=np.float64).reshape(-1, 3)
  accel_std = (0.0, 0.0, 0.0)
  if len(accelerations):
    std_x, std_y, std_z = accelerations.std(axis=0)
    accel_std = (float(std_x), float(std_y), float(std_z))
  heights = np.asarray(heights, dtype=np.float64)
  return EpisodeMetrics(
    advance_distance=float(along[-1]),
    max_advance=float(along.max()),
    max_lateral_offset=float(np.abs(across).max()),
    fell=bool(fell),
    steps=steps,
    duration_s=steps * control_timestep,
    accelerometer_std=accel_std,
    max_climb=float(max(0.0, (heights - heights[0]).max())),
    deviated=deviated(along, across),
  )


DEVIATION_LATERAL_LIMIT = 0.2
"""Metres to the side of the goal line beyond which a rat may have deviated:
half the obstacles' default 1 m width minus the rat's own half width and a
margin."""

DEVIATION_ANGLE_DEG = 30.0
"""Degrees off the goal direction, seen from the start, beyond which a rat
past the lateral limit has deviated."""


def deviated(
  along: np.ndarray,
  across: np.ndarray,
  lateral_limit: float = DEVIATION_LATERAL_LIMIT,
  angle_limit_deg: float = DEVIATION_ANGLE_DEG,
) -> bool:
  """Whether the rat left the goal's course (Table IV's "deviation").

  Args:
    along: (T,) displacement along the goal direction at each step (see
      `progress_along`).
    across: (T,) displacement to the side at the same steps.
    lateral_limit: Metres to the side that are always tolerated.
    angle_limit_deg: A point more than this many degrees off the goal
      direction, seen from the start, and beyond `lateral_limit`, deviates.

  Returns:
    True when some step is both beyond `lateral_limit` and outside the
    wedge of half-angle `angle_limit_deg` around the goal line; a step
    behind the start is outside the wedge.
  """
  along = np.asarray(along, dtype=np.float64)
  side = np.abs(np.asarray(across, dtype=np.float64))
  if along.shape != side.shape:
    raise ValueError(f'along {along.shape} and across {side.shape} differ.')
  wedge = math.tan(math.radians(angle_limit_deg)) * np.maximum(along, 0.0)
  return bool(np.any((side > lateral_limit) & (side > wedge)))


OBSTACLE_MIN_HEIGHT = 0.002
"""Metres above the floor at which the ground under a foot is an obstacle:
above the floor's own numerical noise, below the lowest obstacle (1 cm)."""


def obstacle_clearances(
  foot_heights: np.ndarray,
  ground_heights: np.ndarray,
  foot_touching: np.ndarray,
  floor_height: float = 0.0,
  obstacle_min_height: float = OBSTACLE_MIN_HEIGHT,
) -> np.ndarray:
  """(T, F) clearance of each swinging foot over an obstacle; nan elsewhere.

  Args:
    foot_heights: (T, F) height of each foot's lowest point (its sphere's
      centre less its radius), metres.
    ground_heights: (T, F) height of the terrain directly under each foot.
    foot_touching: (T, F) bool, whether each foot touches anything.
    floor_height: Height of the floor the obstacles stand on.
    obstacle_min_height: Ground more than this above the floor is obstacle.

  Returns:
    foot height - ground height where the foot is off everything over an
    obstacle, nan at the other (step, foot) pairs.
  """
  feet = _trace(foot_heights, 'foot_heights')
  ground = _trace(ground_heights, 'ground_heights', feet.shape[1])
  touching = np.asarray(foot_touching, dtype=bool)
  if ground.shape != feet.shape or touching.shape != feet.shape:
    raise ValueError(
      f'foot_heights {feet.shape}, ground_heights '
      f'{ground.shape} and foot_touching {touching.shape} '
      'must have the same shape.'
    )
  counted = ~touching & (ground > floor_height + obstacle_min_height)
  return np.where(counted, feet - ground, np.nan)


def max_obstacle_clearance(
  foot_heights: np.ndarray,
  ground_heights: np.ndarray,
  foot_touching: np.ndarray,
  floor_height: float = 0.0,
  obstacle_min_height: float = OBSTACLE_MIN_HEIGHT,
) -> float:
  """Table V's maximum height clearance over obstacles, metres.

  The largest value of `obstacle_clearances` (see the module docstring);
  nan when no foot swung over an obstacle.
  """
  clearances = obstacle_clearances(
    foot_heights,
    ground_heights,
    foot_touching,
    floor_height,
    obstacle_min_height,
  )
  if not np.any(np.isfinite(clearances)):
    return float('nan')
  return float(np.nanmax(clearances))


GRAVITY = 9.81
"""m/s^2, for the cost of transport."""

_FFT_PADDING = 16


@dataclasses.dataclass(frozen=True)
class GaitRealism:
  """How real one episode's gait is; see the module docstring."""

  peak_joint_speed: float
  peak_speed_ratio: float
  peak_joint_speeds: tuple[float, ...]
  joint_speed_p99: float
  dominant_frequency_hz: float
  airborne_fraction: float
  foot_slip_m: float
  foot_slip_per_foot: tuple[float, ...]
  mechanical_energy_j: float
  mean_power_w: float
  cost_of_transport: float

  def as_dict(self) -> dict:
    return dataclasses.asdict(self)


def _trace(
  values, name: str, width: int | None = None, ndim: int = 2
) -> np.ndarray:
  values = np.asarray(values, dtype=np.float64)
  if values.ndim != ndim or (width is not None and values.shape[1] != width):
    want = (
      '(T, ' + (str(width) if width else 'n') + (', 3)' if ndim == 3 else ')')
    )
    raise ValueError(f'{name} must have shape {want}, got {values.shape}.')
  return values


def peak_joint_speeds(joint_velocities: np.ndarray) -> np.ndarray:
  """(n,) largest |speed| of each joint over the episode, rad/s.

  Args:
    joint_velocities: (T, n) joint speeds after each step.
  """
  velocities = _trace(joint_velocities, 'joint_velocities')
  if not len(velocities):
    return np.zeros(velocities.shape[1])
  return np.abs(velocities).max(axis=0)


def fastest_joint_speed_p99(joint_velocities: np.ndarray) -> float:
  """The 99th percentile over steps of the fastest joint's |speed|, rad/s
  (0 for no steps): a landing spike moves the peak, not this.

  Args:
    joint_velocities: (T, n) joint speeds after each step.
  """
  velocities = _trace(joint_velocities, 'joint_velocities')
  if not len(velocities):
    return 0.0
  return float(np.percentile(np.abs(velocities).max(axis=1), 99))


def dominant_frequency(joint_angles: np.ndarray, dt: float) -> float:
  """Frequency in Hz of the strongest oscillation of the joints.

  The peak of the power spectra of the angle traces (each less its mean),
  summed over the joints; 0 when nothing moves or the trace is too short.

  Args:
    joint_angles: (T, n) joint angles after each step.
    dt: Seconds between rows.
  """
  angles = _trace(joint_angles, 'joint_angles')
  if len(angles) < 4:
    return 0.0
  centred = angles - angles.mean(axis=0)
  # Below a nanoradian the traces are still: what is left is rounding.
  if not np.abs(centred).max() > 1e-9:
    return 0.0
  # Zero-padded 16 times: the peak is found to 1/16 of the bin width
  # 1 / duration, so that a 0.8 s gait cycle reads 1.25 Hz, not 1.2 or 1.3.
  size = _FFT_PADDING * len(angles)
  power = (np.abs(np.fft.rfft(centred, n=size, axis=0)) ** 2).sum(axis=1)
  power[0] = 0.0  # The mean is gone; a drift is no cycle.
  return float(np.fft.rfftfreq(size, dt)[int(np.argmax(power))])


def feet_down(foot_touch: np.ndarray, threshold: float = 0.0) -> np.ndarray:
  """(T, 4) bool: each foot's touch reading above `threshold` (N)."""
  return _trace(foot_touch, 'foot_touch', 4) > threshold


def airborne_fraction(foot_touch: np.ndarray, threshold: float = 0.0) -> float:
  """Share of steps with no foot down.

  Args:
    foot_touch: (T, 4) touch readings (normal force, N) after each step.
    threshold: A foot is down above this reading.
  """
  down = feet_down(foot_touch, threshold)
  if not len(down):
    return 0.0
  return float(np.mean(~down.any(axis=1)))


def foot_slip(
  foot_positions: np.ndarray, foot_touch: np.ndarray, threshold: float = 0.0
) -> np.ndarray:
  """(4,) horizontal distance each foot moved while loaded, metres.

  A move between two consecutive rows counts when the foot is down at both:
  a stance foot that does not slide moves 0, one lifting off or landing in
  between is not yet, or no longer, loaded.

  Args:
    foot_positions: (T, 4, 3) world positions of the feet after each step.
    foot_touch: (T, 4) touch readings at the same steps.
    threshold: A foot is down above this reading.
  """
  positions = _trace(foot_positions, 'foot_positions', 4, ndim=3)
  down = feet_down(foot_touch, threshold)
  if len(positions) != len(down):
    raise ValueError(
      f'{len(positions)} foot positions but {len(down)} touch readings.'
    )
  if len(positions) < 2:
    return np.zeros(4)
  moves = np.linalg.norm(np.diff(positions[:, :, :2], axis=0), axis=2)
  loaded = down[1:] & down[:-1]
  return (moves * loaded).sum(axis=0)


def shaft_torques(
  actuator_forces: np.ndarray,
  joint_velocities: np.ndarray,
  joint_damping: np.ndarray,
  gear_slope: np.ndarray | float = 0.0,
  gear_limit: np.ndarray | float = 0.0,
) -> np.ndarray:
  """(T, n) torque at each servo's output shaft, N m.

  The actuator's force less the joint's damping, plus the gear actuator's
  force `clip(gear_slope * speed, -gear_limit, gear_limit)`: in `Rat` the
  damping is the motor's torque-speed line and the gear train's back-drive
  slope, and the gear actuator cancels that slope below the no-load speed;
  all of it is inside the servo (`ServoSpec`).

  Args:
    actuator_forces: (T, n) `data.actuator_force` of the servos.
    joint_velocities: (T, n) their joints' speeds.
    joint_damping: (n,) `model.dof_damping` of their joints.
    gear_slope: (n,) or scalar: the gear actuators' `biasprm[2]` (0 for a
      servo without one).
    gear_limit: (n,) or scalar: the gear actuators' force limit.
  """
  forces = _trace(actuator_forces, 'actuator_forces')
  velocities = _trace(joint_velocities, 'joint_velocities', forces.shape[1])
  limit = np.asarray(gear_limit, dtype=np.float64)
  gear = np.clip(
    np.asarray(gear_slope, dtype=np.float64) * velocities, -limit, limit
  )
  return (
    forces - np.asarray(joint_damping, dtype=np.float64) * velocities + gear
  )


def mechanical_energy(
  joint_torques: np.ndarray, joint_velocities: np.ndarray, dt: float
) -> float:
  """Sum over steps and joints of |tau * omega| dt, in J.

  Args:
    joint_torques: (T, n) servo shaft torques (see `shaft_torques`).
    joint_velocities: (T, n) joint speeds at the same steps.
    dt: Seconds between rows.
  """
  torques = _trace(joint_torques, 'joint_torques')
  velocities = _trace(joint_velocities, 'joint_velocities', torques.shape[1])
  if torques.shape != velocities.shape:
    raise ValueError(
      f'joint_torques {torques.shape} and joint_velocities '
      f'{velocities.shape} differ.'
    )
  return float(np.abs(torques * velocities).sum() * dt)


def cost_of_transport(energy: float, mass: float, distance: float) -> float:
  """energy / (m g distance); inf when `distance` <= 0."""
  if distance <= 0:
    return float('inf')
  return float(energy / (mass * GRAVITY * distance))


def gait_realism(
  joint_angles: np.ndarray,
  joint_velocities: np.ndarray,
  joint_torques: np.ndarray,
  foot_touch: np.ndarray,
  foot_positions: np.ndarray,
  dt: float,
  mass: float,
  distance: float,
  servo_max_speed: float | None,
  touch_threshold: float = 0.0,
) -> GaitRealism:
  """The gait-realism report of one episode, from its traces.

  Args:
    joint_angles: (T, 8) servo joint angles after each step.
    joint_velocities: (T, 8) their speeds.
    joint_torques: (T, 8) their shaft torques (see `shaft_torques`).
    foot_touch: (T, 4) foot touch readings.
    foot_positions: (T, 4, 3) foot world positions.
    dt: Seconds per step (the control timestep).
    mass: The rat's mass in kg (this episode's, if randomised).
    distance: The episode's advance distance in m.
    servo_max_speed: The servos' no-load speed in rad/s (`Rat.servo`); None
      for a servo without one (`'ideal'`): the ratio is then nan.
    touch_threshold: A foot is down above this reading (N).
  """
  speeds = peak_joint_speeds(joint_velocities)
  peak = float(speeds.max()) if len(speeds) else 0.0
  p99 = fastest_joint_speed_p99(joint_velocities)
  slip = foot_slip(foot_positions, foot_touch, touch_threshold)
  energy = mechanical_energy(joint_torques, joint_velocities, dt)
  duration = len(np.asarray(joint_velocities)) * dt
  return GaitRealism(
    peak_joint_speed=peak,
    peak_speed_ratio=(
      peak / servo_max_speed if servo_max_speed else float('nan')
    ),
    peak_joint_speeds=tuple(float(v) for v in speeds),
    joint_speed_p99=p99,
    dominant_frequency_hz=dominant_frequency(joint_angles, dt),
    airborne_fraction=airborne_fraction(foot_touch, touch_threshold),
    foot_slip_m=float(slip.mean()),
    foot_slip_per_foot=tuple(float(v) for v in slip),
    mechanical_energy_j=energy,
    mean_power_w=energy / duration if duration else 0.0,
    cost_of_transport=cost_of_transport(energy, mass, distance),
  )
