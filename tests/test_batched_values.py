"""The batched environment's bookkeeping by value: its specs, and the
metrics and gait report of each rat's own episode, for rats whose episodes
are at different steps (stepped as subsets) and after an auto-reset.

The metrics are worked out here from the episode's recorded arrays (the
step rule's, `env.rule.episode`), and the gait report's inputs are read
from each rat's own model: what must hold for the second episode of a rat
and for a rat that was stepped less often than its neighbours.
"""

import dm_env
import mujoco
import numpy as np
import pytest

import rat_suite
from rat_suite import batched
from rat_suite import metrics as metrics_lib
from rat_suite.control import fixed_policies
from rat_suite.tasks import layout

STEPS = 6  # Steps an episode.


def _env(batch_size=3, **settings):
  return batched.BatchedLocomotion(
    lambda: rat_suite.load(
      'flat', episode_steps=STEPS, randomisation='sim2real', **settings
    ),
    batch_size,
    seed=5,
    record_gait=True,
  )


def test_the_specs_of_three_rats():
  env = _env()
  assert env.observation_spec() == {
    name: dm_env.specs.Array((3, size), np.float64, name)
    for name, size in (
      ('prev_action', 12),
      ('prev_reward', 1),
      ('rat/sensors_world_linvel', 3),
      ('rat/sensors_gyro', 3),
      ('rat/sensors_framequat', 4),
      ('rat/sensors_foot_touch', 4),
    )
  }
  action = env.action_spec()
  assert (action.shape, action.dtype, action.name) == (
    (3, 12),
    np.float64,
    'action',
  )
  np.testing.assert_array_equal(action.minimum, -1.0)
  np.testing.assert_array_equal(action.maximum, 1.0)
  assert env.reward_spec() == dm_env.specs.Array((3,), np.float64, 'reward')
  # dm_env's spec equality ignores names: each is checked by itself.
  assert env.reward_spec().name == 'reward'
  assert env.reward_spec().dtype == np.float64
  assert {n: s.name for n, s in env.observation_spec().items()} == {
    n: n for n in env.observation_spec()
  }
  discount = env.discount_spec()
  assert (discount.shape, discount.dtype, discount.name) == (
    (3,),
    np.float64,
    'discount',
  )
  assert (discount.minimum, discount.maximum) == (0.0, 1.0)
  joint = batched.BatchedLocomotion(
    lambda: rat_suite.load('flat', controller='joint', include_phases=True), 2
  )
  assert joint.action_spec().shape == (2, 8)
  assert joint.observation_spec()['leg_phases'].shape == (2, 4)


def _by_hand(env, i):
  """Rat i's metrics, from its episode's arrays."""
  episode = env.rule.episode
  t = int(episode.step_counts[i])
  along = (episode.positions[i, : t + 1] - episode.positions[i, 0]) @ [1, 0]
  return dict(
    steps=t,
    advance_distance=along[-1],
    max_advance=along.max(),
    accelerometer_std=tuple(episode.accelerations[i, :t].std(axis=0)),
    max_climb=max(
      0.0, (episode.heights[i, : t + 1] - episode.heights[i, 0]).max()
    ),
    duration_s=t * 0.002,
    fell=bool(episode.fell[i]),
  )


def _assert_metrics(env, i):
  got = env.episode_metrics(i)
  for name, value in _by_hand(env, i).items():
    np.testing.assert_allclose(getattr(got, name), value, err_msg=name)


def test_each_rats_own_episode_at_its_own_step():
  env = _env()
  action = fixed_policies.pure_bezier_action('authors')
  env.reset()
  # Rat 0 takes 4 steps, rat 1 two, rat 2 one.
  for ids in ([0, 1, 2], [0, 1], [0], [0]):
    env.step(np.repeat(action[None], len(ids), axis=0), ids)
  assert [env.episode_steps_taken(i) for i in range(3)] == [4, 2, 1]
  for i in range(3):
    _assert_metrics(env, i)
  assert env.episode_metrics(0).advance_distance != (
    env.episode_metrics(1).advance_distance
  )
  # Rat 0 ends its episode, then starts the next: its metrics are of the
  # episode that ended until the first step of the new one.
  env.step(np.repeat(action[None], 2, axis=0), [0, 2])
  last = env.step(action[None], [0])
  assert last.step_type[0] == dm_env.StepType.LAST
  ended = env.episode_metrics(0)
  assert ended.steps == STEPS
  _assert_metrics(env, 0)
  first = env.step(action[None], [0])
  assert first.step_type[0] == dm_env.StepType.FIRST
  env.step(action[None], [0])
  assert env.episode_steps_taken(0) == 1
  _assert_metrics(env, 0)
  assert env.episode_metrics(0).steps == 1
  for i in (1, 2):
    _assert_metrics(env, i)


def test_the_gait_report_reads_each_rats_own_trace_and_model(monkeypatch):
  env = _env()
  action = fixed_policies.pure_bezier_action('authors')
  env.reset()
  for ids in ([0, 1, 2], [0, 2], [2]):
    env.step(np.repeat(action[None], len(ids), axis=0), ids)
  calls = {}

  def shaft_torques(forces, velocities, damping, gear_slope, gear_limit):
    calls['torques'] = (forces, velocities, damping, gear_slope, gear_limit)
    return np.full_like(forces, 7.0)

  def gait_realism(*args):
    calls['gait'] = args
    return 'report'

  monkeypatch.setattr(metrics_lib, 'shaft_torques', shaft_torques)
  monkeypatch.setattr(metrics_lib, 'gait_realism', gait_realism)
  nominal = env.task.nominal
  for i, t in ((1, 1), (2, 3), (0, 2)):
    assert env.gait_realism(i) == 'report'
    trace = env.rule.episode.gait[i, :t]
    model = env._models[i]  # pylint: disable=protected-access
    forces, velocities, damping, slope, limit = calls['torques']
    np.testing.assert_array_equal(
      forces, trace[:, layout.READING['actuator_forces']]
    )
    np.testing.assert_array_equal(
      velocities, trace[:, layout.READING['joint_velocities']]
    )
    np.testing.assert_array_equal(damping, model.dof_damping[nominal.dof_ids])
    np.testing.assert_array_equal(
      slope, model.actuator_biasprm[nominal.gear_ids, 2]
    )
    np.testing.assert_array_equal(
      limit, model.actuator_forcerange[nominal.gear_ids, 1]
    )
    angles, speeds, torques, touch, feet, dt, mass, distance, max_speed = calls[
      'gait'
    ]
    np.testing.assert_array_equal(
      angles, trace[:, layout.READING['joint_angles']]
    )
    np.testing.assert_array_equal(speeds, velocities)
    np.testing.assert_array_equal(torques, np.full((t, 8), 7.0))
    np.testing.assert_array_equal(touch, trace[:, layout.READING['foot_touch']])
    np.testing.assert_array_equal(
      feet, trace[:, layout.READING['foot_positions']].reshape(t, 4, 3)
    )
    assert dt == 0.002
    assert mass == pytest.approx(float(model.body_mass[nominal.body_ids].sum()))
    assert distance == env.episode_metrics(i).advance_distance
    assert max_speed == env.task.walker.servo.max_speed
  # The rats' models differ (sim2real draws each rat's own masses).
  masses = [float(m.body_mass[nominal.body_ids].sum()) for m in env._models]  # pylint: disable=protected-access
  assert len(set(masses)) == 3


def test_the_gait_report_needs_the_record_and_a_step():
  env = _env(batch_size=2)
  env.reset()
  with pytest.raises(ValueError) as caught:
    env.gait_realism(1)
  assert str(caught.value) == (
    "Rat 1's episode has no step yet: the gait-realism report needs at "
    'least one.'
  )
  plain = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 1)
  plain.reset()
  plain.step(np.zeros((1, 12)))
  with pytest.raises(ValueError) as caught:
    plain.gait_realism(0)
  assert str(caught.value) == (
    'Build the environment with record_gait=True for the gait-realism report.'
  )


def test_a_step_where_one_rat_restarts_and_the_other_steps_on():
  action = fixed_policies.pure_bezier_action('authors')
  mixed, alone = _env(batch_size=2), _env(batch_size=2)
  for env in (mixed, alone):
    env.reset()
    env.step(np.repeat(action[None], 2, axis=0))
  # Rat 0 ends its episode alone; rat 1 stays one step in.
  for env in (mixed, alone):
    for _ in range(STEPS - 1):
      env.step(action[None], [0])
  assert [mixed.episode_steps_taken(i) for i in range(2)] == [STEPS, 1]
  # One call: rat 0 restarts (its action ignored), rat 1 takes its 2nd step.
  both = mixed.step(np.stack([np.zeros(12), action]), [0, 1])
  np.testing.assert_array_equal(
    both.step_type, [dm_env.StepType.FIRST, dm_env.StepType.MID]
  )
  # Rat 1 alone, in the twin environment: the same step, bit for bit.
  one = alone.step(action[None], [1])
  assert both.reward[0] == 0.0 and both.discount[0] == 1.0
  assert both.reward[1] == one.reward[0] and both.reward[1] != 0.0
  assert both.discount[1] == one.discount[0] == 1.0
  for name, value in both.observation.items():
    np.testing.assert_array_equal(value[1], one.observation[name][0])
  # Rat 0's observation is its new episode's first: no action, no reward.
  np.testing.assert_array_equal(both.observation['prev_action'][0], 0.0)
  np.testing.assert_array_equal(both.observation['prev_reward'][0], 0.0)
  assert both.step_type.dtype == np.int32
  assert mixed.episode_steps_taken(0) == 0
  assert mixed.episode_steps_taken(1) == 2


def test_a_reset_of_some_rats_leaves_the_others_where_they_are():
  env = _env(batch_size=3)
  env.reset()
  action = fixed_policies.pure_bezier_action('authors')
  for _ in range(2):
    env.step(np.repeat(action[None], 3, axis=0))
  first = env.reset(env_id=[2, 0], seeds=[11, 12])
  np.testing.assert_array_equal(first.step_type, [dm_env.StepType.FIRST] * 2)
  np.testing.assert_array_equal(first.reward, [0.0, 0.0])
  np.testing.assert_array_equal(first.discount, [1.0, 1.0])
  assert first.step_type.dtype == np.int32
  assert [env.episode_steps_taken(i) for i in range(3)] == [0, 2, 0]
  with pytest.raises(ValueError) as caught:
    env.reset(env_id=[0, 1], seeds=[1])
  assert str(caught.value) == 'Need one seed per rat: 2 rats, 1 seeds.'
  with pytest.raises(ValueError) as caught:
    env.step([['a'] * 12] * 3)
  assert str(caught.value).startswith("Actions must be numeric, got [['a'")


def test_a_diverged_simulation_is_an_error_naming_the_rat():
  env = _env(batch_size=3)
  env.reset()
  env.step(np.zeros((3, 12)))
  # MuJoCo finds the bad velocity (at DOF 0: its warning's lastinfo is 0),
  # counts a warning and resets that rat's simulation by itself; the
  # environment looks at the counts when an episode ends (a cheap check).
  env.physics_batch.bind('qvel')[1, 0] = np.nan
  for _ in range(STEPS - 2):
    env.step(np.zeros((3, 12)))
  with pytest.raises(batched.PhysicsDivergedError) as caught:
    env.step(np.zeros((3, 12)))
  assert str(caught.value) == (
    'The physics of rat 1 diverged (mjWARN_BADQVEL) after 6 steps: check '
    'the policy and the model settings.'
  )


def test_rats_not_stepped_do_not_move():
  action = fixed_policies.pure_bezier_action('authors')
  busy, idle = _env(batch_size=2), _env(batch_size=2)
  for env in (busy, idle):
    env.reset()
    env.step(np.repeat(action[None], 2, axis=0))
  for _ in range(3):  # Rat 0 alone: rat 1's simulation must stand still.
    busy.step(action[None], [0])
  got, want = busy.step(action[None], [1]), idle.step(action[None], [1])
  for name, value in want.observation.items():
    np.testing.assert_array_equal(got.observation[name], value, err_msg=name)
  assert got.reward[0] == want.reward[0]
  # The same with the whole batch named in order: one call for every rat.
  np.testing.assert_array_equal(
    busy.step(np.repeat(action[None], 2, axis=0), [0, 1]).step_type, [1, 1]
  )


@pytest.mark.parametrize(
  'env_id', [[3], [-1], [0, 0], [[0, 1]], [0.0, 1.0], [0, 1, 2, 3]]
)
def test_env_ids_outside_the_batch_are_refused(env_id):
  env = _env(batch_size=3)
  env.reset()
  with pytest.raises(ValueError) as caught:
    env.reset(env_id=env_id)
  assert str(caught.value) == (
    f'env_id must be distinct integers in [0, 3), got {env_id!r}.'
  )


@pytest.mark.parametrize(
  'rule, falls_at_once', [('body_contact', True), ('tipped_or_stuck', False)]
)
def test_a_rat_lowered_onto_its_chest_falls_by_its_own_contacts(
  rule, falls_at_once
):
  env = batched.BatchedLocomotion(
    lambda: rat_suite.load('flat', episode_steps=STEPS, fall_rule=rule),
    2,
    seed=5,
  )
  env.reset()
  # Rat 1's torso origin 12 mm up (standing: 49 mm): its chest in the floor.
  env.physics_batch.bind('qpos')[1, 2] = 0.012
  step = env.step(np.zeros((2, 12)))
  mask = env.task.rule.settings.index.body_geom_mask
  own = [env._contacts(i) for i in range(2)]  # pylint: disable=protected-access
  # Rat 0 stands on its four feet; rat 1 touches the floor with its body too.
  assert len(own[0]) == 4 and not mask[own[0]].any()
  assert mask[own[1]].any()
  if falls_at_once:  # The contact rule: a body contact is a fall at once.
    np.testing.assert_array_equal(step.step_type, [1, 2])
    np.testing.assert_array_equal(step.discount, [1.0, 0.0])
  else:  # Low, but stuck only after 1 s; a body contact alone is no fall.
    np.testing.assert_array_equal(step.step_type, [1, 1])
    np.testing.assert_array_equal(step.discount, [1.0, 1.0])
  np.testing.assert_array_equal(env.rule.episode.fell, [False, falls_at_once])
  assert [env.episode_metrics(i).fell for i in range(2)] == [
    False,
    falls_at_once,
  ]


def test_the_gait_report_of_a_servo_without_gears(monkeypatch):
  # The ideal servo has no gearbox actuators: no slope, no limit to hand on.
  env = batched.BatchedLocomotion(
    lambda: rat_suite.load(
      'flat', episode_steps=STEPS, walker_kwargs={'servo': 'ideal'}
    ),
    1,
    record_gait=True,
  )
  assert len(env.task.nominal.gear_ids) == 0
  env.reset()
  env.step(np.zeros((1, 12)))
  calls = {}

  def shaft_torques(forces, velocities, damping, gear_slope, gear_limit):
    calls['gear'] = (gear_slope, gear_limit)
    return np.zeros_like(forces)

  monkeypatch.setattr(metrics_lib, 'shaft_torques', shaft_torques)
  env.gait_realism(0)
  assert calls['gear'] == (0.0, 0.0)


def test_the_divergence_message_names_every_warning_or_the_reward():
  env = _env(batch_size=2)
  env.reset()
  env.step(np.zeros((2, 12)))
  ids = np.array([0, 1])
  check = env._check_divergence  # pylint: disable=protected-access
  check(ids, np.zeros(2))  # No warning, finite rewards: nothing to say.
  with pytest.raises(batched.PhysicsDivergedError) as caught:
    check(ids, np.array([0.0, np.inf]))
  assert str(caught.value) == (
    'The physics of rat 1 diverged (non-finite reward) after 1 steps: '
    'check the policy and the model settings.'
  )
  # MuJoCo's counts (rats, warnings, (lastinfo, number)): rat 0 counted a
  # bad position and a bad acceleration; warnings it does not watch stay out.
  warnings = env.physics_batch.warning
  warnings[0, int(mujoco.mjtWarning.mjWARN_BADQPOS), 1] = 1
  warnings[0, int(mujoco.mjtWarning.mjWARN_BADQACC), 1] = 3
  warnings[1, int(mujoco.mjtWarning.mjWARN_CONTACTFULL), 1] = 1
  with pytest.raises(batched.PhysicsDivergedError) as caught:
    check(ids, np.zeros(2))
  assert str(caught.value) == (
    'The physics of rat 0 diverged (mjWARN_BADQACC, mjWARN_BADQPOS) after '
    '1 steps: check the policy and the model settings.'
  )
  check(np.array([1]), np.zeros(1))  # Rat 1's warning is not a divergence.


@pytest.mark.parametrize('batch_size', [0, -2, 2.0, True, '2', None])
def test_a_batch_size_that_is_not_a_positive_integer_is_refused(batch_size):
  with pytest.raises(ValueError) as caught:
    batched.BatchedLocomotion(lambda: rat_suite.load('flat'), batch_size)
  assert str(caught.value) == (
    f'batch_size must be a positive integer, got {batch_size!r}.'
  )


class _NotARat:
  task = 'a task of another suite'


@pytest.mark.parametrize(
  'make_env, kind', [(_NotARat, 'str'), (object, 'NoneType')]
)
def test_an_environment_without_the_rat_task_is_refused(make_env, kind):
  with pytest.raises(TypeError) as caught:
    batched.BatchedLocomotion(make_env, 1)
  assert str(caught.value) == (
    'make_env must build a rat_suite environment (a Locomotion task), '
    f'got {kind}.'
  )


def test_a_step_before_any_reset_starts_every_rats_episode():
  stepped, reset = _env(batch_size=2), _env(batch_size=2)
  first = stepped.step(np.ones((2, 12)))  # The actions are ignored.
  want = reset.reset()
  np.testing.assert_array_equal(first.step_type, [dm_env.StepType.FIRST] * 2)
  np.testing.assert_array_equal(first.reward, [0.0, 0.0])
  for name, value in want.observation.items():
    np.testing.assert_array_equal(first.observation[name], value, err_msg=name)
  assert [stepped.episode_steps_taken(i) for i in range(2)] == [0, 0]


def test_each_rats_leg_phases_are_of_its_own_step():
  env = batched.BatchedLocomotion(
    lambda: rat_suite.load('flat', episode_steps=STEPS, include_phases=True),
    2,
    seed=5,
  )
  env.reset()
  action = fixed_policies.pure_bezier_action('authors')
  env.step(np.repeat(action[None], 2, axis=0))
  for _ in range(2):
    last = env.step(action[None], [0])
  both = env.step(np.repeat(action[None], 2, axis=0))
  # Rat 0 took 4 steps, rat 1 two, at 2 ms a control step.
  leg_phases = env.task.controller.leg_phases
  np.testing.assert_array_equal(
    last.observation['leg_phases'][0], leg_phases(0.006)
  )
  np.testing.assert_array_equal(
    both.observation['leg_phases'][0], leg_phases(0.008)
  )
  np.testing.assert_array_equal(
    both.observation['leg_phases'][1], leg_phases(0.004)
  )
