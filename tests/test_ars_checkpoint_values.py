"""Checkpoints by value: the exact metadata, every refusal's message, the
choice of best or last, and the validation of a TrainerState field by field.
"""

import errno
import json
import math
import os
import zipfile

import numpy as np
import pytest

from rat_suite.ars import checkpoint
from rat_suite.ars import normalizer

OBS, ACT = 3, 2


def _stats(count, value):
  return normalizer.ObservationStats(
    float(count), np.full(OBS, float(value)), np.full(OBS, 2.0 * count)
  )


def _state(**overrides):
  fields = dict(
    epoch=4,
    theta=np.arange(6.0).reshape(OBS, ACT),
    stats=_stats(10, 0.5),
    best_theta=-np.arange(6.0).reshape(OBS, ACT),
    best_stats=_stats(4, -0.25),
    best_distance=0.75,
    best_epoch=2,
    config_json='{"seed": 3, "ars": {"noise": 0.05}}',
    controller_name='bezier',
    task_name='flat',
    wall_time_s=12.5,
    twin_fingerprint='twin-0123456789abcdef',
  )
  fields.update(overrides)
  return checkpoint.TrainerState(**fields)


def _archive(path):
  with np.load(path, allow_pickle=False) as archive:
    return {name: archive[name] for name in archive.files}


def _write(path, arrays):
  with open(path, 'wb') as handle:
    np.savez(handle, **arrays)


def _with_metadata(path, **changes):
  arrays = _archive(path)
  metadata = json.loads(str(arrays['metadata']))
  for key, value in changes.items():
    if value is None:
      del metadata[key]
    else:
      metadata[key] = value
  arrays['metadata'] = np.array(json.dumps(metadata))
  _write(path, arrays)


def test_the_saved_metadata_and_arrays_exactly(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  arrays = _archive(path)
  assert sorted(arrays) == sorted(
    [
      'theta',
      'stats_count',
      'stats_mean',
      'stats_m2',
      'best_theta',
      'best_stats_count',
      'best_stats_mean',
      'best_stats_m2',
      'metadata',
    ]
  )
  assert json.loads(str(arrays['metadata'])) == {
    'format': 'rat_suite.ars.checkpoint',
    'format_version': 1,
    'epoch': 4,
    'obs_size': 3,
    'action_size': 2,
    'best_distance': 0.75,
    'best_epoch': 2,
    'controller_name': 'bezier',
    'task_name': 'flat',
    'wall_time_s': 12.5,
    'twin_fingerprint': 'twin-0123456789abcdef',
    'curriculum_level': 0,
    'config': {'seed': 3, 'ars': {'noise': 0.05}},
  }
  assert arrays['metadata'].shape == () and arrays['metadata'].dtype.kind == 'U'
  np.testing.assert_array_equal(arrays['theta'], np.arange(6.0).reshape(3, 2))
  np.testing.assert_array_equal(arrays['best_theta'], -arrays['theta'])
  assert arrays['stats_count'].shape == ()
  assert arrays['stats_count'].dtype == np.float64
  assert float(arrays['stats_count']) == 10.0
  assert float(arrays['best_stats_count']) == 4.0
  np.testing.assert_array_equal(arrays['stats_mean'], [0.5] * 3)
  np.testing.assert_array_equal(arrays['best_stats_mean'], [-0.25] * 3)
  np.testing.assert_array_equal(arrays['stats_m2'], [20.0] * 3)
  np.testing.assert_array_equal(arrays['best_stats_m2'], [8.0] * 3)


def test_no_evaluation_yet_is_null_and_loads_as_minus_infinity(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(
    path, _state(best_distance=-math.inf, best_epoch=-1)
  )
  metadata = json.loads(str(_archive(path)['metadata']))
  assert metadata['best_distance'] is None and metadata['best_epoch'] == -1
  loaded = checkpoint.load_checkpoint(path)
  assert loaded.best_distance == -math.inf and loaded.best_epoch == -1


def test_the_twin_fingerprint_round_trips_and_is_empty_in_older_files(
  tmp_path,
):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  loaded = checkpoint.load_checkpoint(path)
  assert loaded.twin_fingerprint == 'twin-0123456789abcdef'
  assert (loaded.controller_name, loaded.task_name) == ('bezier', 'flat')
  assert loaded.wall_time_s == 12.5
  assert loaded.config == {'seed': 3, 'ars': {'noise': 0.05}}
  _with_metadata(path, twin_fingerprint=None)
  assert checkpoint.load_checkpoint(path).twin_fingerprint == ''


def test_a_missing_file_is_enoent_naming_the_path(tmp_path):
  path = str(tmp_path / 'none.npz')
  with pytest.raises(FileNotFoundError) as caught:
    checkpoint.load_checkpoint(path)
  assert caught.value.errno == errno.ENOENT
  assert caught.value.filename == path
  assert caught.value.strerror == f'No checkpoint at {path!r}'


def test_a_pickled_member_is_refused_even_beside_a_valid_checkpoint(
  tmp_path,
):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  arrays = _archive(path)
  arrays['extra'] = np.array([{'a': 1}], dtype=object)
  _write(path, arrays)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt or truncated: it cannot be read as an .npz '
    'archive (ValueError: Object arrays cannot be loaded when '
    'allow_pickle=False).'
  )


def test_members_that_are_not_arrays_are_listed(tmp_path):
  path = tmp_path / 'c.npz'
  with zipfile.ZipFile(path, 'w') as archive:
    archive.writestr('b.txt', b'x')
    archive.writestr('a.txt', b'y')
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt: entries that are not arrays: a.txt, b.txt.'
  )


@pytest.mark.parametrize(
  'metadata, message',
  [
    (np.array(5), "is corrupt: 'metadata' is not a JSON string."),
    (np.array(['{}']), "is corrupt: 'metadata' is not a JSON string."),
    (np.array(b'{}'), "is corrupt: 'metadata' is not a JSON string."),
    (np.array('[1, 2]'), 'is corrupt: its metadata is not a JSON object.'),
    (
      np.array('{"format": "other"}'),
      "has format 'other', expected 'rat_suite.ars.checkpoint'.",
    ),
    (
      np.array('{"format": "rat_suite.ars.checkpoint"}'),
      'has format version None; this code reads version 1 only.',
    ),
  ],
)
def test_bad_metadata_is_named(tmp_path, metadata, message):
  path = tmp_path / 'c.npz'
  _write(path, {'metadata': metadata})
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == f'{str(path)!r} {message}'


def test_metadata_that_is_not_json_is_named(tmp_path):
  path = tmp_path / 'c.npz'
  _write(path, {'metadata': np.array('{nope')})
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value).startswith(
    f'{str(path)!r} is corrupt: its metadata is not valid JSON (Expecting '
  )


def test_missing_metadata_fields_are_named_in_order(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  _with_metadata(path, epoch=None, task_name=None)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt or incomplete: missing metadata fields '
    'task_name, epoch.'
  )


@pytest.mark.parametrize('name', ['theta', 'best_theta'])
def test_a_non_finite_theta_is_named(tmp_path, name):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  arrays = _archive(path)
  arrays[name] = arrays[name].copy()
  arrays[name][1, 1] = np.nan
  _write(path, arrays)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt: {name!r} holds NaN or inf.'
  )


@pytest.mark.parametrize('prefix', ['stats_', 'best_stats_'])
def test_bad_statistics_are_named(tmp_path, prefix):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  arrays = _archive(path)
  arrays[f'{prefix}mean'] = np.zeros(OBS + 1)
  _write(path, arrays)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value).startswith(
    f'{str(path)!r} is corrupt: bad {prefix}* statistics ('
  )


def test_an_invalid_field_is_named(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  _with_metadata(path, wall_time_s=-1.0)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt: an invalid field (wall_time_s must be finite '
    'and >= 0, got -1.0.)'
  )


def test_a_shape_mismatch_with_only_the_obs_size_expected(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  with pytest.raises(checkpoint.CheckpointMismatchError) as caught:
    checkpoint.load_checkpoint(path, expected_obs_size=5)
  assert str(caught.value) == (
    f"{str(path)!r} holds a policy for task 'flat' with controller "
    "'bezier': theta of shape (3, 2) (obs 3, action 2), but the current "
    'task and controller expect theta of shape (5, any) (obs 5, action '
    'any). Use the observables and controller the policy was trained with.'
  )
  # The sizes that fit load.
  assert checkpoint.load_checkpoint(path, 3, 2).epoch == 4
  assert checkpoint.load_checkpoint(path, expected_action_size=2).epoch == 4


def test_best_or_last():
  state = _state()
  theta, stats = state.policy('best')
  assert theta is state.best_theta and stats is state.best_stats
  theta, stats = state.policy()
  assert theta is state.best_theta
  theta, stats = state.policy('last')
  assert theta is state.theta and stats is state.stats
  assert state.uses_best('best') and not state.uses_best('last')
  # Before any evaluation, 'best' is the last policy.
  fresh = _state(best_epoch=-1, best_distance=-math.inf)
  assert not fresh.uses_best('best')
  assert fresh.policy('best')[0] is fresh.theta
  # Epoch 0 may be the best.
  assert _state(best_epoch=0).uses_best('best')
  with pytest.raises(ValueError) as caught:
    state.policy('first')
  assert str(caught.value) == "which must be 'best' or 'last', got 'first'."
  with pytest.raises(ValueError):
    state.uses_best('BEST')
  checkpoint.check_policy_choice('last')


@pytest.mark.parametrize(
  'overrides, message',
  [
    (dict(epoch=True), 'epoch must be a non-negative integer, got True.'),
    (dict(epoch=1.5), 'epoch must be a non-negative integer, got 1.5.'),
    (dict(epoch=-1), 'epoch must be a non-negative integer, got -1.'),
    (
      dict(theta=np.zeros(6)),
      'theta must be 2-D (obs_size, action_size), got shape (6,).',
    ),
    (
      dict(best_theta=np.zeros((1, 3, 2))),
      'best_theta must be 2-D (obs_size, action_size), got shape (1, 3, 2).',
    ),
    (dict(theta=np.full((3, 2), np.nan)), 'theta must be finite.'),
    (dict(best_theta=np.full((3, 2), np.inf)), 'best_theta must be finite.'),
    (
      dict(best_theta=np.zeros((3, 3))),
      'best_theta has shape (3, 3), theta (3, 2).',
    ),
    (dict(stats=None), 'stats must be an ObservationStats, got NoneType.'),
    (dict(best_stats=3), 'best_stats must be an ObservationStats, got int.'),
    (
      dict(stats=normalizer.empty_stats(4)),
      'stats have 4 components, theta expects obs_size 3.',
    ),
    (
      dict(best_stats=normalizer.empty_stats(2)),
      'best_stats have 2 components, theta expects obs_size 3.',
    ),
    (
      dict(best_distance=math.nan),
      'best_distance must be finite or -inf, got nan.',
    ),
    (
      dict(best_distance=math.inf),
      'best_distance must be finite or -inf, got inf.',
    ),
    (dict(best_epoch=-2), 'best_epoch must be an integer >= -1, got -2.'),
    (dict(best_epoch=False), 'best_epoch must be an integer >= -1, got False.'),
    (dict(best_epoch=0.5), 'best_epoch must be an integer >= -1, got 0.5.'),
    (
      dict(wall_time_s=-0.5),
      'wall_time_s must be finite and >= 0, got -0.5.',
    ),
    (
      dict(wall_time_s=math.inf),
      'wall_time_s must be finite and >= 0, got inf.',
    ),
    (
      dict(wall_time_s=math.nan),
      'wall_time_s must be finite and >= 0, got nan.',
    ),
    (
      dict(config_json='[1]'),
      'config_json must encode a JSON object, got a list.',
    ),
    (
      dict(config_json=None),
      'config_json must be a JSON object string: the JSON object must be '
      'str, bytes or bytearray, not NoneType.',
    ),
  ],
)
def test_each_field_is_validated(overrides, message):
  with pytest.raises(ValueError) as caught:
    _state(**overrides)
  assert str(caught.value) == message


def test_config_json_that_is_not_json():
  with pytest.raises(ValueError) as caught:
    _state(config_json='{x')
  assert str(caught.value).startswith(
    'config_json must be a JSON object string: Expecting property name'
  )


def test_the_fields_at_their_limits_and_their_stored_types():
  state = _state(
    epoch=np.int64(0),
    best_epoch=np.int64(-1),
    best_distance=-math.inf,
    wall_time_s=0,
    theta=np.zeros((3, 2), dtype=np.float32),
    best_theta=[[1, 2], [3, 4], [5, 6]],
    controller_name=7,
    task_name=None,
    twin_fingerprint=1,
  )
  assert type(state.epoch) is int and state.epoch == 0
  assert type(state.best_epoch) is int and state.best_epoch == -1
  assert type(state.best_distance) is float
  assert type(state.wall_time_s) is float and state.wall_time_s == 0.0
  assert (
    state.theta.dtype == np.float64 and state.best_theta.dtype == np.float64
  )
  assert not state.theta.flags.writeable
  assert not state.best_theta.flags.writeable
  assert (state.controller_name, state.task_name) == ('7', 'None')
  assert state.twin_fingerprint == '1'
  assert (state.obs_size, state.action_size) == (3, 2)
  assert type(state.obs_size) is int and type(state.action_size) is int
  assert type(_state(best_distance=1).best_distance) is float
  assert type(_state(best_distance=np.float32(0.5)).best_distance) is float
  # A finite negative best distance is a distance like any other.
  assert _state(best_distance=-3.0).best_distance == -3.0
  assert _state(epoch=2.0).epoch == 2


def test_the_state_copies_what_it_is_given():
  theta = np.zeros((3, 2))
  state = _state(theta=theta)
  theta[0, 0] = 9.0
  assert state.theta[0, 0] == 0.0


def test_config_json_is_canonical_strict_json():
  state = _state(config_json='{"b": 1,  "a": {"c": [1, 2.5]}}')
  assert state.config_json == '{"b":1,"a":{"c":[1,2.5]}}'
  config = state.config
  config['b'] = 2  # A fresh dict each time.
  assert state.config == {'b': 1, 'a': {'c': [1, 2.5]}}
  with pytest.raises(ValueError):
    _state(config_json='{"x": NaN}')


def test_missing_arrays_are_named_with_the_path(tmp_path):
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  arrays = _archive(path)
  del arrays['best_stats_count'], arrays['theta']
  _write(path, arrays)
  with pytest.raises(checkpoint.CheckpointError) as caught:
    checkpoint.load_checkpoint(path)
  assert str(caught.value) == (
    f'{str(path)!r} is corrupt or incomplete: missing arrays theta, '
    'best_stats_count.'
  )


def test_the_temporary_file_is_hidden_beside_the_target(tmp_path, monkeypatch):
  replaced = []
  real_replace = checkpoint.os.replace

  def spy(source, target):
    replaced.append((source, target))
    real_replace(source, target)

  monkeypatch.setattr(checkpoint.os, 'replace', spy)
  path = tmp_path / 'c.npz'
  checkpoint.save_checkpoint(path, _state())
  monkeypatch.undo()
  [(source, target)] = replaced
  assert target == str(path)
  assert os.path.dirname(source) == str(tmp_path)
  name = os.path.basename(source)
  assert name.startswith('.c.npz.') and name.endswith('.tmp')
  assert len(name) > len('.c.npz..tmp')
