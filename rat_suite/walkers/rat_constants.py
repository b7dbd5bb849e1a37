"""Constants of the rat model in one place: names, leg geometry, joint ranges.

Everything that more than one module needs to know about the rat (the MJCF,
the inverse kinematics, the action interfaces, the tests) is read from here,
so that a change of leg length or joint range is made once.

Coordinates of the leg plane (used by the trajectory generators and the IK):
x points forward, y points up, both relative to the hip joint. Joint angles:
the hip angle is measured from straight down, positive swings the foot forward;
the knee angle is the shank's angle relative to the thigh, positive rotates the
shank forward (the knee then points backward).
"""

from typing import Final

LEG_NAMES: Final = ('fl', 'fr', 'rl', 'rr')
"""Legs in the paper's order [FL, FR, RL, RR] (front/rear, left/right)."""

ACTUATOR_NAMES: Final = tuple(
    f'{leg}_{joint}' for leg in LEG_NAMES for joint in ('hip', 'knee'))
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
    (0.0, -0.045), (0.0, -0.045), (0.0, -0.050), (0.0, -0.050))
"""Neutral foot target (x, y) of each leg relative to its hip, in metres, as
in the paper's code: 0.045 m below the hip for the fore legs, 0.05 m for the
hind legs. Trajectory generators add their offsets to these points."""

HIP_RANGE: Final = (-1.6, 1.6)
"""Hip joint range in radians (all legs)."""

KNEE_RANGES: Final = ((0.0, 2.7), (0.0, 2.7), (-2.7, 0.0), (-2.7, 0.0))
"""Knee joint range in radians of each leg (see KNEE_SIGN)."""

JOINT_RANGES: Final = tuple(
    rng for knee in KNEE_RANGES for rng in (HIP_RANGE, knee))
"""(min, max) of each of the 8 servos in ACTUATOR_NAMES order."""

HIP_POSITIONS: Final = (
    (0.060, 0.036, 0.0), (0.060, -0.036, 0.0),
    (-0.060, 0.042, 0.005), (-0.060, -0.042, 0.005))
"""Hip joint positions in the torso frame (x forward, y left, z up), metres:
0.12 m front to rear, 0.072 m (front) and 0.084 m (rear) side to side. The
hind hips sit 5 mm higher so that the torso is level when the feet stand at
their neutral depths (0.045 m fore, 0.05 m hind)."""

IMU_SITE: Final = 'imu'
FOOT_SITES: Final = tuple(f'{leg}_foot_touch' for leg in LEG_NAMES)
TORSO_BODY: Final = 'torso'
