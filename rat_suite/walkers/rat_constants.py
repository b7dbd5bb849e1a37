"""Constants of the rat model in one place: names, leg geometry, joint ranges,
servos.

Everything that more than one module needs to know about the rat (the MJCF,
the task, the export, the tests) is read from here, so that a change of leg
length or joint range is made once; the controller, which imports no walker,
gets the legs as `LEG_GEOMETRY`.

Coordinates of the leg plane (used by the trajectory generators and the IK):
x points forward, y points up, both relative to the hip joint. Joint angles:
the hip angle is measured from straight down, positive swings the foot forward;
the knee angle is the shank's angle relative to the thigh, positive rotates the
shank forward (the knee then points backward).
"""

import dataclasses
import math
from typing import Final

from rat_suite.control import geometry

LEG_NAMES: Final = ('fl', 'fr', 'rl', 'rr')
"""Legs in the paper's order [FL, FR, RL, RR] (front/rear, left/right)."""

ACTUATOR_NAMES: Final = tuple(
  f'{leg}_{joint}' for leg in LEG_NAMES for joint in ('hip', 'knee')
)
"""The 8 leg servos, ordered leg by leg, hip before knee."""

THIGH_LENGTH: Final = 0.031
"""Hip to knee, in metres (NeRmo: 0.031 m)."""

SHANK_LENGTH: Final = 0.035
"""Knee to foot centre, in metres (NeRmo: 0.035 m)."""

FOOT_RADIUS: Final = 0.004
"""Radius of the spherical foot, in metres."""

KNEE_SIGN: Final = (1.0, 1.0, -1.0, -1.0)
"""Sign of the knee angle in each leg's working posture: the fore legs bend
with the elbow pointing backward (positive knee angle), the hind legs with the
knee pointing forward (negative), as in the rat."""

NEUTRAL_FOOT_POSITION: Final = (
  (0.0, -0.045),
  (0.0, -0.045),
  (0.0, -0.050),
  (0.0, -0.050),
)
"""Neutral foot target (x, y) of each leg relative to its hip, in metres, as
in the paper's code: 0.045 m below the hip for the fore legs, 0.05 m for the
hind legs. Trajectory generators add their offsets to these points."""

HIP_RANGE: Final = (-1.6, 1.6)
"""Hip joint range in radians (all legs)."""

KNEE_RANGES: Final = ((0.0, 2.7), (0.0, 2.7), (-2.7, 0.0), (-2.7, 0.0))
"""Knee joint range in radians of each leg (see KNEE_SIGN)."""

JOINT_RANGES: Final = tuple(
  rng for knee in KNEE_RANGES for rng in (HIP_RANGE, knee)
)
"""(min, max) of each of the 8 servos in ACTUATOR_NAMES order."""

HIP_POSITIONS: Final = (
  (0.060, 0.036, 0.0),
  (0.060, -0.036, 0.0),
  (-0.060, 0.042, 0.005),
  (-0.060, -0.042, 0.005),
)
"""Hip joint positions in the torso frame (x forward, y left, z up), metres:
0.12 m front to rear, 0.072 m (front) and 0.084 m (rear) side to side. The
hind hips sit 5 mm higher so that the torso is level when the feet stand at
their neutral depths (0.045 m fore, 0.05 m hind)."""

LEG_GEOMETRY: Final = geometry.LegGeometry(
  leg_names=LEG_NAMES,
  thigh_length=THIGH_LENGTH,
  shank_length=SHANK_LENGTH,
  knee_signs=KNEE_SIGN,
  neutral_foot_positions=NEUTRAL_FOOT_POSITION,
  joint_ranges=JOINT_RANGES,
)
"""The rat's legs as the controller takes them (`rat_suite.control`, which
imports no walker): handed to `interfaces.make_interface` by whoever builds
an action interface for the rat."""

IMU_SITE: Final = 'imu'
FOOT_SITES: Final = tuple(f'{leg}_foot_touch' for leg in LEG_NAMES)
TORSO_BODY: Final = 'torso'


GEAR_NAMES: Final = tuple(f'{name}_gear' for name in ACTUATOR_NAMES)
"""The 8 gear-train actuators (no control of their own), one per servo, in
ACTUATOR_NAMES order: the servo's resistance to being back-driven."""


@dataclasses.dataclass(frozen=True)
class ServoSpec:
  """What the 8 leg servos can do; see `Rat(servo=...)`.

  A position servo here is a proportional torque `gain * (target - angle)`,
  clipped at `force_limit`, less a damping `force_limit / max_speed` times the
  joint's speed: the straight torque-speed line of the DC motor inside, which
  gives the full torque at stall and none at `max_speed`.

  Past the no-load speed a load drives the motor, which then brakes as a
  generator. The gear train passes power through with efficiency `eta` in
  either direction, so the braking felt at the shaft is the motor's divided
  by `eta` twice over the forward rating: past `max_speed` the torque-speed
  line is `1 / eta**2` times as steep (`backdrive_damping` added to the line's
  slope). Below the no-load speed nothing changes, so stall torque, no-load
  speed and the step response keep their ratings.

  Attributes:
    gain: Position gain kp in N m/rad (of the fore legs' servos too when
      `hind_gain` is given).
    force_limit: Stall torque in N m.
    max_speed: No-load speed in rad/s; None leaves the joints' own damping
      (`damping`) and so no speed limit of the servo's own.
    damping: Joint damping in N m s/rad when `max_speed` is None.
    gear_efficiency: The gear train's efficiency eta in (0, 1]; 1 (or no
      `max_speed`) models no back-drive resistance.
    hind_gain: Position gain of the hind legs' servos; None: `gain`.
  """

  gain: float
  force_limit: float
  max_speed: float | None
  damping: float | None = None
  gear_efficiency: float = 1.0
  hind_gain: float | None = None

  def gain_of(self, fore: bool) -> float:
    """kp of a fore (True) or hind (False) leg's servo."""
    if fore or self.hind_gain is None:
      return self.gain
    return self.hind_gain

  def __post_init__(self):
    if self.hind_gain is not None and not (
      math.isfinite(self.hind_gain) and self.hind_gain > 0
    ):
      raise ValueError(
        f'hind_gain must be None or a positive number, got {self.hind_gain!r}.'
      )
    if not 0.0 < self.gear_efficiency <= 1.0:
      raise ValueError(
        f'gear_efficiency must be in (0, 1], got {self.gear_efficiency!r}.'
      )

  @property
  def motor_damping(self) -> float | None:
    """Slope of the motor's torque-speed line, N m s/rad: stall torque over
    no-load speed; `damping` when `max_speed` is None."""
    if self.max_speed is None:
      return self.damping
    return self.force_limit / self.max_speed

  @property
  def backdrive_damping(self) -> float:
    """Extra slope past the no-load speed, N m s/rad: the motor's slope
    times (1 / eta**2 - 1). 0 without a no-load speed."""
    if self.max_speed is None:
      return 0.0
    return (
      self.force_limit / self.max_speed * (1.0 / self.gear_efficiency**2 - 1.0)
    )

  @property
  def joint_damping(self) -> float | None:
    """Damping of each servo joint, N m s/rad: the motor's line plus the
    back-drive slope, which the gear actuator cancels below the no-load
    speed; None when neither `max_speed` nor `damping` is given."""
    motor = self.motor_damping
    if motor is None:
      return None
    return motor + self.backdrive_damping

  @property
  def gear_torque_limit(self) -> float:
    """Where the gear actuator's cancelling torque saturates, N m: the
    back-drive slope times the no-load speed, so that the extra slope starts
    exactly at `max_speed`."""
    if self.max_speed is None:
      return 0.0
    return self.backdrive_damping * self.max_speed


NERMO_GEAR_EFFICIENCY: Final = 0.9**4
"""Four spur stages of plastic gears at 0.9 each (0.656): micro servos carry
4 to 5 stages; 0.95 a stage is the usual estimate for metal spur gears and
plastic ones run lower. No measured efficiency of NeRmo's servos is
published (docs/twin.md)."""

NERMO_SERVO: Final = ServoSpec(
  gain=2.0,
  force_limit=0.16,
  max_speed=6.5,
  gear_efficiency=NERMO_GEAR_EFFICIENCY,
)
"""NeRmo's micro servos: about 0.16 N m at stall and 6.5 rad/s without load
(0.16 s per 60 degrees). kp 2 N m/rad reaches the full torque 4.6 degrees
from the target, as a hobby servo's narrow proportional band does."""

IDEAL_SERVO: Final = ServoSpec(
  gain=2.0, force_limit=0.3, max_speed=None, damping=0.02
)
"""A servo of 0.3 N m with no speed limit of its own: only the gearbox
damping of 0.02 N m s/rad slows a free leg (its speed: docs/twin.md). The
closest match to the authors' twin, whose servos are stiff (kp 200 to 300),
limited to 0.4 N m and not limited in speed."""

AUTHORS_SERVO: Final = ServoSpec(
  gain=300.0,
  hind_gain=200.0,
  force_limit=0.4,
  max_speed=None,
  damping=0.01,
)
"""The paper's own model (its authors' public code, ../shared notes): position
servos of kp 300 N m/rad on the fore legs and 200 on the hind, clipped at
0.4 N m, joint damping 0.01 N m s/rad, no speed limit and no gear train. Its
contact solver ran 5 noslip iterations, an arena setting
(`RatArena(noslip_iterations=5)`): the methods that train on this servo set
both (`experiments.methods`' 'ours_authors_servo')."""

SERVOS: Final = {
  'nermo': NERMO_SERVO,
  'ideal': IDEAL_SERVO,
  'authors': AUTHORS_SERVO,
}
"""Named servo models, for `Rat(servo=name)`; 'nermo' is the default."""
