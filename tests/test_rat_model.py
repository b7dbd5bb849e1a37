"""The rat model: compiles, sized and weighted like NeRmo, has its sensors."""

from dm_control import mjcf
import mujoco
import numpy as np
import pytest

from rat_suite.walkers import rat
from rat_suite.walkers import rat_constants as consts


@pytest.fixture(scope='module')
def walker():
  return rat.Rat()


@pytest.fixture(scope='module')
def physics(walker):
  return mjcf.Physics.from_mjcf_model(walker.mjcf_model)


def _aabb_of_all_geoms(physics):
  """World-frame bounding box of every geom at qpos0 (joints at zero)."""
  model, data = physics.model.ptr, physics.data.ptr
  mujoco.mj_forward(model, data)
  lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
  for g in range(model.ngeom):
    aabb = model.geom_aabb[g]
    center = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ aabb[:3]
    half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ aabb[3:]
    lo, hi = np.minimum(lo, center - half), np.maximum(hi, center + half)
  return lo, hi


def test_compiles_with_expected_counts(physics):
  model = physics.model.ptr
  assert model.nu == 16  # 8 servos, then their 8 gear trains.
  assert model.njnt == 8  # No root joint until attached to an arena.
  assert model.opt.timestep == pytest.approx(0.002)


def test_total_mass_in_nermo_range(physics):
  mass = float(np.sum(physics.model.body_mass))
  assert 0.28 <= mass <= 0.40


def test_body_length_width(physics):
  lo, hi = _aabb_of_all_geoms(physics)
  length_with_tail = hi[0] - lo[0]
  assert 0.36 <= length_with_tail <= 0.44
  width = hi[1] - lo[1]
  assert 0.08 <= width <= 0.11
  # Without the tail: from the rear of the trunk to the nose.
  model = physics.model.ptr
  collidable = [g for g in range(model.ngeom) if model.geom_contype[g]]
  xs = []
  for g in collidable:
    aabb = model.geom_aabb[g]
    center = physics.data.geom_xpos[g][0] + aabb[0]
    xs += [center - aabb[3], center + aabb[3]]
  nose = physics.named.data.geom_xpos['nose'][0] + 0.004
  assert 0.21 <= nose - min(xs) <= 0.29


def test_leg_geometry_matches_constants(walker, physics):
  for leg, hip in zip(consts.LEG_NAMES, consts.HIP_POSITIONS):
    np.testing.assert_allclose(
      walker.mjcf_model.find('body', f'{leg}_thigh').pos, hip
    )
    np.testing.assert_allclose(
      walker.mjcf_model.find('body', f'{leg}_shank').pos,
      (0, 0, -consts.THIGH_LENGTH),
    )
    np.testing.assert_allclose(
      walker.mjcf_model.find('body', f'{leg}_foot').pos,
      (0, 0, -consts.SHANK_LENGTH),
    )
    np.testing.assert_allclose(
      physics.bind(walker.mjcf_model.find('geom', f'{leg}_foot')).size[0],
      consts.FOOT_RADIUS,
    )


def test_actuators_named_and_ranged(walker, physics):
  names = tuple(a.name for a in walker.actuators)
  assert names == consts.ACTUATOR_NAMES
  bound = physics.bind(walker.actuators)
  np.testing.assert_allclose(bound.ctrlrange, consts.JOINT_RANGES)
  np.testing.assert_allclose(
    physics.bind(walker.observable_joints).range, consts.JOINT_RANGES
  )
  gains = bound.gainprm[:, 0]
  assert np.all(gains > 0)
  force_limits = np.abs(bound.forcerange).max(axis=1)
  # Published NeRmo models use 0.16 to 0.4 N m; the default is the real 0.16.
  assert np.all((force_limits >= 0.16) & (force_limits <= 0.4))


def test_sensors_present(walker, physics):
  model = physics.model.ptr
  kinds = {
    model.sensor(i).name: model.sensor_type[i] for i in range(model.nsensor)
  }
  t = mujoco.mjtSensor
  assert kinds['imu_velocimeter'] == t.mjSENS_VELOCIMETER
  assert kinds['imu_gyro'] == t.mjSENS_GYRO
  assert kinds['imu_quat'] == t.mjSENS_FRAMEQUAT
  assert kinds['imu_accelerometer'] == t.mjSENS_ACCELEROMETER
  assert kinds['imu_world_linvel'] == t.mjSENS_FRAMELINVEL
  for site in consts.FOOT_SITES:
    assert kinds[site] == t.mjSENS_TOUCH


def test_the_rat_owns_its_torso_and_gait_sensors(walker):
  # A bare rat, no task: the sensors the task reads are the walker's own,
  # after the model's IMU and foot sensors. (Its own physics: this test
  # moves the joints.)
  physics = mjcf.Physics.from_mjcf_model(walker.mjcf_model)
  model = physics.model.ptr
  names = [model.sensor(i).name for i in range(model.nsensor)]
  joints = [j.name for j in walker.observable_joints]
  feet = [f'{leg}_foot' for leg in consts.LEG_NAMES]
  assert names[9:] == (
    ['torso_position', 'torso_zaxis']
    + [f'{j}_angle' for j in joints]
    + [f'{j}_speed' for j in joints]
    + [f'{a.name}_force' for a in walker.actuators]
    + [f'{foot}_position' for foot in feet]
  )
  assert [s.name for s in walker.gait_sensors] == names[11:]
  t = mujoco.mjtSensor
  for sensors, kind in (
    ([walker.torso_position_sensor], t.mjSENS_FRAMEPOS),
    ([walker.torso_zaxis_sensor], t.mjSENS_FRAMEZAXIS),
    (walker.joint_angle_sensors, t.mjSENS_JOINTPOS),
    (walker.joint_speed_sensors, t.mjSENS_JOINTVEL),
    (walker.actuator_force_sensors, t.mjSENS_ACTUATORFRC),
    (walker.foot_position_sensors, t.mjSENS_FRAMEPOS),
  ):
    assert (physics.bind(sensors).type == kind).all()
  # What they read: the torso's and feet's frames, the servos' joints and
  # forces (the servos, not their gear trains).
  physics.bind(walker.observable_joints).qpos = np.linspace(-0.4, 0.4, 8)
  physics.bind(walker.observable_joints).qvel = np.linspace(1.0, 2.0, 8)
  physics.forward()
  torso = physics.bind(walker.root_body)
  np.testing.assert_array_equal(
    physics.bind(walker.torso_position_sensor).sensordata, torso.xpos
  )
  np.testing.assert_array_equal(
    physics.bind(walker.torso_zaxis_sensor).sensordata,
    torso.xmat.reshape(3, 3)[:, 2],
  )
  bound_joints = physics.bind(walker.observable_joints)
  np.testing.assert_array_equal(
    physics.bind(walker.joint_angle_sensors).sensordata, bound_joints.qpos
  )
  np.testing.assert_array_equal(
    physics.bind(walker.joint_speed_sensors).sensordata, bound_joints.qvel
  )
  np.testing.assert_array_equal(
    physics.bind(walker.actuator_force_sensors).sensordata,
    physics.bind(walker.actuators).force,
  )
  np.testing.assert_array_equal(
    physics.bind(walker.foot_position_sensors).sensordata.reshape(4, 3),
    physics.bind(walker.end_effectors).xpos,
  )


def test_a_rat_without_gear_trains_has_the_same_sensors():
  ideal = rat.Rat(servo='ideal')
  assert ideal.gears == ()
  assert [s.actuator for s in ideal.actuator_force_sensors] == list(
    ideal.actuators
  )
  assert len(ideal.gait_sensors) == 8 + 8 + 8 + 4


def test_accessors(walker):
  assert walker.root_body.name == consts.TORSO_BODY
  assert len(walker.observable_joints) == 8
  assert [b.name for b in walker.end_effectors] == [
    f'{leg}_foot' for leg in consts.LEG_NAMES
  ]
  assert len(walker.ground_contact_geoms) == 4
  assert walker.imu_site.name == consts.IMU_SITE


def test_build_options_validate():
  with pytest.raises(ValueError, match='servo_gain'):
    rat.Rat(servo_gain=-1.0)
  custom = rat.Rat(foot_friction=0.9, servo_gain=3.0, servo_force_limit=0.2)
  assert custom.ground_contact_geoms[0].friction[0] == 0.9
  assert custom.actuators[0].kp == 3.0


def test_simulated_feet_follow_forward_kinematics(walker, physics):
  """The MJCF's joint axes agree with the IK's sign conventions."""
  from rat_suite.control import kinematics

  rng = np.random.default_rng(0)
  joints = physics.bind(walker.observable_joints)
  ranges = np.asarray(consts.JOINT_RANGES)
  for _ in range(5):
    angles = rng.uniform(ranges[:, 0], ranges[:, 1])
    joints.qpos = angles
    physics.forward()
    for leg_index, _leg in enumerate(consts.LEG_NAMES):
      hip, knee = angles[2 * leg_index : 2 * leg_index + 2]
      expected = kinematics.forward_kinematics(
        np.array([[hip, knee]]), consts.THIGH_LENGTH, consts.SHANK_LENGTH
      )[0]
      foot = physics.bind(walker.end_effectors[leg_index]).xpos
      hip_pos = np.asarray(consts.HIP_POSITIONS[leg_index])
      # Leg plane: x forward, y up (world z), torso at the origin, unrotated.
      np.testing.assert_allclose(
        [foot[0] - hip_pos[0], foot[2] - hip_pos[2]], expected, atol=1e-9
      )
      np.testing.assert_allclose(foot[1], hip_pos[1], atol=1e-9)


def _fastest_hip_speed(walker):
  """Peak hip speed of a leg held in the air and told to swing fully."""
  physics = mjcf.Physics.from_mjcf_model(walker.mjcf_model)
  hip = physics.bind(walker.actuators[0])
  hip.ctrl = consts.HIP_RANGE[1]
  speeds = []
  for _ in range(200):  # 0.4 s
    physics.step()
    speeds.append(abs(physics.bind(walker.observable_joints[0]).qvel[0]))
  return max(speeds)


def test_servo_speed_limit_option():
  assert (
    _fastest_hip_speed(rat.Rat(servo='ideal')) > 8.0
  )  # No limit of its own.
  assert _fastest_hip_speed(rat.Rat()) < 6.5  # The default: NeRmo's servo.
  limited = rat.Rat(servo='ideal', servo_max_speed=6.5)
  np.testing.assert_allclose(limited.observable_joints[0].damping, 0.3 / 6.5)
  assert _fastest_hip_speed(limited) < 6.5 * 1.05
  with pytest.raises(ValueError, match='servo_max_speed'):
    rat.Rat(servo_max_speed=0)


def test_the_authors_servo_is_their_model():
  # kp 300 fore, 200 hind, 0.4 N m, joint damping 0.01, no speed limit and
  # no gear train (../shared notes: the paper's own code).
  walker = rat.Rat(servo='authors')
  physics = mjcf.Physics.from_mjcf_model(walker.mjcf_model)
  model = physics.model
  ids = physics.bind(walker.actuators).element_id
  np.testing.assert_array_equal(
    model.actuator_gainprm[ids, 0], [300.0] * 4 + [200.0] * 4
  )
  np.testing.assert_array_equal(model.actuator_forcerange[ids, 1], [0.4] * 8)
  dofs = physics.bind(walker.observable_joints).dofadr
  np.testing.assert_array_equal(model.dof_damping[dofs], [0.01] * 8)
  assert model.nu == 8  # No gear actuators.
  assert consts.AUTHORS_SERVO.gain_of(fore=True) == 300.0
  assert consts.AUTHORS_SERVO.gain_of(fore=False) == 200.0
  # servo_gain sets every servo's gain, the hind legs' too.
  one_gain = rat.Rat(servo='authors', servo_gain=50.0)
  assert {a.kp for a in one_gain.actuators} == {50.0}
  with pytest.raises(ValueError, match='hind_gain must be None or a positive'):
    consts.ServoSpec(gain=1.0, force_limit=1.0, max_speed=None, hind_gain=0.0)
