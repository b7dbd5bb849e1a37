"""The step rule as one object (`step_rule.StepRule`) across steps and
episodes, on a fake simulation: its sensordata is the reading itself, its
ctrl columns the 8 servos. Values against hand-worked cases."""

import inspect

import numpy as np
import pytest
import step_rule_fakes

from rat_suite.control import kernels
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import outcome
from rat_suite.tasks import step_rule
from rat_suite.walkers import rat_constants

_RANGES = rat_constants.LEG_GEOMETRY.joint_range_array
_OFFSET = _RANGES.mean(axis=1)
_SLOPE = (_RANGES[:, 1] - _RANGES[:, 0]) / 2.0


def _joint_targets(action):
  """The joint interface by hand: each servo's range mapped from [-1, 1]."""
  return _OFFSET + _SLOPE * np.asarray(action)


def _reading(x=0.0, z=0.05, up_z=1.0, vx=0.0):
  reading = np.zeros(layout.READING_SIZE)
  reading[layout.READING['world_linvel']] = (vx, 0.0, 0.0)
  reading[layout.READING['torso_zaxis']] = (0.0, np.sqrt(1 - up_z**2), up_z)
  reading[layout.READING['torso_position']] = (x, 0.0, z)
  reading[layout.READING['gyro']] = (0.1, 0.2, 0.3)
  return reading


def _rule(batch_size=1, **settings):
  rule = step_rule.StepRule(
    step_rule_fakes.rule_settings(**settings), batch_size
  )
  for i in range(batch_size):
    _begin(rule, i)
  return rule


def _begin(rule, i, latency=0):
  rule.begin_episode(
    i,
    _reading(x=10.0 * i),
    latency_steps=latency,
    draw=None,
    ground=lambda x, y: 0.0,
    random_state=np.random.RandomState(i),
  )


def _step(rule, rows, actions, readings):
  rows = np.asarray(rows, dtype=np.int64)
  ctrl = np.zeros((rule.batch_size, 8))
  rule.before_physics(rows, np.asarray(actions, dtype=np.float64), ctrl)
  sensordata = np.zeros((rule.batch_size, layout.READING_SIZE))
  for k, i in enumerate(rows.tolist()):
    sensordata[i] = readings[k]
  return ctrl, rule.after_physics(rows, sensordata)


def test_an_episode_begins_with_a_zero_action_and_reward_and_its_sensors():
  rule = _rule(2)
  state = rule.states(slice(None))
  # 8 action values, the reward, then linvel (0), gyro (0.1, 0.2, 0.3), ...
  assert state.shape == (2, 8 + 1 + 14)
  assert not state[:, :9].any()
  np.testing.assert_array_equal(state[:, 12:15], [[0.1, 0.2, 0.3]] * 2)
  # The traces start at the settled torso: x 0 and 10, height 5 cm.
  assert rule.episode.positions[:, 0, 0].tolist() == [0.0, 10.0]
  assert rule.episode.heights[:, 0].tolist() == [0.05, 0.05]


def test_a_step_writes_the_servo_targets_and_records_the_state():
  rule = _rule(1)
  action = np.linspace(-1, 1, 8)
  ctrl, result = _step(rule, [0], [action], [_reading(x=0.01, vx=0.1)])
  np.testing.assert_allclose(ctrl[0], _joint_targets(action), atol=1e-15)
  # Eq. 7: 4 * 0.1 m/s.
  assert result.reward[0] == pytest.approx(0.4, abs=1e-12)
  assert result.step_type.tolist() == [1] and result.discount.tolist() == [1.0]
  assert result.status == step_rule.StepStatus.STEPPED
  state = rule.states(slice(None))[0]
  np.testing.assert_array_equal(state[:8], action)
  assert state[8] == result.reward[0]
  assert state[9] == 0.1  # The new reading's x velocity.
  assert rule.episode.step_counts.tolist() == [1]
  assert rule.episode.positions[0, 1, 0] == 0.01


def test_a_subset_of_rats_steps_alone_in_the_order_given():
  rule = _rule(3)
  actions = np.array([np.full(8, 0.5), np.full(8, -0.5)])
  ctrl, result = _step(
    rule, [2, 0], actions, [_reading(vx=0.2), _reading(vx=0.05)]
  )
  # Row k of the actions and of the result is rat rows[k].
  np.testing.assert_allclose(ctrl[2], _joint_targets(actions[0]), atol=1e-15)
  np.testing.assert_allclose(ctrl[0], _joint_targets(actions[1]), atol=1e-15)
  assert not ctrl[1].any()
  np.testing.assert_allclose(result.reward, [0.8, 0.2], atol=1e-12)
  assert rule.episode.step_counts.tolist() == [1, 0, 1]
  assert rule.states(slice(None))[1, :9].tolist() == [0.0] * 9


def test_the_action_filter_remembers_each_rats_own_command():
  # w = 0.7 and a constant action a: commands 0.3 a, 0.51 a, 0.657 a; the
  # state's previous action stays a. Rat 1 joins at the second step, so its
  # first command is 0.3 of its action.
  rule = _rule(2, action_filter=0.7)
  a = np.full(8, 0.4)
  for k, fraction in enumerate((0.3, 0.51, 0.657)):
    rows = [0] if k == 0 else [0, 1]
    ctrl, _ = _step(rule, rows, [a] * len(rows), [_reading()] * len(rows))
    np.testing.assert_allclose(
      ctrl[0], _joint_targets(fraction * a), atol=1e-12
    )
    if k:
      np.testing.assert_allclose(
        ctrl[1], _joint_targets((0.3 if k == 1 else 0.51) * a), atol=1e-12
      )
    np.testing.assert_array_equal(rule.states(slice(0, 1))[0, :8], a)
  # A new episode of rat 0 starts from a zero command; rat 1 keeps its own.
  _begin(rule, 0)
  ctrl, _ = _step(rule, [0, 1], [a, a], [_reading()] * 2)
  np.testing.assert_allclose(ctrl[0], _joint_targets(0.3 * a), atol=1e-12)
  np.testing.assert_allclose(ctrl[1], _joint_targets(0.657 * a), atol=1e-12)


def test_timed_servos_hold_each_pulse_and_act_late():
  # A pulse every 2 steps acted on 1 step later: standing (-1), then the
  # targets of steps 0, 0, 2, 2, with action value t / 10 at step t.
  rule = _rule(1, hold_steps=2, max_latency_steps=1)
  _begin(rule, 0, latency=1)
  applied = []
  for t in range(5):
    ctrl, _ = _step(rule, [0], [np.full(8, t / 10)], [_reading()])
    applied.append(ctrl[0, 0])
  expected = [-1.0] + [
    _joint_targets(np.full(8, v))[0] for v in (0, 0, 0.2, 0.2)
  ]
  np.testing.assert_allclose(applied, expected, atol=1e-15)


def test_an_action_out_of_range_is_clipped_and_a_nan_is_named():
  rule = _rule(1)
  over = np.full(8, 0.2)
  over[3] = 1.5
  ctrl, _ = _step(rule, [0], [over], [_reading()])
  at_bound = over.copy()
  at_bound[3] = 1.0
  np.testing.assert_allclose(ctrl[0], _joint_targets(at_bound), atol=1e-15)
  # The state holds the action as used.
  np.testing.assert_array_equal(rule.states(slice(None))[0, :8], at_bound)
  bad = np.zeros(8)
  bad[5] = np.nan
  with pytest.raises(ValueError, match=r'non-finite values.*indices \[5\]'):
    _step(rule, [0], [bad], [_reading()])
  with pytest.raises(ValueError, match=r'shape \(1, 7\).*need \(1, 8\)'):
    _step(rule, [0], [np.zeros(7)], [_reading()])


def test_the_episode_ends_at_its_step_limit_with_discount_one():
  rule = _rule(1, episode_steps=3)
  types, discounts, statuses = [], [], []
  for _ in range(3):
    _, result = _step(rule, [0], [np.zeros(8)], [_reading()])
    types.append(int(result.step_type[0]))
    discounts.append(float(result.discount[0]))
    statuses.append(result.status)
  assert types == [1, 1, 2] and discounts == [1.0, 1.0, 1.0]
  assert statuses[-1] == step_rule.StepStatus.CHECK
  assert rule.episode.ended.tolist() == [True]


def test_a_fall_ends_the_episode_with_discount_zero_and_the_next_starts_clean():
  rule = _rule(2)
  tipped = _reading(up_z=0.2)  # 78 degrees: past 60.
  _, result = _step(rule, [0, 1], [np.zeros(8)] * 2, [tipped, _reading()])
  assert result.step_type.tolist() == [2, 1]
  assert result.discount.tolist() == [0.0, 1.0]
  # The episode keeps the last step's (the composer task's get_discount).
  assert rule.episode.discount.tolist() == [0.0, 1.0]
  assert rule.episode.fell.tolist() == [True, False]
  _begin(rule, 0)
  episode = rule.episode
  assert episode.fell.tolist() == [False, False]
  assert episode.ended.tolist() == [False, False]
  assert episode.step_counts.tolist() == [0, 1]
  _, result = _step(rule, [0], [np.zeros(8)], [_reading()])
  assert result.step_type.tolist() == [1] and result.discount.tolist() == [1.0]


def test_the_low_count_runs_across_steps_and_restarts_with_the_episode():
  # Stuck after 0.006 s = 3 steps low (2 cm, under 3 cm).
  rule = _rule(1, rule=falls.FallRule(min_height_m=0.03, stuck_time_s=0.006))
  low = _reading(z=0.02)
  counts, ended = [], []
  for _ in range(3):
    _, result = _step(rule, [0], [np.zeros(8)], [low])
    counts.append(int(rule.episode.low_steps[0]))
    ended.append(int(result.step_type[0]))
  assert counts == [1, 2, 3] and ended == [1, 1, 2]
  _begin(rule, 0)
  _step(rule, [0], [np.zeros(8)], [low])
  assert rule.episode.low_steps.tolist() == [1]


def test_body_contacts_are_asked_of_the_driver_rat_by_rat():
  rule = step_rule.StepRule(
    step_rule_fakes.rule_settings(rule=falls.CONTACT_RULE), 2
  )
  for i in range(2):
    _begin(rule, i)
  rows = np.arange(2, dtype=np.int64)
  rule.before_physics(rows, np.zeros((2, 8)), np.zeros((2, 8)))
  sensordata = np.stack([_reading(), _reading()])
  asked = []

  def contacts(i):
    asked.append(i)
    # Rat 1's head (geom 3) touches geom 0.
    return np.array([[3, 0]]) if i == 1 else np.zeros((0, 2), int)

  result = rule.after_physics(rows, sensordata, contacts)
  assert asked == [0, 1]
  assert result.step_type.tolist() == [1, 2]
  rule.before_physics(rows, np.zeros((2, 8)), np.zeros((2, 8)))
  with pytest.raises(ValueError, match='give contacts'):
    rule.after_physics(rows, sensordata)


@pytest.mark.parametrize(
  'kernel, structure, star',
  [
    (outcome.outcome_kernel, 'OutcomeNumbers', 'number_fields'),
    (outcome.record_kernel, 'EpisodeArrays', 'episode_fields'),
    (kernels.curve_joint_targets_kernel, 'CurveStep', 'step_fields'),
  ],
)
def test_the_kernels_take_a_structures_fields_as_their_star_parameter(
  kernel, structure, star
):
  # Callers splat the NamedTuple into the kernel's last, star parameter, and
  # the kernel names the fields by the NamedTuple: one definition of each
  # list of fields.
  function = getattr(kernel, 'py_func', kernel)
  last = list(inspect.signature(function).parameters.values())[-1]
  assert (last.name, last.kind) == (star, inspect.Parameter.VAR_POSITIONAL)
  assert f'= {structure}(*{star})' in inspect.getsource(function)


def test_the_rules_arrays_have_their_documented_shapes():
  rule = step_rule.StepRule(
    step_rule_fakes.rule_settings(
      episode_steps=5, hold_steps=2, max_latency_steps=3
    ),
    3,
    record_gait=True,
  )
  episode, memory = rule.episode, rule.memory
  size = layout.READING_SIZE
  assert episode.state.shape == (3, 8 + 1 + 14)
  assert episode.readings.shape == (3, size)
  for name in ('step_counts', 'low_steps'):
    assert getattr(episode, name).shape == (3,)
    assert getattr(episode, name).dtype == np.int64
  for name in ('fallen', 'fell', 'ended'):
    assert getattr(episode, name).dtype == np.bool_
  assert episode.positions.shape == (3, 6, 2)
  assert episode.heights.shape == (3, 6)
  assert episode.accelerations.shape == (3, 5, 3)
  assert episode.gait.shape == (3, 5, size)
  assert memory.commands.shape == (3, 8)
  assert memory.swing_actions.shape == (3, 4, 8)
  assert memory.in_swing.shape == (3, 4) and memory.in_swing.dtype == np.bool_
  # hold 2 + the largest latency 3 past targets, 8 servos each.
  assert memory.servo_history.shape == (3, 5, 8)
  plain = step_rule.StepRule(
    step_rule_fakes.rule_settings(episode_steps=5), 2, record_traces=False
  )
  assert plain.episode.gait.shape == (0, 0, size)
  assert plain.episode.accelerations.shape[1] == 0


def test_the_traces_and_the_gait_record_every_step():
  rule = step_rule.StepRule(
    step_rule_fakes.rule_settings(episode_steps=10), 2, record_gait=True
  )
  for i in range(2):
    _begin(rule, i)
  readings = []
  for t in range(3):
    step = [_reading(x=0.1 * t + i, z=0.05 + 0.001 * t) for i in range(2)]
    for i in range(2):
      step[i][layout.READING['accelerometer']] = (t, 10 + t, 20 + t + i)
    readings.append(step)
    _step(rule, [0, 1], np.zeros((2, 8)), step)
  episode = rule.episode
  for i in range(2):
    # Index 0 is the start (x 10 i); then one entry per step.
    np.testing.assert_allclose(
      episode.positions[i, :4, 0], [10.0 * i, i, 0.1 + i, 0.2 + i]
    )
    assert episode.positions[i, :4, 1].tolist() == [0.0] * 4
    np.testing.assert_allclose(
      episode.heights[i, :4], [0.05, 0.05, 0.051, 0.052]
    )
    np.testing.assert_array_equal(
      episode.accelerations[i, :3],
      [[t, 10 + t, 20 + t + i] for t in range(3)],
    )
    np.testing.assert_array_equal(
      episode.gait[i, :3], [readings[t][i] for t in range(3)]
    )
    np.testing.assert_array_equal(episode.readings[i], readings[2][i])
    assert not episode.gait[i, 3:].any()


def test_a_new_episode_forgets_everything_of_the_last():
  rule = _rule(2, action_filter=0.5, hold_steps=2, max_latency_steps=1)
  # Rat 0: a dirty episode (a fall, a filter memory, servo history, swing).
  _step(rule, [0, 1], np.full((2, 8), 0.5), [_reading(up_z=0.1, vx=0.2)] * 2)
  rule.memory.swing_actions[:] = 3.0
  rule.memory.in_swing[:] = True
  ground = lambda x, y: 0.25  # noqa: E731
  state = np.random.RandomState(7)
  rule.begin_episode(
    0,
    _reading(x=2.0, z=0.3),
    latency_steps=1,
    draw=None,
    ground=ground,
    random_state=state,
  )
  episode, memory = rule.episode, rule.memory
  assert episode.fallen[0] == False and episode.fell[0] == False  # noqa: E712
  assert episode.ended[0] == False and episode.discount[0] == 1.0  # noqa: E712
  assert episode.velocity[0] == 0.0 and episode.step_counts[0] == 0
  np.testing.assert_array_equal(episode.readings[0], _reading(x=2.0, z=0.3))
  assert episode.positions[0, 0].tolist() == [2.0, 0.0]
  assert episode.heights[0, 0] == 0.3
  assert not memory.commands[0].any() and not memory.swing_actions[0].any()
  assert not memory.in_swing[0].any() and not memory.servo_history[0].any()
  assert memory.latency_steps[0] == 1
  assert rule.grounds[0] is ground and rule.random_states[0] is state
  # Rat 1 keeps its episode.
  assert episode.fell[1] and episode.step_counts[1] == 1
  assert memory.commands[1].tolist() == [0.25] * 8
  assert memory.swing_actions[1].tolist() == [[3.0] * 8] * 4


def test_the_first_noisy_state_is_drawn_from_the_rats_own_stream():
  from rat_suite.tasks import randomisation  # pylint: disable=g-import-not-at-top

  rule = step_rule.StepRule(step_rule_fakes.rule_settings(noisy=True), 1)
  bias = np.zeros(14)
  bias[3:6] = 0.5  # The gyro's.
  draw = randomisation.SensorDraw(
    randomisation.STATE_SENSORS, bias, np.zeros(14)
  )
  rule.begin_episode(
    0,
    _reading(),
    latency_steps=0,
    draw=draw,
    ground=lambda x, y: 0.0,
    random_state=np.random.RandomState(0),
  )
  # The gyro (0.1, 0.2, 0.3) plus its bias; the rest as read.
  state = rule.states(slice(None))[0]
  np.testing.assert_allclose(state[12:15], [0.6, 0.7, 0.8], atol=1e-15)
  np.testing.assert_array_equal(state[9:12], [0.0, 0.0, 0.0])
  # Given sensors (the batched environment copies the composer's) are kept.
  given = np.arange(14.0)
  rule.begin_episode(
    0,
    _reading(),
    latency_steps=0,
    draw=draw,
    ground=lambda x, y: 0.0,
    random_state=np.random.RandomState(0),
    sensors=given,
  )
  np.testing.assert_array_equal(rule.states(slice(None))[0, 9:], given)


def test_an_action_below_the_range_is_clipped_and_the_filter_remembers_it():
  rule = _rule(1, action_filter=0.5)
  under = np.full(8, -1.5)
  ctrl, _ = _step(rule, [0], [under], [_reading()])
  # Clipped to -1, then half of it: the filter's memory holds -0.5.
  np.testing.assert_allclose(ctrl[0], _joint_targets(np.full(8, -0.5)))
  assert rule.memory.commands[0].tolist() == [-0.5] * 8


def _curve_rule(batch_size, **config):
  rule = step_rule.StepRule(
    step_rule_fakes.rule_settings(
      controller='bezier', controller_config=config or None
    ),
    batch_size,
  )
  for i in range(batch_size):
    _begin(rule, i)
  return rule


@pytest.mark.parametrize('convention', ['authors', 'authors_clipped'])
def test_a_curve_controller_gives_its_own_targets_at_each_rats_time(
  convention,
):
  # 'authors' takes the compiled curve step, 'authors_clipped' the
  # interface's own batch call: the same targets at each rat's own time.
  rule = _curve_rule(2, convention=convention)
  controller = rule.settings.controller
  rng = np.random.default_rng(0)
  _step(rule, [1], np.zeros((1, 12)), [_reading()])  # Rat 1 a step ahead.
  for _ in range(5):
    actions = rng.uniform(-0.3, 0.3, (2, 12))
    times = rule.episode.step_counts * 0.002
    ctrl, _ = _step(rule, [0, 1], actions, [_reading()] * 2)
    np.testing.assert_allclose(
      ctrl, controller.joint_targets_batch(actions, times), atol=1e-12
    )


@pytest.mark.parametrize('convention', ['authors', 'authors_clipped'])
def test_a_held_swing_follows_the_action_at_each_legs_lift_off(convention):
  # By hand: a leg in swing (phase >= 1) follows the action it had when it
  # lifted off, a leg in stance the current one. The reference targets of
  # (action, time) are the interface's own, without the latch.
  rule = _curve_rule(2, convention=convention, continuity='at_lift_off')
  controller = rule.settings.controller
  rng = np.random.default_rng(1)
  lift_off = np.zeros((2, 4, 12))
  was_swing = np.zeros((2, 4), dtype=bool)
  for t in range(260):  # More than a gait period (0.4 s at 2 ms).
    rows = [0, 1] if t % 3 else [1]  # Rat 0 skips every third step.
    actions = rng.uniform(-0.3, 0.3, (len(rows), 12))
    times = rule.episode.step_counts[rows] * 0.002
    phases = controller.clock.phases_batch(times)
    ctrl, _ = _step(rule, rows, actions, [_reading()] * len(rows))
    for k, i in enumerate(rows):
      for leg in range(4):
        swing = phases[k, leg] >= 1.0
        if swing and not was_swing[i, leg]:
          lift_off[i, leg] = actions[k]
        was_swing[i, leg] = swing
        used = lift_off[i, leg] if swing else actions[k]
        expected = controller.joint_targets_batch(used[None], times[k : k + 1])
        np.testing.assert_allclose(
          ctrl[i, 2 * leg : 2 * leg + 2],
          expected[0, 2 * leg : 2 * leg + 2],
          atol=1e-12,
          err_msg=f'step {t}, rat {i}, leg {leg}',
        )
