"""The rat: a composer walker of a NeRmo-like rat robot.

Shaped like dm_control's `locomotion.walkers.rodent`: `_build` loads the MJCF
and adds the sensors it lacks (the torso's frame, the gait traces), every
element accessor is a cached `find`/`find_all`, and the observables live in
`RatObservables`. The model itself is `third_party_assets/rat/rat.xml`.
"""

from collections.abc import Sequence
import dataclasses

from dm_control import composer
from dm_control import mjcf
from dm_control.composer.observation import observable
from dm_control.locomotion.walkers import base
import numpy as np

from rat_suite import assets
from rat_suite.walkers import rat_constants as consts


class Rat(base.Walker):
  """A NeRmo-like rat with 8 position-controlled leg servos.

  The 8 actuators take joint-angle targets in radians (see
  `rat_constants.JOINT_RANGES`); trajectory generators that turn gait
  parameters into these targets live in `rat_suite.control`.
  """

  def _build(
    self,
    name: str = 'rat',
    servo: str = 'nermo',
    foot_friction: float | None = None,
    servo_gain: float | None = None,
    servo_force_limit: float | None = None,
    servo_max_speed: float | None = None,
    servo_gear_efficiency: float | None = None,
  ) -> None:
    """Builds the rat.

    Args:
      name: Name of the walker's MJCF model (prefix of its elements).
      servo: The servo model, a name in `rat_constants.SERVOS`: 'nermo' (the
        default: the real micro servos, 0.16 N m and 6.5 rad/s), 'ideal'
        (0.3 N m and no speed limit of its own: rat_suite's first model) or
        'authors' (the paper's own model: kp 300 fore and 200 hind, 0.4 N m,
        no speed limit). See `ServoSpec`.
      foot_friction: Sliding friction of the feet; None keeps the model's 1.2.
      servo_gain: Position gain `kp` of every servo in N m / rad, fore and
        hind; None keeps the servo model's.
      servo_force_limit: Stall torque of every servo in N m; None keeps the
        servo model's. The no-load speed stays the servo model's (or
        `servo_max_speed`): the damping follows the torque.
      servo_max_speed: No-load speed of every servo in rad/s: the joints'
        damping becomes force limit / speed, so that no servo turns faster
        under its full torque. None keeps the servo model's.
      servo_gear_efficiency: Efficiency of every servo's gear train in
        (0, 1]: past the no-load speed the torque-speed line is
        1 / efficiency**2 as steep (`ServoSpec`); 1 turns the back-drive
        resistance off. None keeps the servo model's.
    """
    if servo not in consts.SERVOS:
      raise ValueError(
        f'servo must be one of {sorted(consts.SERVOS)}, got {servo!r}.'
      )
    for value, label in (
      (foot_friction, 'foot_friction'),
      (servo_gain, 'servo_gain'),
      (servo_force_limit, 'servo_force_limit'),
      (servo_max_speed, 'servo_max_speed'),
      (servo_gear_efficiency, 'servo_gear_efficiency'),
    ):
      if value is not None and not (np.isfinite(value) and value > 0):
        raise ValueError(f'{label} must be a positive number, got {value!r}.')
    spec = consts.SERVOS[servo]
    overrides: dict[str, float | None] = {
      k: v
      for k, v in (
        ('gain', servo_gain),
        ('force_limit', servo_force_limit),
        ('max_speed', servo_max_speed),
        ('gear_efficiency', servo_gear_efficiency),
      )
      if v is not None
    }
    if servo_gain is not None:
      overrides['hind_gain'] = None  # One gain for every servo.
    self._servo = dataclasses.replace(spec, **overrides)  # type: ignore[arg-type]

    self._mjcf_root = mjcf.from_path(str(assets.rat_xml_path()))
    self._mjcf_root.model = name
    if foot_friction is not None:
      for geom in self.ground_contact_geoms:
        geom.friction = (foot_friction, 0.02, 0.01)
    # Every servo setting is written, not only the overrides: the MJCF holds
    # the 'nermo' servo, and any other spec must replace all of it.
    for actuator in self.actuators:
      actuator.kp = self._servo.gain_of(fore=actuator.name.startswith('f'))
      actuator.forcerange = (-self._servo.force_limit, self._servo.force_limit)
    for joint in self.observable_joints:
      joint.damping = self._servo.joint_damping
    backdrive = self._servo.backdrive_damping
    for gear in self._all_gears():
      if backdrive > 0.0:
        gear.biasprm = (0.0, 0.0, backdrive)
        limit = self._servo.gear_torque_limit
        gear.forcerange = (-limit, limit)
      else:
        # No back-drive resistance: no gear actuators at all, so that the
        # model is the plain servo's.
        gear.remove()
    self._add_state_sensors()

  def _add_state_sensors(self) -> None:
    """The torso's frame and the gait's traces, as sensors of the rat.

    The task's step rule reads them with the model's IMU and foot sensors
    in one `sensordata` gather (`layout.READING_LAYOUT`); the torso's frame
    feeds the fall rule and the position traces, the gait sensors the
    gait-realism report (`metrics.gait_realism`). Added after the model's
    own sensors and in this order, which a compiled model keeps
    (`rat/torso_position`, `rat/torso_zaxis`, then `rat/fl_hip_angle` ...):
    every result's twin fingerprint hashes this MJCF.
    """
    sensors = self._mjcf_root.sensor
    torso = self.root_body
    sensors.add(
      'framepos', name='torso_position', objtype='xbody', objname=torso
    )
    sensors.add(
      'framezaxis', name='torso_zaxis', objtype='xbody', objname=torso
    )
    for joint in self.observable_joints:
      sensors.add('jointpos', name=f'{joint.name}_angle', joint=joint)
    for joint in self.observable_joints:
      sensors.add('jointvel', name=f'{joint.name}_speed', joint=joint)
    for actuator in self.actuators:
      sensors.add(
        'actuatorfrc', name=f'{actuator.name}_force', actuator=actuator
      )
    for foot in self.end_effectors:
      sensors.add(
        'framepos', name=f'{foot.name}_position', objtype='xbody', objname=foot
      )

  def _all_gears(self) -> list[mjcf.Element]:
    return [
      self._mjcf_root.find('actuator', name) for name in consts.GEAR_NAMES
    ]

  @property
  def servo(self) -> consts.ServoSpec:
    """The servo model this rat was built with, overrides included."""
    return self._servo

  def _build_observables(self) -> 'RatObservables':
    return RatObservables(self)

  @property
  def mjcf_model(self) -> mjcf.RootElement:
    return self._mjcf_root

  @composer.cached_property
  def actuators(self) -> Sequence[mjcf.Element]:
    return tuple(
      self._mjcf_root.find('actuator', name) for name in consts.ACTUATOR_NAMES
    )

  @composer.cached_property
  def gears(self) -> Sequence[mjcf.Element]:
    """The 8 gear-train actuators in ACTUATOR_NAMES order, empty when the
    servo has no back-drive resistance. They take no control: a policy's
    targets go to `actuators` only."""
    if self._servo.backdrive_damping == 0.0:
      return ()
    return tuple(self._all_gears())

  @composer.cached_property
  def root_body(self) -> mjcf.Element:
    return self._mjcf_root.find('body', consts.TORSO_BODY)

  @composer.cached_property
  def observable_joints(self) -> Sequence[mjcf.Element]:
    return tuple(actuator.joint for actuator in self.actuators)

  @composer.cached_property
  def end_effectors(self) -> Sequence[mjcf.Element]:
    """The 4 foot bodies in [FL, FR, RL, RR] order."""
    return tuple(
      self._mjcf_root.find('body', f'{leg}_foot') for leg in consts.LEG_NAMES
    )

  @composer.cached_property
  def ground_contact_geoms(self) -> Sequence[mjcf.Element]:
    """The 4 foot spheres: the geoms meant to touch the ground."""
    return tuple(
      self._mjcf_root.find('geom', f'{leg}_foot') for leg in consts.LEG_NAMES
    )

  @composer.cached_property
  def body_geoms(self) -> Sequence[mjcf.Element]:
    """Collidable trunk and head geoms: touching the ground with one of
    these means the rat has fallen (see the locomotion task)."""
    return tuple(
      self._mjcf_root.find('geom', name) for name in ('chest', 'rear', 'head')
    )

  @composer.cached_property
  def imu_site(self) -> mjcf.Element:
    return self._mjcf_root.find('site', consts.IMU_SITE)

  @composer.cached_property
  def foot_touch_sensors(self) -> Sequence[mjcf.Element]:
    return tuple(
      self._mjcf_root.find('sensor', name) for name in consts.FOOT_SITES
    )

  @composer.cached_property
  def egocentric_camera(self) -> mjcf.Element:
    return self._mjcf_root.find('camera', 'egocentric')

  @composer.cached_property
  def tracking_camera(self) -> mjcf.Element:
    return self._mjcf_root.find('camera', 'tracking')

  def _sensor(self, name: str) -> mjcf.Element:
    return self._mjcf_root.find('sensor', name)

  @composer.cached_property
  def world_linvel_sensor(self) -> mjcf.Element:
    return self._sensor('imu_world_linvel')

  @composer.cached_property
  def velocimeter_sensor(self) -> mjcf.Element:
    return self._sensor('imu_velocimeter')

  @composer.cached_property
  def gyro_sensor(self) -> mjcf.Element:
    return self._sensor('imu_gyro')

  @composer.cached_property
  def framequat_sensor(self) -> mjcf.Element:
    return self._sensor('imu_quat')

  @composer.cached_property
  def accelerometer_sensor(self) -> mjcf.Element:
    return self._sensor('imu_accelerometer')

  @composer.cached_property
  def torso_position_sensor(self) -> mjcf.Element:
    """The torso origin's position in the world frame (m)."""
    return self._sensor('torso_position')

  @composer.cached_property
  def torso_zaxis_sensor(self) -> mjcf.Element:
    """The torso's z axis in the world frame: its third value is the
    up-ness the fall rule tests."""
    return self._sensor('torso_zaxis')

  @composer.cached_property
  def joint_angle_sensors(self) -> Sequence[mjcf.Element]:
    """The 8 servo joints' angles (rad), in ACTUATOR_NAMES order."""
    return tuple(
      self._sensor(f'{joint.name}_angle') for joint in self.observable_joints
    )

  @composer.cached_property
  def joint_speed_sensors(self) -> Sequence[mjcf.Element]:
    """The 8 servo joints' speeds (rad/s), in ACTUATOR_NAMES order."""
    return tuple(
      self._sensor(f'{joint.name}_speed') for joint in self.observable_joints
    )

  @composer.cached_property
  def actuator_force_sensors(self) -> Sequence[mjcf.Element]:
    """The 8 servos' torques (N m), in ACTUATOR_NAMES order."""
    return tuple(
      self._sensor(f'{actuator.name}_force') for actuator in self.actuators
    )

  @composer.cached_property
  def foot_position_sensors(self) -> Sequence[mjcf.Element]:
    """The 4 foot bodies' positions in the world frame (m), [FL, FR, RL,
    RR]."""
    return tuple(
      self._sensor(f'{foot.name}_position') for foot in self.end_effectors
    )

  @property
  def gait_sensors(self) -> Sequence[mjcf.Element]:
    """The gait-realism traces' sensors in reading order: joint angles,
    joint speeds, servo torques, foot positions (`layout.READING_LAYOUT`)."""
    return (
      *self.joint_angle_sensors,
      *self.joint_speed_sensors,
      *self.actuator_force_sensors,
      *self.foot_position_sensors,
    )


class RatObservables(base.WalkerObservables):
  """Observables of the rat's sensors and joints.

  The paper's state (Eq. 6) uses `sensors_world_linvel`, `sensors_gyro`,
  `sensors_framequat` and `sensors_foot_touch`; the others are there for
  users who want more.
  """

  @composer.observable
  def joints_vel(self):
    return observable.MJCFFeature('qvel', self._entity.observable_joints)

  @composer.observable
  def sensors_world_linvel(self):
    """IMU linear velocity in the world frame, as the paper's code fed it."""
    return observable.MJCFFeature(
      'sensordata', self._entity.world_linvel_sensor
    )

  @composer.observable
  def sensors_velocimeter(self):
    """IMU linear velocity in the IMU's own frame."""
    return observable.MJCFFeature('sensordata', self._entity.velocimeter_sensor)

  @composer.observable
  def sensors_gyro(self):
    return observable.MJCFFeature('sensordata', self._entity.gyro_sensor)

  @composer.observable
  def sensors_framequat(self):
    return observable.MJCFFeature('sensordata', self._entity.framequat_sensor)

  @composer.observable
  def sensors_accelerometer(self):
    return observable.MJCFFeature(
      'sensordata', self._entity.accelerometer_sensor
    )

  @composer.observable
  def sensors_foot_touch(self):
    """Normal force on each foot in N, [FL, FR, RL, RR]: the paper's foot
    pressure sensors."""
    return observable.MJCFFeature('sensordata', self._entity.foot_touch_sensors)

  @property
  def proprioception(self):
    return [self.joints_pos, self.joints_vel]

  @property
  def kinematic_sensors(self):
    return [
      self.sensors_world_linvel,
      self.sensors_velocimeter,
      self.sensors_gyro,
      self.sensors_framequat,
      self.sensors_accelerometer,
    ]

  @property
  def dynamic_sensors(self):
    return [self.sensors_foot_touch]
