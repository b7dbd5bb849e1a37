"""The state and reading layouts (`rat_suite.tasks.layout`): slices, keys,
the flat state and its observation dict."""

import pickle

import numpy as np
import pytest

from rat_suite.tasks import layout

_SENSOR_KEYS = (
  'rat/sensors_world_linvel',
  'rat/sensors_gyro',
  'rat/sensors_framequat',
  'rat/sensors_foot_touch',
)


def test_slices_follow_each_other_from_zero():
  # Sizes 2, 3, 1: [0, 2), [2, 5), [5, 6).
  assert layout._slices((('a', 2), ('b', 3), ('c', 1))) == {
    'a': slice(0, 2),
    'b': slice(2, 5),
    'c': slice(5, 6),
  }
  assert layout._slices(()) == {}


def test_reading_slices_hand_worked():
  # linvel 3, gyro 3, quaternion 4, touch 4, accelerometer 3, torso position
  # 3, z axis 3: starts 0, 3, 6, 10, 14, 17, 20; then 8, 8, 8 and 12.
  assert layout.READING['gyro'] == slice(3, 6)
  assert layout.READING['foot_touch'] == slice(10, 14)
  assert layout.READING['torso_zaxis'] == slice(20, 23)
  assert layout.READING['foot_positions'] == slice(47, 59)


def test_state_keys_in_eq6_order():
  assert layout.state_keys(False) == (
    'prev_action',
    'prev_reward',
    *_SENSOR_KEYS,
  )
  assert layout.state_keys(True) == (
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
  assert list(layout.observation_sizes(12, False)) == expected
  assert list(layout.observation_sizes(12, True)) == expected + [
    ('leg_phases', 4)
  ]
  first, *_ = layout.observation_sizes(10, False)
  assert first == ('prev_action', 10)


def _numbered_state(batch=2, action_size=3):
  # Row b holds 100 b + column: every value tells where it came from.
  size = action_size + 15
  return 100.0 * np.arange(batch)[:, None] + np.arange(size)[None, :]


def test_observations_of_state_cuts_the_layout():
  state = _numbered_state()
  observation = layout.observations_of_state(state)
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
  assert type(observation) is layout.StateObservation


def test_observations_of_state_adds_the_phases_as_given():
  phases = np.array([[0.1, 0.2, 0.3, 0.4]])
  observation = layout.observations_of_state(_numbered_state(1), phases)
  assert observation['leg_phases'] is phases
  assert 'leg_phases' not in layout.observations_of_state(_numbered_state(1))


def test_the_state_sensor_block_is_the_first_14_values_of_a_reading():
  assert layout.STATE_SENSORS == slice(0, 14)
  assert layout.SENSOR_BLOCK_SIZE == 14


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
  state = layout.flat_state(observation)
  assert state.dtype == np.float64
  np.testing.assert_array_equal(state, np.arange(1, 22))
  np.testing.assert_array_equal(
    layout.flat_state(observation, include_phases=False), np.arange(1, 18)
  )
  np.testing.assert_array_equal(
    layout.flat_state(_plain_observation(False)), np.arange(1, 18)
  )


def test_flat_state_of_batched_entries_and_a_per_row_reward():
  # Two rows, the second the first plus 100; the reward given as (B,).
  rows = [_plain_observation(False), _plain_observation(False)]
  batched = {k: np.stack([rows[0][k], rows[1][k] + 100]) for k in rows[0]}
  batched['prev_reward'] = np.array([3, 103])
  np.testing.assert_array_equal(
    layout.flat_state(batched),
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
    layout.flat_state(observation, include_phases=True)


def test_flat_state_of_a_state_observation_is_a_read_only_view():
  state = _numbered_state()
  observation = layout.observations_of_state(state)
  flat = layout.flat_state(observation)
  np.testing.assert_array_equal(flat, state)
  assert flat.base is state and not flat.flags.writeable
  assert state.flags.writeable  # Only the view is read-only.


def test_flat_state_of_a_state_observation_with_phases_concatenates():
  state = _numbered_state(1)
  phases = np.array([[0.5, 1.5, 0.25, 1.75]])
  observation = layout.observations_of_state(state, phases)
  flat = layout.flat_state(observation)
  np.testing.assert_array_equal(flat, np.concatenate([state, phases], axis=1))
  assert not np.shares_memory(flat, state) and flat.flags.writeable
  np.testing.assert_array_equal(
    layout.flat_state(observation, include_phases=False), state
  )


def test_flat_state_after_a_key_change_concatenates_the_entries():
  observation = layout.observations_of_state(_numbered_state(1))
  observation['rat/sensors_gyro'] = np.array([[-1.0, -2.0, -3.0]])
  # Columns 7-9 (the gyro) replaced: no longer the old state.
  np.testing.assert_array_equal(
    layout.flat_state(observation),
    [[*range(7), -1, -2, -3, *range(10, 18)]],
  )


def _observation():
  return layout.observations_of_state(_numbered_state(1))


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
