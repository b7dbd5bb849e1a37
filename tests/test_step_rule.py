"""The step rule's pieces against hand-worked cases."""

import types

import numpy as np
import pytest
import step_rule_fakes

import rat_suite
from rat_suite.tasks import actuation
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import outcome
from rat_suite.tasks import rewards
from rat_suite.tasks import step_rule


def _servo_sequence(hold, latency, steps=8):
  """Targets 1, 2, 3, ... at steps 0, 1, 2, ...; what the servo acts on."""
  history = np.zeros((1, hold + latency, 1))
  standing = np.array([-1.0])
  out = []
  for t in range(steps):
    applied = actuation.servo_commands(
      np.array([[t + 1.0]]),
      history,
      np.array([t]),
      hold,
      np.array([latency]),
      standing,
    )
    out.append(float(applied[0, 0]))
  return out


def test_servo_commands_pass_through_by_default():
  assert _servo_sequence(1, 0) == [1, 2, 3, 4, 5, 6, 7, 8]


def test_servo_latency_delays_by_whole_steps():
  # Before the first command arrives the servo holds the standing pose.
  assert _servo_sequence(1, 2) == [-1, -1, 1, 2, 3, 4, 5, 6]


def test_servo_zero_order_hold_keeps_each_pulse():
  # A pulse every 3 steps: the commands of steps 0, 3, 6.
  assert _servo_sequence(3, 0) == [1, 1, 1, 4, 4, 4, 7, 7]


def test_servo_hold_and_latency_together():
  # Pulses at 0, 2, 4, 6 acted on one step later.
  assert _servo_sequence(2, 1) == [-1, 1, 1, 3, 3, 5, 5, 7]


def _reading(linvel=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), z=0.05):
  reading = np.zeros((1, layout.READING_SIZE))
  reading[0, layout.READING['world_linvel']] = linvel
  reading[0, layout.READING['torso_zaxis']] = up
  reading[0, layout.READING['torso_position']] = (0.0, 0.0, z)
  return reading


def _outcome(
  reading,
  rule=falls.DEFAULT_RULE,
  touching=None,
  low=None,
  ground=None,
  goal=(1.0, 0.0),
  max_ground=0.0,
  grounds=None,
):
  """One step of a `StepRule` whose rats read `reading` after the physics:
  its outcome per rat. The ground at 0 under every rat unless `ground` (all
  rats) or `grounds` (one each) say otherwise; `touching[i]`: rat i's trunk
  touches something."""
  n = len(reading)
  if grounds is None:
    grounds = [ground or (lambda x, y: 0.0)] * n
  rule_object = step_rule.StepRule(
    step_rule_fakes.rule_settings(rule, goal, max_ground),
    n,
    record_traces=False,
  )
  for i in range(n):
    rule_object.begin_episode(
      i,
      np.zeros(layout.READING_SIZE),
      latency_steps=0,
      draw=None,
      ground=grounds[i],
      random_state=np.random.RandomState(i),
    )
  if low is not None:
    rule_object.episode.low_steps[:] = low
  rows = np.arange(n, dtype=np.int64)
  rule_object.before_physics(rows, np.zeros((n, 8)), np.zeros((n, 8)))
  contacts = None
  if touching is not None:

    def contacts(i):
      return np.array([[1, 0]] if touching[i] else [], int)

  result = rule_object.after_physics(rows, np.asarray(reading), contacts)
  episode = rule_object.episode
  return types.SimpleNamespace(
    reward=result.reward,
    forward_velocity=episode.velocity,
    fallen=episode.fallen,
    low_steps=episode.low_steps,
    readings=episode.readings,
    result=result,
  )


@pytest.mark.parametrize(
  'velocity, expected',
  [
    (0.1, 0.4),  # W_vel * v = 4 * 0.1.
    (-0.05, -0.2),  # Walking backwards costs the same rate.
    (0.349, 1.396),  # Just under T_vel: still 4 * 0.349.
    (0.35, -0.1),  # At T_vel: the overspeed penalty.
    (1.0, -0.1),
  ],
)
def test_step_outcome_reward_is_eq7_of_the_goal_velocity(velocity, expected):
  # Goal along +y: the x velocity does not count.
  reading = _reading(linvel=(5.0, velocity, 0.0))
  outcome = _outcome(reading, goal=(0.0, 1.0))
  assert outcome.reward[0] == pytest.approx(expected, abs=1e-12)
  assert outcome.forward_velocity[0] == velocity


@pytest.mark.parametrize(
  'tilt_deg, fallen',
  # The default limit is 60 deg: up_z = cos 60 = 0.5. 59 deg (up_z 0.515)
  # stands, 61 deg (0.485) and on its back (180 deg, -1) have fallen.
  [(0.0, False), (59.0, False), (61.0, True), (180.0, True)],
)
def test_step_outcome_falls_when_tipped_past_the_limit(tilt_deg, fallen):
  tilt = np.radians(tilt_deg)
  reading = _reading(up=(np.sin(tilt), 0.0, np.cos(tilt)))
  outcome = _outcome(reading)
  assert outcome.fallen[0] == fallen


@pytest.mark.parametrize(
  'low_before, fallen',
  # Stuck after 1 s low, 1 / 0.002 = 500 steps: the 499th low step stands,
  # the 500th falls.
  [(0, False), (498, False), (499, True)],
)
def test_step_outcome_falls_after_one_second_low(low_before, fallen):
  reading = _reading(z=0.02)  # 2 cm: under the default 3 cm.
  outcome = _outcome(reading, low=np.array([low_before], np.int64))
  assert outcome.low_steps[0] == low_before + 1
  assert outcome.fallen[0] == fallen


def test_filter_command_hand_worked():
  # Rahme's 0.7 / 0.3: 0.7 * 1 + 0.3 * -1 = 0.4; 0.7 * 0 + 0.3 * 1 = 0.3.
  assert actuation.filter_command(1.0, -1.0, 0.7) == pytest.approx(0.4)
  assert actuation.filter_command(0.0, 1.0, 0.7) == pytest.approx(0.3)
  # Weight 0 passes the new action through, weight 1 keeps the old one.
  assert actuation.filter_command(5.0, 2.0, 0.0) == 2.0
  assert actuation.filter_command(5.0, 2.0, 1.0) == 5.0


def test_state_size_hand_worked():
  # Eq. 6: action + reward 1 + linvel 3 + gyro 3 + quaternion 4 + touch 4.
  assert layout.state_size(12) == 12 + 15 == 27
  assert layout.state_size(12, include_phases=True) == 31
  assert layout.state_size(10) == 25
  # A reading: linvel, gyro, quaternion, touch, accelerometer, torso position
  # and z axis (3 + 3 + 4 + 4 + 3 + 3 + 3 = 23), then 8 joint angles, 8
  # speeds, 8 forces and 4 feet x 3 coordinates (36): 59.
  assert layout.READING_SIZE == 59


def test_step_outcome_measures_height_above_the_ground_under_the_torso():
  # 4 cm above z = 0 is not low, but it is 2 cm above a 2 cm plank: low.
  reading = _reading(z=0.04)
  rule = falls.FallRule(min_height_m=0.03, stuck_time_s=0.002)
  on_floor = _outcome(reading, rule)
  on_plank = _outcome(reading, rule, ground=lambda x, y: 0.02, max_ground=0.02)
  assert not on_floor.fallen[0] and on_floor.low_steps[0] == 0
  assert on_plank.fallen[0] and on_plank.low_steps[0] == 1


def test_step_outcome_asks_each_rat_its_own_ground():
  # Two rats at 4 cm, one over its 2 cm plank, one over bare floor (the
  # batched environment's rats each have their own terrain): only the first
  # is low.
  reading = np.concatenate([_reading(z=0.04), _reading(z=0.04)])
  rule = falls.FallRule(min_height_m=0.03, stuck_time_s=0.002)
  outcome = _outcome(
    reading,
    rule,
    max_ground=0.02,
    grounds=[lambda x, y: 0.02, lambda x, y: 0.0],
  )
  assert outcome.fallen.tolist() == [True, False]
  assert outcome.low_steps.tolist() == [1, 0]


def test_randomisation_changes_the_model_per_episode_and_repeats_by_seed():
  env = rat_suite.load('flat', randomisation='sim2real')
  masses = []
  for seed in (1, 2, 1):
    env.random_state.seed(seed)
    env.reset()
    masses.append(env.physics.model.body_mass.copy())
  assert not np.array_equal(masses[0], masses[1])
  np.testing.assert_array_equal(masses[0], masses[2])


def test_sensor_noise_reaches_the_observation_and_repeats_by_seed():
  clean = rat_suite.load('flat')
  noisy = rat_suite.load('flat', randomisation='sim2real')
  gyros = []
  for env in (clean, noisy, noisy):
    env.random_state.seed(3)
    env.reset()
    gyros.append(env.step(np.zeros(12)).observation['rat/sensors_gyro'])
  assert not np.array_equal(gyros[0], gyros[1])
  np.testing.assert_array_equal(gyros[1], gyros[2])
  # The clean observation is the sensor itself.
  np.testing.assert_array_equal(
    gyros[0], clean.physics.named.data.sensordata['rat/imu_gyro']
  )


def test_a_latency_variation_is_drawn_per_episode_and_repeats_by_seed():
  from dm_control.composer.variation import distributions  # pylint: disable=g-import-not-at-top

  env = rat_suite.load(
    'flat', latency_steps=distributions.Uniform(0, 8), max_latency_steps=8
  )
  drawn = []
  for seed in (1, 2, 3, 4, 5, 6, 7, 8, 1):
    env.random_state.seed(seed)
    env.reset()
    drawn.append(env.task.episode_latency_steps)
  assert all(0 <= d <= 8 for d in drawn)
  assert drawn[0] == drawn[-1] and len(set(drawn)) > 1
  with pytest.raises(ValueError, match='max_latency_steps'):
    rat_suite.load('flat', latency_steps=distributions.Uniform(0, 4))


def test_servo_hold_two_without_latency():
  # A pulse every 2 steps, acted on at once: the commands of 0, 2, 4, 6.
  assert _servo_sequence(2, 0) == [1, 1, 3, 3, 5, 5, 7, 7]


def test_servo_pass_through_acts_on_the_targets_at_once():
  targets = np.array([[1.0, 2.0]])
  history = np.zeros((1, 1, 2))
  applied = actuation.servo_commands(
    targets, history, np.array([7]), 1, np.array([0]), np.zeros(2)
  )
  np.testing.assert_array_equal(applied, targets)


def test_servo_counts_given_as_floats_index_whole_steps():
  # A drawn latency or a step count may come as a float of a whole number:
  # latency 2.0 at steps 0 ... 3 acts on the targets of steps -2 ... 1, so
  # standing (-1) twice, then the targets 1 and 2 of steps 0 and 1.
  history = np.zeros((1, 3, 1))
  out = []
  for t in range(4):
    applied = actuation.servo_commands(
      np.array([[t + 1.0]]),
      history,
      np.array([float(t)]),
      1,
      np.array([2.0]),
      np.array([-1.0]),
    )
    out.append(float(applied[0, 0]))
  assert out == [-1, -1, 1, 2]


def test_step_outcome_arrays_have_the_contract_dtypes():
  outcome = _outcome(_reading(), falls.DEFAULT_RULE)
  assert outcome.fallen.dtype == np.bool_
  assert outcome.low_steps.dtype == np.int64
  assert outcome.readings.shape == (1, 59)


def test_body_contact_rule_needs_and_adds_the_touches():
  rule = falls.FallRule(body_contact=True)
  with pytest.raises(
    ValueError, match=r'^This rule counts body contacts: give contacts\.$'
  ):
    _outcome(_reading(), rule)
  # Upright and high, so only a touch makes a fall; the third rat is tipped
  # over (up_z -1) and has fallen with or without a touch.
  reading = np.concatenate([_reading(), _reading(), _reading(up=(0, 0, -1))])
  outcome = _outcome(reading, rule, touching=[1, 0, 0])
  assert outcome.fallen.tolist() == [True, False, True]
  assert outcome.fallen.dtype == np.bool_
  # The default rule does not read the touches.
  outcome = _outcome(reading, falls.DEFAULT_RULE, touching=[1, 0, 0])
  assert outcome.fallen.tolist() == [False, False, True]


def test_low_candidates_ask_the_ground_at_the_torso_x_and_y():
  # A 2 cm step for x > 1 and y > 2 only. Torso 4 cm above z = 0 at
  # (1.5, 2.5) is 2 cm above it: low; at (0.5, 2.5) or (1.5, 1.5) it is
  # 4 cm above the floor: not low.
  def ground(x, y):
    return 0.02 if x > 1.0 and y > 2.0 else 0.0

  reading = np.concatenate([_reading(z=0.04)] * 3)
  position = layout.READING['torso_position']
  reading[:, position.start] = [1.5, 0.5, 1.5]
  reading[:, position.start + 1] = [2.5, 2.5, 1.5]
  rule = falls.FallRule(min_height_m=0.03, stuck_time_s=0.004)
  outcome = _outcome(
    reading, rule, low=np.array([1, 1, 1]), ground=ground, max_ground=0.05
  )
  # Stuck after 0.004 / 0.002 = 2 steps: the low one's second step falls.
  assert outcome.low_steps.tolist() == [2, 0, 0]
  assert outcome.fallen.tolist() == [True, False, False]


def test_outcome_numbers_hand_worked():
  # Table III's weights; 60 deg: up_z 0.5; 3 cm low plus a 5 cm ground: a
  # torso under 8 cm may be low; 1 s at 2 ms: 500 steps.
  numbers = outcome.outcome_numbers(
    np.array([0.6, 0.8]),
    rewards.RewardConfig(),
    falls.DEFAULT_RULE,
    0.002,
    0.05,
  )
  assert (numbers.goal_x, numbers.goal_y) == (0.6, 0.8)
  assert (
    numbers.velocity_weight,
    numbers.velocity_threshold,
    numbers.overspeed_penalty,
  ) == (4.0, 0.35, 0.1)
  assert numbers.min_up_z == pytest.approx(0.5, abs=1e-12)
  assert numbers.min_height_m == 0.03
  assert numbers.low_limit == pytest.approx(0.08, abs=1e-15)
  assert numbers.stuck_steps == 500
  assert all(type(value) is float for value in numbers[:2])


def test_noisy_state_sensors_adds_each_rats_own_bias():
  from rat_suite.tasks import randomisation  # pylint: disable=g-import-not-at-top

  readings = np.zeros((2, layout.READING_SIZE))
  readings[:, layout.READING['framequat']] = (1.0, 0.0, 0.0, 0.0)
  readings[:, layout.READING['gyro']] = (1.0, 2.0, 3.0)
  # No noise, a gyro bias of 0.5 on rat 0 and -1 on rat 1: gyro 1.5, 2.5,
  # 3.5 and 0, 1, 2; the rest is the clean reading (no bias, no noise).
  draws = []
  for gyro_bias in (0.5, -1.0):
    bias = np.zeros(14)
    bias[3:6] = gyro_bias
    draws.append(
      randomisation.SensorDraw(randomisation.STATE_SENSORS, bias, np.zeros(14))
    )
  states = [np.random.RandomState(0), np.random.RandomState(1)]
  noisy = outcome.noisy_state_sensors(readings, draws, states)
  expected = readings[:, :14].copy()
  expected[0, 3:6] = (1.5, 2.5, 3.5)
  expected[1, 3:6] = (0.0, 1.0, 2.0)
  np.testing.assert_array_equal(noisy, expected)
  # With noise only (std 1 on the linvel x value) the values are finite
  # and only that one moves.
  draws = [
    randomisation.SensorDraw(
      randomisation.STATE_SENSORS, np.zeros(14), np.eye(14)[0]
    )
  ] * 2
  noisy = outcome.noisy_state_sensors(readings, draws, states)
  np.testing.assert_array_equal(noisy[:, 1:], readings[:, 1:14])
  assert np.all(np.isfinite(noisy[:, 0])) and np.all(noisy[:, 0] != 0.0)


class _Binding:
  def __init__(self, adr=None, dim=None, element_id=None):
    self.adr, self.dim, self.element_id = adr, dim, element_id


class _FakeModel:
  ngeom = 5


class _FakePhysics:
  """`bind` by name (a tuple for a list of elements)."""

  model = _FakeModel()

  def __init__(self, table):
    self.table = table

  def bind(self, thing):
    return self.table[thing if isinstance(thing, str) else tuple(thing)]


class _FakeWalker:
  world_linvel_sensor = 'linvel'
  gyro_sensor = 'gyro'
  framequat_sensor = 'quat'
  foot_touch_sensors = ('t0', 't1', 't2', 't3')
  accelerometer_sensor = 'accel'
  torso_position_sensor = 'position'
  torso_zaxis_sensor = 'zaxis'
  gait_sensors = ('angles', 'speeds', 'forces', 'feet')
  body_geoms = ('trunk', 'head')
  actuators = ('a0', 'a1')


def _fake_physics():
  return _FakePhysics(
    {
      'linvel': _Binding(adr=0, dim=3),
      'gyro': _Binding(adr=10, dim=3),
      'quat': _Binding(adr=3, dim=4),
      ('t0', 't1', 't2', 't3'): _Binding(adr=[40, 42, 44, 46]),
      'accel': _Binding(adr=7, dim=3),
      'position': _Binding(adr=13, dim=3),
      'zaxis': _Binding(adr=16, dim=3),
      'angles': _Binding(adr=19, dim=8),
      'speeds': _Binding(adr=27, dim=8),
      'forces': _Binding(adr=47, dim=8),
      'feet': _Binding(adr=55, dim=12),
      ('trunk', 'head'): _Binding(element_id=[1, 3]),
      ('a0', 'a1'): _Binding(element_id=[6, 2]),
    }
  )


def test_sensor_index_gathers_the_addresses_in_reading_order():
  index = layout.SensorIndex.build(_fake_physics(), _FakeWalker())
  # Each sensor's adr .. adr + dim - 1, in READING_LAYOUT order; the touch
  # sensors are 1 value each at their own addresses.
  expected = [
    *range(0, 3),
    *range(10, 13),
    *range(3, 7),
    40,
    42,
    44,
    46,
    *range(7, 10),
    *range(13, 16),
    *range(16, 19),
    *range(19, 27),
    *range(27, 35),
    *range(47, 55),
    *range(55, 67),
  ]
  assert index.reading.tolist() == expected
  assert index.reading.dtype == np.intp
  assert index.body_geom_mask.dtype == np.bool_
  assert index.body_geom_mask.tolist() == [False, True, False, True, False]
  assert index.actuator_ids.tolist() == [6, 2]


class _FakeWalkerWithoutFeet(_FakeWalker):
  gait_sensors = ('angles', 'speeds', 'forces')


def test_sensor_index_refuses_a_reading_of_another_size():
  # Without the 12 foot positions: 59 - 12 = 47 values.
  with pytest.raises(
    ValueError,
    match=r"^The rat's sensors give 47 values, the reading layout 59\.$",
  ):
    layout.SensorIndex.build(_fake_physics(), _FakeWalkerWithoutFeet())


def test_servo_kernel_steps_every_rat_of_the_batch():
  # Two rats, three servos (a batch wider than it is long): rat 0 with one
  # step of latency still holds the standing pose at step 0, rat 1 without
  # latency acts on its own step-0 targets at once.
  targets = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
  applied = actuation.servo_commands(
    targets,
    np.zeros((2, 2, 3)),
    np.array([0, 0]),
    1,
    np.array([1, 0]),
    np.array([-1.0, -2.0, -3.0]),
  )
  assert applied.tolist() == [[-1.0, -2.0, -3.0], [4.0, 5.0, 6.0]]


def test_step_outcome_velocity_along_a_diagonal_goal():
  # Goal (0.6, 0.8), velocity (0.1, 0.2): 0.6 * 0.1 + 0.8 * 0.2 = 0.22 m/s,
  # under T_vel, so the reward is W_vel * 0.22 = 0.88.
  outcome = _outcome(_reading(linvel=(0.1, 0.2, 0.0)), goal=(0.6, 0.8))
  assert outcome.forward_velocity[0] == pytest.approx(0.22, abs=1e-15)
  assert outcome.reward[0] == pytest.approx(0.88, abs=1e-12)


def test_a_torso_at_the_low_limit_is_not_low_and_asks_no_ground():
  # 3 cm low, no ground above z = 0: a torso at exactly 3 cm is not under
  # 3 cm above any ground, so its ground is not asked.
  asked = []

  def ground(x, y):
    asked.append((x, y))
    return 0.0

  outcome = _outcome(
    _reading(z=0.03), falls.FallRule(min_height_m=0.03), ground=ground
  )
  assert not asked
  assert outcome.low_steps.tolist() == [0]
