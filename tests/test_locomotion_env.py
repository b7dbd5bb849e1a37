"""The locomotion task through `rat_suite.load`: dm_env specs, reward,
termination, determinism and errors."""

import dm_env
from dm_env import specs
import numpy as np
import pytest

import rat_suite
from rat_suite.tasks import locomotion

SHORT = dict(episode_steps=40)


@pytest.fixture(scope='module')
def flat_env():
  return rat_suite.load('flat', seed=0, **SHORT)


def _run(env, actions):
  time_step = env.reset()
  observations = [time_step.observation]
  for action in actions:
    time_step = env.step(action)
    observations.append(time_step.observation)
  return observations, time_step


def test_registry_lists_flat_and_tags():
  assert 'flat' in rat_suite.ALL
  assert 'flat' in rat_suite.names_by_tag(rat_suite.tags.PAPER_SCENE)
  with pytest.raises(ValueError, match='valid tags'):
    rat_suite.names_by_tag('nope')


def test_unknown_name_lists_valid_ones():
  with pytest.raises(ValueError, match="Unknown rat_suite task 'nope'.*flat"):
    rat_suite.load('nope')


def test_is_a_dm_env_with_conventional_specs(flat_env):
  assert isinstance(flat_env, dm_env.Environment)
  action_spec = flat_env.action_spec()
  assert isinstance(action_spec, specs.BoundedArray)
  assert action_spec.shape == (12,)
  np.testing.assert_array_equal(action_spec.minimum, -1.0)
  np.testing.assert_array_equal(action_spec.maximum, 1.0)
  assert flat_env.reward_spec().shape == ()
  discount = flat_env.discount_spec()
  assert isinstance(discount, specs.BoundedArray)
  assert (discount.minimum, discount.maximum) == (0.0, 1.0)
  obs_spec = flat_env.observation_spec()
  expected = {
    'prev_action': (12,),
    'prev_reward': (1,),
    'rat/sensors_world_linvel': (3,),
    'rat/sensors_gyro': (3,),
    'rat/sensors_framequat': (4,),
    'rat/sensors_foot_touch': (4,),
  }
  assert {k: v.shape for k, v in obs_spec.items()} == expected


def test_reset_and_step_follow_dm_env(flat_env):
  time_step = flat_env.reset()
  assert time_step.first() and time_step.reward is None
  assert time_step.discount is None
  for spec_name, spec in flat_env.observation_spec().items():
    spec.validate(time_step.observation[spec_name])
  time_step = flat_env.step(np.zeros(12))
  assert time_step.mid()
  assert isinstance(time_step.reward, float)
  assert time_step.discount == 1.0


def test_flat_state_is_27_d_in_paper_order(flat_env):
  flat_env.reset()
  action = np.linspace(-0.5, 0.5, 12)
  time_step = flat_env.step(action)
  state = rat_suite.flat_state(time_step.observation)
  assert state.shape == (27,)
  assert rat_suite.state_size(12) == 27
  np.testing.assert_allclose(state[:12], action)
  assert state[12] == pytest.approx(time_step.reward)
  obs = time_step.observation
  np.testing.assert_array_equal(state[13:16], obs['rat/sensors_world_linvel'])
  np.testing.assert_array_equal(state[16:19], obs['rat/sensors_gyro'])
  np.testing.assert_array_equal(state[19:23], obs['rat/sensors_framequat'])
  np.testing.assert_array_equal(state[23:27], obs['rat/sensors_foot_touch'])
  # The quaternion of a rat standing upright is about (1, 0, 0, 0).
  assert state[19] > 0.99


def test_phase_observable_optional():
  env = rat_suite.load('flat', seed=0, include_phases=True, **SHORT)
  time_step = env.reset()
  np.testing.assert_allclose(
    time_step.observation['leg_phases'], [0.0, 1.0, 1.0, 0.0]
  )
  assert rat_suite.flat_state(time_step.observation).shape == (31,)


def test_episode_length_and_time_limit_discount():
  env = rat_suite.load('flat', seed=0, episode_steps=7)
  time_step = env.reset()
  steps = 0
  while not time_step.last():
    time_step = env.step(np.zeros(12))
    steps += 1
  assert steps == 7
  assert time_step.discount == 1.0  # A time limit, not a terminal state.


def test_control_timestep_setting():
  env = rat_suite.load('flat', seed=0, control_timestep=0.01, **SHORT)
  assert env.control_timestep() == pytest.approx(0.01)
  env.reset()
  t0 = env.physics.time()
  env.step(np.zeros(12))
  assert env.physics.time() - t0 == pytest.approx(0.01)


def test_env_reward_uses_world_forward_velocity(flat_env):
  """Setting the torso's velocity by hand gives Eq. 7 of that velocity."""
  flat_env.reset()
  physics = flat_env.physics
  task = flat_env.task
  for velocity, expected in ((0.1, 0.4), (0.35, -0.1), (0.6, -0.1)):
    physics.data.qvel[:] = 0
    physics.data.qvel[0] = velocity
    physics.forward()
    task.after_step(physics, None)
    assert task.get_reward(physics) == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize('terminate_on_fall', [True, False])
def test_flipped_rat_terminates_with_discount_zero(terminate_on_fall):
  env = rat_suite.load(
    'flat', seed=0, terminate_on_fall=terminate_on_fall, **SHORT
  )
  env.reset()
  physics = env.physics
  # Upside down, a little above the floor.
  physics.named.data.qpos['rat/'][2] = 0.08
  physics.named.data.qpos['rat/'][3:7] = (0.0, 1.0, 0.0, 0.0)
  physics.forward()
  time_step = env.step(np.zeros(12))
  assert env.task.fallen
  if terminate_on_fall:
    assert time_step.last() and time_step.discount == 0.0
  else:  # The paper's code: no termination.
    assert time_step.mid() and time_step.discount == 1.0


def test_same_seed_same_observations():
  actions = [np.full(12, 0.3 * np.sin(i)) for i in range(30)]
  a, _ = _run(rat_suite.load('flat', seed=5, **SHORT), actions)
  b, _ = _run(rat_suite.load('flat', seed=5, **SHORT), actions)
  for obs_a, obs_b in zip(a, b):
    for key in obs_a:
      np.testing.assert_array_equal(obs_a[key], obs_b[key])


def test_resets_differ_with_initial_noise_and_repeat_without():
  env = rat_suite.load('flat', seed=1, initial_joint_noise=0.05, **SHORT)
  first = env.reset().observation['rat/sensors_foot_touch']
  second = env.reset().observation['rat/sensors_foot_touch']
  assert not np.array_equal(first, second)
  plain = rat_suite.load('flat', seed=1, **SHORT)
  np.testing.assert_array_equal(
    plain.reset().observation['rat/sensors_framequat'],
    plain.reset().observation['rat/sensors_framequat'],
  )


def test_starts_standing_at_rest(flat_env):
  time_step = flat_env.reset()
  obs = time_step.observation
  assert np.all(obs['rat/sensors_foot_touch'] > 0)
  assert np.abs(obs['rat/sensors_world_linvel']).max() < 0.05
  height = flat_env.physics.named.data.xpos['rat/torso'][2]
  assert height == pytest.approx(locomotion.standing_height(), abs=0.004)


def test_wrong_action_shape_is_a_clear_error(flat_env):
  flat_env.reset()
  with pytest.raises(ValueError, match=r'shape.*\(12,\)'):
    flat_env.step(np.zeros(8))


def test_nan_action_is_a_clear_error(flat_env):
  flat_env.reset()
  action = np.zeros(12)
  action[3] = np.nan
  with pytest.raises(ValueError, match='(?i)nan|finite'):
    flat_env.step(action)


def test_out_of_range_action_is_clipped(flat_env):
  flat_env.reset()
  time_step = flat_env.step(np.full(12, 5.0))
  np.testing.assert_array_equal(time_step.observation['prev_action'], 1.0)


@pytest.mark.parametrize(
  'kwargs, match',
  [
    (dict(episode_steps=0), 'episode_steps'),
    (dict(goal_direction=(0, 0)), 'goal_direction'),
    (dict(max_tilt_deg=0), 'max_tilt_deg'),
    (dict(settle_steps=-1), 'settle_steps'),
    (dict(arena_kwargs=dict(length_ahead=-1)), 'length_ahead'),
  ],
)
def test_bad_settings_are_clear_errors(kwargs, match):
  with pytest.raises(ValueError, match=match):
    rat_suite.load('flat', **kwargs)


def test_reward_terms_logged(flat_env):
  flat_env.reset()
  flat_env.step(np.zeros(12))
  terms = flat_env.task.reward_terms
  assert set(terms) == {'forward_velocity', 'overspeed_penalty'}


@pytest.mark.parametrize(
  'kwargs, match',
  [
    (dict(speed=3), r"Unknown task setting\(s\) \['speed'\].*episode_steps"),
    (
      dict(arena_kwargs=dict(bogus=1)),
      r'Unknown Flat setting\(s\).*length_ahead',
    ),
    (
      dict(walker_kwargs=dict(legs=6)),
      r'Unknown walker setting\(s\).*servo_gain',
    ),
    (dict(reward_config=dict(weight=2)), 'velocity_weight'),
    (dict(reward_config=3), 'RewardConfig'),
  ],
)
def test_unknown_settings_name_the_allowed_ones(kwargs, match):
  with pytest.raises(ValueError, match=match):
    rat_suite.load('flat', **kwargs)


def test_reward_config_as_a_mapping():
  env = rat_suite.load('flat', reward_config=dict(velocity_weight=2.0), **SHORT)
  assert env.task.reward_config.velocity_weight == 2.0


@pytest.mark.parametrize('task', rat_suite.ALL)
@pytest.mark.parametrize(
  'controller, size',
  [('bezier', 12), ('rahme', 10), ('foot_position', 8), ('joint', 8)],
)
def test_every_controller_on_every_task(task, controller, size):
  env = rat_suite.load(task, controller=controller, seed=0, episode_steps=3)
  assert env.action_spec().shape == (size,)
  time_step = env.reset()
  assert time_step.observation['prev_action'].shape == (size,)
  time_step = env.step(np.full(size, 0.5))
  assert rat_suite.flat_state(time_step.observation).shape == (size + 15,)
  with pytest.raises(ValueError, match='shape'):
    env.step(np.zeros(size + 1))


def test_phase_clock_restarts_with_each_episode():
  env = rat_suite.load('flat', seed=0, include_phases=True, episode_steps=500)
  env.reset()
  for _ in range(37):
    time_step = env.step(np.zeros(12))
  # 37 steps of 0.005: the clock has moved on ...
  np.testing.assert_allclose(
    time_step.observation['leg_phases'], np.array([0, 1, 1, 0]) + 37 * 0.005
  )
  # ... and a new episode starts it again.
  np.testing.assert_allclose(
    env.reset().observation['leg_phases'], [0.0, 1.0, 1.0, 0.0]
  )


def test_action_filter_gives_rahmes_exponential_command_by_hand():
  """w = 0.7: commands 0.3 a, 0.51 a, 0.657 a for a constant action a; the
  state's previous action stays the policy's own."""
  env = rat_suite.load(
    'flat', controller='joint', action_filter=0.7, episode_steps=5
  )
  plain = rat_suite.load('flat', controller='joint', episode_steps=5)
  env.reset()
  plain.reset()
  action = np.full(8, 0.4)
  for expected_fraction in (0.3, 0.51, 0.657):
    time_step = env.step(action)
    command = plain.task.controller.joint_targets_batch(
      expected_fraction * action[None], np.array([0.0])
    )[0]
    np.testing.assert_allclose(
      env.physics.data.ctrl[:8], command, rtol=0, atol=1e-12
    )
    np.testing.assert_array_equal(time_step.observation['prev_action'], action)
  # A new episode starts from a zero command again.
  env.reset()
  env.step(action)
  np.testing.assert_allclose(
    env.physics.data.ctrl[:8],
    plain.task.controller.joint_targets_batch(
      0.3 * action[None], np.array([0.0])
    )[0],
    atol=1e-12,
  )
  with pytest.raises(ValueError, match=r'action_filter.*\[0, 1\)'):
    rat_suite.load('flat', action_filter=1.0)


def test_same_seed_same_episode_on_random_terrain_with_start_noise():
  """'random' draws a terrain and a noisy start pose from the seed: the same
  seed replays the episode bit for bit, another seed gives another one."""
  kwargs = dict(episode_steps=40, initial_joint_noise=0.05)
  actions = [np.full(12, 0.5 * np.sin(0.3 * i)) for i in range(40)]

  def episode(seed):
    env = rat_suite.load('random', seed=seed, **kwargs)
    observations, _ = _run(env, actions)
    model = env.physics.model
    terrain = np.concatenate([model.geom_pos.ravel(), model.geom_size.ravel()])
    return observations, terrain

  first, first_terrain = episode(11)
  again, again_terrain = episode(11)
  other, other_terrain = episode(12)
  np.testing.assert_array_equal(first_terrain, again_terrain)
  for a, b in zip(first, again):
    for key in a:
      np.testing.assert_array_equal(a[key], b[key])
  assert not np.array_equal(first_terrain, other_terrain)
  for key in ('rat/sensors_framequat', 'rat/sensors_world_linvel'):
    assert not np.array_equal(first[-1][key], other[-1][key])
