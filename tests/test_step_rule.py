"""The step rule's pieces against hand-worked cases."""

import numpy as np
import pytest

import rat_suite
from rat_suite.tasks import falls
from rat_suite.tasks import rewards
from rat_suite.tasks import step_rule


def _servo_sequence(hold, latency, steps=8):
  """Targets 1, 2, 3, ... at steps 0, 1, 2, ...; what the servo acts on."""
  history = np.zeros((1, hold + latency, 1))
  standing = np.array([-1.0])
  out = []
  for t in range(steps):
    applied = step_rule.servo_commands(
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
  reading = np.zeros((1, step_rule.READING_SIZE))
  reading[0, step_rule.READING['world_linvel']] = linvel
  reading[0, step_rule.READING['torso_zaxis']] = up
  reading[0, step_rule.READING['torso_position']] = (0.0, 0.0, z)
  return reading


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
  outcome = step_rule.step_outcome(
    reading,
    np.arange(step_rule.READING_SIZE),
    np.zeros(1, np.int64),
    None,
    np.array([0.0, 1.0]),
    rewards.RewardConfig(),
    falls.DEFAULT_RULE,
    0.002,
    0.0,
    [lambda x, y: 0.0],
  )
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
  outcome = step_rule.step_outcome(
    reading,
    np.arange(step_rule.READING_SIZE),
    np.zeros(1, np.int64),
    None,
    np.array([1.0, 0.0]),
    rewards.RewardConfig(),
    falls.DEFAULT_RULE,
    0.002,
    0.0,
    [lambda x, y: 0.0],
  )
  assert outcome.fallen[0] == fallen


@pytest.mark.parametrize(
  'low_before, fallen',
  # Stuck after 1 s low, 1 / 0.002 = 500 steps: the 499th low step stands,
  # the 500th falls.
  [(0, False), (498, False), (499, True)],
)
def test_step_outcome_falls_after_one_second_low(low_before, fallen):
  reading = _reading(z=0.02)  # 2 cm: under the default 3 cm.
  outcome = step_rule.step_outcome(
    reading,
    np.arange(step_rule.READING_SIZE),
    np.array([low_before], np.int64),
    None,
    np.array([1.0, 0.0]),
    rewards.RewardConfig(),
    falls.DEFAULT_RULE,
    0.002,
    0.0,
    [lambda x, y: 0.0],
  )
  assert outcome.low_steps[0] == low_before + 1
  assert outcome.fallen[0] == fallen


def test_filter_commands_hand_worked():
  # Rahme's 0.7 / 0.3: 0.7 * 1 + 0.3 * -1 = 0.4; 0.7 * 0 + 0.3 * 1 = 0.3.
  np.testing.assert_allclose(
    step_rule.filter_commands(
      np.array([[-1.0, 1.0]]), np.array([[1.0, 0.0]]), 0.7
    ),
    [[0.4, 0.3]],
  )
  # Weight 0 passes the new action through, weight 1 keeps the old one.
  np.testing.assert_array_equal(
    step_rule.filter_commands(np.array([2.0]), np.array([5.0]), 0.0), [2.0]
  )
  np.testing.assert_array_equal(
    step_rule.filter_commands(np.array([2.0]), np.array([5.0]), 1.0), [5.0]
  )


def test_state_size_hand_worked():
  # Eq. 6: action + reward 1 + linvel 3 + gyro 3 + quaternion 4 + touch 4.
  assert step_rule.state_size(12) == 12 + 15 == 27
  assert step_rule.state_size(12, include_phases=True) == 31
  assert step_rule.state_size(10) == 25
  # A reading: linvel, gyro, quaternion, touch, accelerometer, torso position
  # and z axis (3 + 3 + 4 + 4 + 3 + 3 + 3 = 23), then 8 joint angles, 8
  # speeds, 8 forces and 4 feet x 3 coordinates (36): 59.
  assert step_rule.READING_SIZE == 59


def test_step_outcome_measures_height_above_the_ground_under_the_torso():
  # 4 cm above z = 0 is not low, but it is 2 cm above a 2 cm plank: low.
  reading = _reading(z=0.04)
  rule = falls.FallRule(min_height_m=0.03, stuck_time_s=0.002)
  args = (
    np.arange(step_rule.READING_SIZE),
    np.zeros(1, np.int64),
    None,
    np.array([1.0, 0.0]),
    rewards.RewardConfig(),
    rule,
    0.002,
  )
  on_floor = step_rule.step_outcome(reading, *args, 0.0, [lambda x, y: 0.0])
  on_plank = step_rule.step_outcome(reading, *args, 0.02, [lambda x, y: 0.02])
  assert not on_floor.fallen[0] and on_floor.low_steps[0] == 0
  assert on_plank.fallen[0] and on_plank.low_steps[0] == 1


def test_step_outcome_asks_each_rat_its_own_ground():
  # Two rats at 4 cm, one over its 2 cm plank, one over bare floor (the
  # batched environment's rats each have their own terrain): only the first
  # is low.
  reading = np.concatenate([_reading(z=0.04), _reading(z=0.04)])
  rule = falls.FallRule(min_height_m=0.03, stuck_time_s=0.002)
  outcome = step_rule.step_outcome(
    reading,
    np.arange(step_rule.READING_SIZE),
    np.zeros(2, np.int64),
    None,
    np.array([1.0, 0.0]),
    rewards.RewardConfig(),
    rule,
    0.002,
    0.02,
    [lambda x, y: 0.02, lambda x, y: 0.0],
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
