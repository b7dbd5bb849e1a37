"""The composer task by value: what it hands the twin fingerprint, the noisy
sensors its observables show, its refusals of a bad action, and the
body-contact fall through its own contacts.

The state layout is written out here by hand (the paper's 27-D state: the
12-D previous action, the previous reward, then world velocity 3, gyro 3,
quaternion 4 and foot touch 4), not read from `layout`.
"""

import re

from dm_control.composer.variation import distributions
import mujoco
import numpy as np
import pytest

import rat_suite
from rat_suite.control import fixed_policies
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import locomotion
from rat_suite.tasks import randomisation
from rat_suite.walkers import rat

SENSOR_COLUMNS = {
  'rat/sensors_world_linvel': slice(13, 16),
  'rat/sensors_gyro': slice(16, 19),
  'rat/sensors_framequat': slice(19, 23),
  'rat/sensors_foot_touch': slice(23, 27),
}


def test_the_dynamics_settings_are_the_tasks_own():
  latency = distributions.Uniform(0, 3)
  env = rat_suite.load(
    'flat',
    command_period_steps=2,
    latency_steps=latency,
    max_latency_steps=3,
    fall_rule='body_contact',
    randomisation='sim2real',
    action_filter=0.25,
    settle_steps=7,
    initial_joint_noise=0.05,
    sleep=False,
  )
  assert env.task.dynamics_settings() == {
    'command_period_steps': 2,
    'latency_steps': latency,
    'max_latency_steps': 3,
    'fall_rule': falls.CONTACT_RULE,
    'randomisation': randomisation.SIM2REAL,
    'action_filter': 0.25,
    'settle_steps': 7,
    'initial_joint_noise': 0.05,
    'sleep': False,
  }
  default = rat_suite.load('flat').task.dynamics_settings()
  assert default['fall_rule'] == falls.DEFAULT_RULE
  assert default['randomisation'] == randomisation.OFF
  assert (default['command_period_steps'], default['sleep']) == (1, True)
  assert (default['settle_steps'], default['initial_joint_noise']) == (50, 0.0)
  # A fixed latency is its own largest.
  fixed = rat_suite.load('flat', latency_steps=2).task.dynamics_settings()
  assert (fixed['latency_steps'], fixed['max_latency_steps']) == (2, 2)


def test_a_bound_on_a_fixed_latency_is_refused():
  with pytest.raises(ValueError) as caught:
    rat_suite.load('flat', latency_steps=1, max_latency_steps=3)
  assert str(caught.value) == (
    'max_latency_steps bounds a latency_steps variation only; '
    'latency_steps is fixed at 1: leave it out.'
  )


def _true_sensors(env):
  """The physics' own readings of the state's sensors: each observable
  called without its corruptor (the task's, which shows the noisy state)."""
  readings = {}
  for name in SENSOR_COLUMNS:
    observable = getattr(env.task.walker.observables, name.split('/', 1)[1])
    corruptor, observable.corruptor = observable.corruptor, None
    readings[name] = np.asarray(observable(env.physics)).ravel()
    observable.corruptor = corruptor
  return readings


def test_the_observables_show_the_noisy_sensors_of_the_state():
  env = rat_suite.load('flat', randomisation='sim2real', seed=3)
  action = fixed_policies.pure_bezier_action('authors')
  for step in range(3):
    time_step = env.reset() if step == 0 else env.step(action)
    state = env.task.rule.episode.state[0]
    true = _true_sensors(env)
    for name, columns in SENSOR_COLUMNS.items():
      shown = time_step.observation[name]
      np.testing.assert_array_equal(shown, state[columns], err_msg=name)
      # The step rule's noise, not the physics' reading: they differ.
      assert not np.array_equal(shown, true[name]), name
  # Without noise the observables read the physics as dm_control does.
  plain = rat_suite.load('flat', seed=3)
  plain.reset()
  time_step = plain.step(action)
  true = _true_sensors(plain)
  for name in SENSOR_COLUMNS:
    np.testing.assert_array_equal(time_step.observation[name], true[name])


def test_a_wrong_action_is_refused_with_its_message():
  env = rat_suite.load('flat', seed=0)
  env.reset()
  with pytest.raises(ValueError) as caught:
    env.step(np.zeros(5))
  assert str(caught.value) == (
    "Action has shape (5,), but 'action' expects shape (12,)."
  )
  with pytest.raises(ValueError) as caught:
    env.step(['fast'] * 12)
  assert str(caught.value) == (
    "Action must be numeric, got ['fast', 'fast', 'fast', 'fast', 'fast', "
    "'fast', 'fast', 'fast', 'fast', 'fast', 'fast', 'fast']."
  )
  with pytest.raises(ValueError, match=re.escape('non-finite')):
    env.step(np.full(12, np.nan))


@pytest.mark.parametrize(
  'rule, falls_at_once', [('body_contact', True), ('tipped_or_stuck', False)]
)
def test_a_rat_lowered_onto_its_chest_falls_by_its_contacts(
  rule, falls_at_once
):
  env = rat_suite.load('flat', fall_rule=rule, seed=0)
  env.reset()
  # The torso origin 12 mm up (standing: 49 mm): the chest in the floor.
  with env.physics.reset_context():
    env.physics.data.qpos[2] = 0.012
  time_step = env.step(np.zeros(12))
  assert time_step.last() == falls_at_once
  assert time_step.discount == (0.0 if falls_at_once else 1.0)
  assert bool(env.task.rule.episode.fell[0]) == falls_at_once


def test_a_latency_variation_is_drawn_each_episode_and_clipped():
  # On flat, with nothing else random, the latency is the episode's only
  # draw: RandomState(seed).uniform(-2, 6) in turn, rounded, clipped to
  # [0, 3].
  env = rat_suite.load(
    'flat',
    latency_steps=distributions.Uniform(-2, 6),
    max_latency_steps=3,
    seed=4,
  )
  stream = np.random.RandomState(4)
  drawn = []
  for _ in range(12):
    env.reset()
    draw = stream.uniform(-2, 6)
    drawn.append(draw)
    want = int(np.clip(np.round(draw), 0, 3))
    assert env.task.episode_latency_steps == want
  assert min(drawn) < -0.5 and max(drawn) > 3.5  # Both bounds were hit.
  assert env.task.sensor_draw is None  # No sensor noise: nothing drawn.


def test_the_rat_starts_standing_just_above_the_ground_at_rest():
  # Standing height 0.045 (neutral foot below the hip) + 0.004 (foot
  # radius) = 0.049 m, dropped from 1 mm above it; no settling here.
  env = rat_suite.load('flat', settle_steps=0, initial_joint_noise=0.05, seed=2)
  env.reset()
  physics, task = env.physics, env.task
  free = physics.data.qpos[:7]
  start_x, start_y = task.arena.start_position
  np.testing.assert_allclose(free[:3], (start_x, start_y, 0.050), atol=1e-12)
  np.testing.assert_array_equal(free[3:], (1.0, 0.0, 0.0, 0.0))
  np.testing.assert_array_equal(physics.data.qvel, 0.0)
  # The joints: standing angles plus the episode's noise, its only draw.
  noise = np.random.RandomState(2).normal(0, 0.05, size=8)
  joints = physics.bind(task.walker.observable_joints).qpos
  np.testing.assert_allclose(joints, task.standing_angles + noise, atol=1e-12)
  # The servos hold the standing pose, without the noise.
  np.testing.assert_array_equal(
    physics.data.ctrl[task.index.actuator_ids], task.standing_angles
  )


def test_a_late_servo_holds_the_standing_pose_until_the_first_command():
  env = rat_suite.load('flat', latency_steps=2, seed=0)
  env.reset()
  task = env.task

  def ctrl():
    return env.physics.data.ctrl[task.index.actuator_ids].copy()

  action = fixed_policies.pure_bezier_action('authors')
  # Two steps 2 late: the servos still act on the standing pose.
  for _ in range(2):
    env.step(action)
    np.testing.assert_array_equal(ctrl(), task.standing_angles)
  env.step(action)  # The first command arrives.
  assert not np.allclose(ctrl(), task.standing_angles)


@pytest.mark.parametrize(
  'settings, message',
  [
    (dict(episode_steps=0), 'episode_steps must be an integer >= 1, got 0.'),
    (dict(settle_steps=-1), 'settle_steps must be an integer >= 0, got -1.'),
    (
      dict(initial_joint_noise=-0.1),
      'initial_joint_noise (radians) must be a number >= 0, got -0.1.',
    ),
    (
      dict(command_period_steps=0),
      'command_period_steps must be an integer >= 1, got 0.',
    ),
    (
      dict(latency_steps=distributions.Uniform(0, 2)),
      'max_latency_steps must be given when latency_steps is a variation: '
      'it sizes the servo buffer.',
    ),
    (
      dict(latency_steps=distributions.Uniform(0, 2), max_latency_steps=-1),
      'max_latency_steps must be an integer >= 0, got -1.',
    ),
    (dict(latency_steps=-1), 'latency_steps must be an integer >= 0, got -1.'),
    (
      dict(goal_direction=(0, 0)),
      'goal_direction must be a non-zero (x, y) pair, got (0, 0).',
    ),
    (
      dict(goal_direction=(1, 2, 3)),
      'goal_direction must be a non-zero (x, y) pair, got (1, 2, 3).',
    ),
    (
      dict(goal_direction=(float('nan'), 1)),
      'goal_direction must be a non-zero (x, y) pair, got (nan, 1).',
    ),
    (
      dict(action_filter=-0.1),
      'action_filter must be a number >= 0, got -0.1.',
    ),
    (
      dict(action_filter=1.0),
      'action_filter (the weight of the previous command) must be in [0, 1), '
      'got 1.0.',
    ),
  ],
)
def test_a_bad_task_setting_is_refused_naming_it(settings, message):
  with pytest.raises(ValueError) as caught:
    rat_suite.load('flat', **settings)
  assert str(caught.value) == message


def test_the_smallest_settings_allowed_build():
  env = rat_suite.load(
    'flat', episode_steps=1, settle_steps=0, command_period_steps=1
  )
  assert env.reset().first() and env.step(np.zeros(12)).last()


def test_a_controller_that_is_no_action_interface_is_refused():
  task = rat_suite.load('flat').task
  with pytest.raises(TypeError) as caught:
    locomotion.Locomotion(rat.Rat(), type(task.arena)(), object())
  assert str(caught.value) == (
    'controller must be a rat_suite.control ActionInterface, got object.'
  )


def test_the_composer_rule_keeps_no_traces_and_a_batch_rule_does():
  env = rat_suite.load('flat', episode_steps=5)
  env.reset()
  own = env.task.rule.episode
  # One rat, no traces (the composer environment has no use for them).
  assert own.positions.shape == (1, 1, 2) and own.gait.shape[0] == 0
  traced = env.task.make_step_rule(2).episode
  assert traced.positions.shape == (2, 6, 2) and traced.gait.shape[0] == 0
  gait = env.task.make_step_rule(2, record_gait=True).episode
  assert gait.gait.shape[:2] == (2, 5)
  bare = env.task.make_step_rule(3, record_traces=False).episode
  assert bare.positions.shape == (3, 1, 2)


@pytest.mark.parametrize('sleep', [True, False])
def test_sleep_sets_mujocos_flag_alone(sleep):
  env = rat_suite.load('flat', sleep=sleep)
  env.reset()
  flags = env.physics.model.opt.enableflags
  assert flags == (int(mujoco.mjtEnableBit.mjENBL_SLEEP) if sleep else 0)


def test_the_goal_direction_is_a_unit_vector():
  task = rat_suite.load('flat', goal_direction=(3, 4)).task
  np.testing.assert_allclose(task.goal_direction, (0.6, 0.8), rtol=1e-15)


def test_the_walkers_sensors_by_name_and_the_task_reads_them():
  # The task reads the walker's sensors by element, but they are named for a
  # user's `physics.named` (the model's own IMU and foot sensors come first).
  env = rat_suite.load('flat')
  env.reset()
  model = env.physics.model
  names = [model.sensor(i).name for i in range(model.nsensor)]
  legs = [
    f'{leg}_{joint}'
    for leg in ('fl', 'fr', 'rl', 'rr')
    for joint in ('hip', 'knee')
  ]
  assert names[9:] == (
    ['rat/torso_position', 'rat/torso_zaxis']
    + [f'rat/{j}_angle' for j in legs]
    + [f'rat/{j}_speed' for j in legs]
    + [f'rat/{j}_force' for j in legs]
    + [f'rat/{leg}_foot_position' for leg in ('fl', 'fr', 'rl', 'rr')]
  )
  # The task's reading is the walker's sensors' values, in layout order.
  env.step(np.zeros(env.action_spec().shape))
  walker, physics = env.task.walker, env.physics
  reading = physics.data.sensordata[env.task.index.reading]
  for part, sensors in (
    ('torso_position', [walker.torso_position_sensor]),
    ('torso_zaxis', [walker.torso_zaxis_sensor]),
    ('joint_angles', walker.joint_angle_sensors),
    ('joint_velocities', walker.joint_speed_sensors),
    ('actuator_forces', walker.actuator_force_sensors),
    ('foot_positions', walker.foot_position_sensors),
  ):
    np.testing.assert_array_equal(
      reading[layout.READING[part]], physics.bind(sensors).sensordata
    )
  np.testing.assert_array_equal(env.task.rule.episode.readings[0], reading)
