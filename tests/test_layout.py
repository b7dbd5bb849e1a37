"""The step rule's state layout, observations and memory, by hand."""

import pickle

import numpy as np
import pytest

from rat_suite.tasks import step_rule

_SENSOR_KEYS = (
  'rat/sensors_world_linvel',
  'rat/sensors_gyro',
  'rat/sensors_framequat',
  'rat/sensors_foot_touch',
)


def test_slices_follow_each_other_from_zero():
  # Sizes 2, 3, 1: [0, 2), [2, 5), [5, 6).
  assert step_rule._slices((('a', 2), ('b', 3), ('c', 1))) == {
    'a': slice(0, 2),
    'b': slice(2, 5),
    'c': slice(5, 6),
  }
  assert step_rule._slices(()) == {}


def test_reading_slices_hand_worked():
  # linvel 3, gyro 3, quaternion 4, touch 4, accelerometer 3, torso position
  # 3, z axis 3: starts 0, 3, 6, 10, 14, 17, 20; then 8, 8, 8 and 12.
  assert step_rule.READING['gyro'] == slice(3, 6)
  assert step_rule.READING['foot_touch'] == slice(10, 14)
  assert step_rule.READING['torso_zaxis'] == slice(20, 23)
  assert step_rule.READING['foot_positions'] == slice(47, 59)


def test_state_keys_in_eq6_order():
  assert step_rule.state_keys(False) == (
    'prev_action',
    'prev_reward',
    *_SENSOR_KEYS,
  )
  assert step_rule.state_keys(True) == (
    'prev_action',
    'prev_reward',
    *_SENSOR_KEYS,
    'leg_phases',
  )


def test_observation_sizes_hand_worked():
  # Eq. 6 with a 12-D action: 12, 1, 3, 3, 4, 4; the phases add 4.
  expected = [
    ('prev_action', 12),
    ('prev_reward', 1),
    ('rat/sensors_world_linvel', 3),
    ('rat/sensors_gyro', 3),
    ('rat/sensors_framequat', 4),
    ('rat/sensors_foot_touch', 4),
  ]
  assert list(step_rule.observation_sizes(12, False)) == expected
  assert list(step_rule.observation_sizes(12, True)) == expected + [
    ('leg_phases', 4)
  ]
  first, *_ = step_rule.observation_sizes(10, False)
  assert first == ('prev_action', 10)


def _numbered_state(batch=2, action_size=3):
  # Row b holds 100 b + column: every value tells where it came from.
  size = action_size + 15
  return 100.0 * np.arange(batch)[:, None] + np.arange(size)[None, :]


def test_observations_of_state_cuts_the_layout():
  state = _numbered_state()
  observation = step_rule.observations_of_state(state)
  # Action 3: columns 0-2, reward 3, linvel 4-6, gyro 7-9, quaternion 10-13,
  # touch 14-17.
  expected = {
    'prev_action': [0, 1, 2],
    'prev_reward': [3],
    'rat/sensors_world_linvel': [4, 5, 6],
    'rat/sensors_gyro': [7, 8, 9],
    'rat/sensors_framequat': [10, 11, 12, 13],
    'rat/sensors_foot_touch': [14, 15, 16, 17],
  }
  assert list(observation) == list(expected)
  for name, columns in expected.items():
    np.testing.assert_array_equal(
      observation[name], [columns, [100 + c for c in columns]], err_msg=name
    )
    assert np.shares_memory(observation[name], state), name
  assert observation.state is state
  assert type(observation) is step_rule.StateObservation


def test_observations_of_state_adds_the_phases_as_given():
  phases = np.array([[0.1, 0.2, 0.3, 0.4]])
  observation = step_rule.observations_of_state(_numbered_state(1), phases)
  assert observation['leg_phases'] is phases
  assert 'leg_phases' not in step_rule.observations_of_state(_numbered_state(1))


def test_observations_concatenate_action_reward_and_sensors():
  actions = np.array([[1.0, 2.0], [3.0, 4.0]])
  rewards = np.array([0.5, -0.5])
  sensors = 10.0 + np.arange(28.0).reshape(2, 14)
  phases = np.zeros((2, 4))
  observation = step_rule.observations(actions, rewards, sensors, phases)
  # Row 0: 1, 2, 0.5, then sensors 10 ... 23; row 1: 3, 4, -0.5, 24 ... 37.
  np.testing.assert_array_equal(
    observation.state,
    [
      [1.0, 2.0, 0.5, *range(10, 24)],
      [3.0, 4.0, -0.5, *range(24, 38)],
    ],
  )
  np.testing.assert_array_equal(observation['prev_reward'], [[0.5], [-0.5]])
  np.testing.assert_array_equal(
    observation['rat/sensors_foot_touch'], [[20, 21, 22, 23], [34, 35, 36, 37]]
  )
  assert observation['leg_phases'] is phases
  assert 'leg_phases' not in step_rule.observations(actions, rewards, sensors)


def test_state_sensors_are_the_first_14_values_of_a_reading():
  readings = np.arange(2.0 * step_rule.READING_SIZE).reshape(2, -1)
  np.testing.assert_array_equal(
    step_rule.state_sensors(readings), [range(14), range(59, 73)]
  )
  # Without draws no noise: the same block.
  np.testing.assert_array_equal(
    step_rule.noisy_state_sensors(readings, None, None),
    [range(14), range(59, 73)],
  )


def _plain_observation(phases=True):
  # Integers, so that the conversion to float64 shows.
  observation = {
    'prev_action': np.array([1, 2]),
    'prev_reward': np.array([3]),
    'rat/sensors_world_linvel': np.array([4, 5, 6]),
    'rat/sensors_gyro': np.array([7, 8, 9]),
    'rat/sensors_framequat': np.array([10, 11, 12, 13]),
    'rat/sensors_foot_touch': np.array([14, 15, 16, 17]),
    'other': np.array([99]),
  }
  if phases:
    observation['leg_phases'] = np.array([18, 19, 20, 21])
  return observation


def test_flat_state_of_a_plain_dict_in_layout_order():
  # Entries numbered 1 ... 21 in layout order, whatever the dict's order;
  # 'other' is not part of the state.
  observation = dict(reversed(list(_plain_observation().items())))
  state = step_rule.flat_state(observation)
  assert state.dtype == np.float64
  np.testing.assert_array_equal(state, np.arange(1, 22))
  np.testing.assert_array_equal(
    step_rule.flat_state(observation, include_phases=False), np.arange(1, 18)
  )
  np.testing.assert_array_equal(
    step_rule.flat_state(_plain_observation(False)), np.arange(1, 18)
  )


def test_flat_state_of_batched_entries_and_a_per_row_reward():
  # Two rows, the second the first plus 100; the reward given as (B,).
  rows = [_plain_observation(False), _plain_observation(False)]
  batched = {k: np.stack([rows[0][k], rows[1][k] + 100]) for k in rows[0]}
  batched['prev_reward'] = np.array([3, 103])
  np.testing.assert_array_equal(
    step_rule.flat_state(batched),
    [np.arange(1, 18), np.arange(101, 118)],
  )


def test_flat_state_names_what_is_missing():
  observation = _plain_observation(False)
  del observation['rat/sensors_gyro']
  with pytest.raises(
    KeyError,
    match=(
      r"^\"Observation lacks \['rat/sensors_gyro', 'leg_phases'\]; it has "
      r"\['other', 'prev_action', 'prev_reward', 'rat/sensors_foot_touch', "
      r"'rat/sensors_framequat', 'rat/sensors_world_linvel'\]\.\"$"
    ),
  ):
    step_rule.flat_state(observation, include_phases=True)


def test_flat_state_of_a_state_observation_is_a_read_only_view():
  state = _numbered_state()
  observation = step_rule.observations_of_state(state)
  flat = step_rule.flat_state(observation)
  np.testing.assert_array_equal(flat, state)
  assert flat.base is state and not flat.flags.writeable
  assert state.flags.writeable  # Only the view is read-only.


def test_flat_state_of_a_state_observation_with_phases_concatenates():
  state = _numbered_state(1)
  phases = np.array([[0.5, 1.5, 0.25, 1.75]])
  observation = step_rule.observations_of_state(state, phases)
  flat = step_rule.flat_state(observation)
  np.testing.assert_array_equal(flat, np.concatenate([state, phases], axis=1))
  assert not np.shares_memory(flat, state) and flat.flags.writeable
  np.testing.assert_array_equal(
    step_rule.flat_state(observation, include_phases=False), state
  )


def test_flat_state_after_a_key_change_concatenates_the_entries():
  observation = step_rule.observations_of_state(_numbered_state(1))
  observation['rat/sensors_gyro'] = np.array([[-1.0, -2.0, -3.0]])
  # Columns 7-9 (the gyro) replaced: no longer the old state.
  np.testing.assert_array_equal(
    step_rule.flat_state(observation),
    [[*range(7), -1, -2, -3, *range(10, 18)]],
  )


def _observation():
  return step_rule.observations_of_state(_numbered_state(1))


@pytest.mark.parametrize(
  'change',
  [
    lambda o: o.__setitem__('extra', 1),
    lambda o: o.__delitem__('prev_reward'),
    lambda o: o.update(extra=1),
    lambda o: o.__ior__({'extra': 1}),
    lambda o: o.pop('prev_reward'),
    lambda o: o.popitem(),
    lambda o: o.setdefault('extra', 1),
    lambda o: o.clear(),
  ],
)
def test_state_observation_forgets_its_state_on_any_key_change(change):
  observation = _observation()
  change(observation)
  assert observation.state is None


def test_state_observation_changes_as_a_dict_does():
  observation = _observation()
  observation['extra'] = 1
  assert observation['extra'] == 1
  del observation['extra']
  assert 'extra' not in observation
  observation.update({'a': 2}, b=3)
  assert (observation['a'], observation['b']) == (2, 3)
  observation |= {'c': 4}
  assert observation['c'] == 4 and type(observation).__name__ == (
    'StateObservation'
  )
  assert observation.pop('c') == 4 and 'c' not in observation
  assert observation.pop('missing', 5) == 5
  assert observation.setdefault('d') is None and observation['d'] is None
  assert observation.setdefault('a', 9) == 2
  assert observation.setdefault('e', 9) == 9 and observation.pop('e') == 9
  assert observation.popitem() == ('d', None)
  observation.clear()
  assert observation == {}


def test_state_observation_pickles_as_a_plain_dict():
  observation = _observation()
  back = pickle.loads(pickle.dumps(observation))
  assert type(back) is dict
  assert list(back) == list(observation)
  for name in observation:
    np.testing.assert_array_equal(back[name], observation[name])


def test_controller_memory_zeros_shapes_and_dtypes():
  memory = step_rule.ControllerMemory.zeros(2, 3)
  assert memory.commands.shape == (2, 3)
  assert memory.swing_actions.shape == (2, 4, 3)
  assert memory.in_swing.shape == (2, 4) and memory.in_swing.dtype == bool
  assert not memory.commands.any() and not memory.swing_actions.any()
  assert not memory.in_swing.any()
  assert step_rule.ControllerMemory.zeros(1, 2, legs=3).in_swing.shape == (1, 3)


def _filled_memory():
  memory = step_rule.ControllerMemory.zeros(3, 2)
  memory.commands[:] = 1.0
  memory.swing_actions[:] = 2.0
  memory.in_swing[:] = True
  return memory


def test_controller_memory_clear_resets_only_its_rows():
  memory = _filled_memory()
  memory.clear([1])
  assert memory.commands[:, 0].tolist() == [1.0, 0.0, 1.0]
  assert memory.swing_actions[:, 0, 0].tolist() == [2.0, 0.0, 2.0]
  assert memory.in_swing[:, 0].tolist() == [True, False, True]
  memory.clear()
  assert not memory.commands.any() and not memory.swing_actions.any()
  assert not memory.in_swing.any()


def test_controller_memory_take_and_put():
  memory = _filled_memory()
  # A slice gives views: writing to them writes to the memory.
  view = memory.take(slice(0, 1))
  view.commands[:] = 5.0
  view.swing_actions[:] = 6.0
  view.in_swing[:] = False
  assert memory.commands[:, 0].tolist() == [5.0, 1.0, 1.0]
  assert memory.swing_actions[:, 0, 0].tolist() == [6.0, 2.0, 2.0]
  assert memory.in_swing[:, 0].tolist() == [False, True, True]
  # Indices give copies, written back by `put`.
  part = memory.take([2])
  assert part.commands.shape == (1, 2) and part.swing_actions.shape == (1, 4, 2)
  part.commands[:] = 7.0
  part.swing_actions[:] = 8.0
  part.in_swing[:] = [[True, False, True, False]]
  assert memory.commands[2, 0] == 1.0
  memory.put([2], part)
  assert memory.commands[:, 0].tolist() == [5.0, 1.0, 7.0]
  assert memory.swing_actions[:, 0, 0].tolist() == [6.0, 2.0, 8.0]
  assert memory.in_swing[2].tolist() == [True, False, True, False]
  assert memory.in_swing[:, 1].tolist() == [False, True, False]
