"""Tests of the atomic trainer checkpoints."""

import json
import math
import os
import zipfile

import numpy as np
import pytest

from rat_suite.ars import checkpoint
from rat_suite.ars import normalizer
from rat_suite.ars import policy

OBS_SIZE, ACTION_SIZE = 27, 12


def _state(
  epoch: int = 5, best_distance: float = 1.2345678901234567, **overrides
) -> checkpoint.TrainerState:
  rng = np.random.default_rng(abs(epoch))
  stats = normalizer.stats_from_batch(rng.normal(size=(100, OBS_SIZE)))
  best_stats = normalizer.stats_from_batch(rng.normal(size=(60, OBS_SIZE)))
  fields = dict(
    epoch=epoch,
    theta=rng.normal(size=(OBS_SIZE, ACTION_SIZE)),
    stats=stats,
    best_theta=rng.normal(size=(OBS_SIZE, ACTION_SIZE)),
    best_stats=best_stats,
    best_distance=best_distance,
    best_epoch=3,
    config_json=json.dumps(
      {
        'run_seed': 7,
        'step_size': 0.03,
        'nested': {'b': 10, 'tags': ['a', 'b']},
      }
    ),
    controller_name='bezier',
    task_name='random',
    wall_time_s=123.456,
  )
  fields.update(overrides)
  return checkpoint.TrainerState(**fields)


def _assert_stats_identical(a, b):
  assert a.count == b.count
  assert a.mean.tobytes() == b.mean.tobytes()
  assert a.m2.tobytes() == b.m2.tobytes()


def _assert_states_identical(a, b):
  assert a.epoch == b.epoch
  assert a.theta.tobytes() == b.theta.tobytes()
  assert a.best_theta.tobytes() == b.best_theta.tobytes()
  _assert_stats_identical(a.stats, b.stats)
  _assert_stats_identical(a.best_stats, b.best_stats)
  assert a.best_distance == b.best_distance
  assert a.best_epoch == b.best_epoch
  assert a.config_json == b.config_json
  assert a.controller_name == b.controller_name
  assert a.task_name == b.task_name
  assert a.wall_time_s == b.wall_time_s


def test_round_trip_is_exact(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  state = _state()
  checkpoint.save_checkpoint(path, state)
  loaded = checkpoint.load_checkpoint(
    path, expected_obs_size=OBS_SIZE, expected_action_size=ACTION_SIZE
  )
  _assert_states_identical(loaded, state)
  assert loaded.config == {
    'run_seed': 7,
    'step_size': 0.03,
    'nested': {'b': 10, 'tags': ['a', 'b']},
  }
  assert (loaded.obs_size, loaded.action_size) == (OBS_SIZE, ACTION_SIZE)


def test_round_trip_before_any_evaluation_and_with_a_str_path(tmp_path):
  path = str(tmp_path / 'fresh.ckpt')  # The name is used as given.
  theta = policy.init_theta(OBS_SIZE, ACTION_SIZE)
  empty = normalizer.empty_stats(OBS_SIZE)
  state = checkpoint.TrainerState(
    epoch=0,
    theta=theta,
    stats=empty,
    best_theta=theta,
    best_stats=empty,
    best_distance=-math.inf,
    best_epoch=-1,
    config_json='{}',
  )
  checkpoint.save_checkpoint(path, state)
  assert os.listdir(tmp_path) == ['fresh.ckpt']
  loaded = checkpoint.load_checkpoint(path)
  _assert_states_identical(loaded, state)
  assert loaded.best_distance == -math.inf


def test_the_file_is_plain_npz_without_pickle(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  with np.load(path, allow_pickle=False) as archive:
    metadata = json.loads(str(archive['metadata']))
    assert archive['theta'].dtype == np.float64
  assert metadata['format'] == 'rat_suite.ars.checkpoint'
  assert metadata['format_version'] == 1
  assert metadata['epoch'] == 5
  assert metadata['config']['run_seed'] == 7
  assert metadata['best_distance'] == 1.2345678901234567


def test_atomic_write_leaves_no_temporary_files(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  for epoch in range(3):  # Overwrites an existing checkpoint too.
    checkpoint.save_checkpoint(path, _state(epoch=epoch))
  assert os.listdir(tmp_path) == ['checkpoint.npz']
  assert checkpoint.load_checkpoint(path).epoch == 2


def test_a_failed_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state(epoch=1))

  def killed_midway(file, **arrays):
    file.write(b'PK\x03\x04 half an archive')
    raise KeyboardInterrupt  # As a Ctrl-C or a kill in the middle of a write.

  monkeypatch.setattr(checkpoint.np, 'savez', killed_midway)
  with pytest.raises(KeyboardInterrupt):
    checkpoint.save_checkpoint(path, _state(epoch=2))
  monkeypatch.undo()
  assert os.listdir(tmp_path) == ['checkpoint.npz']
  assert checkpoint.load_checkpoint(path).epoch == 1


def test_missing_file_names_the_path(tmp_path):
  path = tmp_path / 'nowhere' / 'checkpoint.npz'
  with pytest.raises(FileNotFoundError, match='nowhere'):
    checkpoint.load_checkpoint(path)


@pytest.mark.parametrize('keep_fraction', [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_file_is_reported_as_corrupt(tmp_path, keep_fraction):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  data = path.read_bytes()
  path.write_bytes(data[: int(len(data) * keep_fraction)])
  with pytest.raises(checkpoint.CheckpointError, match='corrupt') as error:
    checkpoint.load_checkpoint(path)
  assert str(path) in str(error.value)


@pytest.mark.parametrize('seed', range(5))
def test_random_bytes_are_reported_as_corrupt(tmp_path, seed):
  path = tmp_path / 'checkpoint.npz'
  rng = np.random.default_rng(seed)
  path.write_bytes(rng.integers(0, 256, size=2000, dtype=np.uint8).tobytes())
  with pytest.raises(checkpoint.CheckpointError, match='corrupt') as error:
    checkpoint.load_checkpoint(path)
  assert str(path) in str(error.value)


def test_flipped_bytes_inside_an_array_are_reported_as_corrupt(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  data = bytearray(path.read_bytes())
  middle = len(data) // 3  # Inside an array's payload: the CRC catches it.
  chunk = slice(middle, middle + 8)
  data[chunk] = bytes(255 - byte for byte in data[chunk])
  path.write_bytes(bytes(data))
  with pytest.raises(checkpoint.CheckpointError, match='corrupt') as error:
    checkpoint.load_checkpoint(path)
  assert str(path) in str(error.value)


def test_other_files_are_not_mistaken_for_checkpoints(tmp_path):
  npy = tmp_path / 'array.npy'
  np.save(npy, np.zeros(3))
  with pytest.raises(checkpoint.CheckpointError, match='not an .npz archive'):
    checkpoint.load_checkpoint(npy)
  bare = tmp_path / 'bare.npz'
  np.savez(bare, theta=np.zeros((2, 2)))
  with pytest.raises(checkpoint.CheckpointError, match="no 'metadata'"):
    checkpoint.load_checkpoint(bare)
  pickled = tmp_path / 'pickled.npz'
  np.savez(pickled, metadata=np.array([{'format': 'x'}], dtype=object))
  with pytest.raises(checkpoint.CheckpointError, match='corrupt'):
    checkpoint.load_checkpoint(pickled)


def _rewrite(path, drop=(), **metadata_changes):
  """Rewrites a saved archive with some arrays dropped or metadata changed."""
  with np.load(path, allow_pickle=False) as archive:
    arrays = {name: archive[name] for name in archive.files if name not in drop}
  metadata = json.loads(str(arrays['metadata']))
  for key, value in metadata_changes.items():
    if value is None:
      del metadata[key]
    else:
      metadata[key] = value
  arrays['metadata'] = np.array(json.dumps(metadata))
  with open(path, 'wb') as handle:
    np.savez(handle, **arrays)


def test_missing_fields_are_named(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  _rewrite(path, drop=('best_theta',), epoch=None)
  with pytest.raises(checkpoint.CheckpointError, match='epoch') as error:
    checkpoint.load_checkpoint(path)
  assert str(path) in str(error.value)
  checkpoint.save_checkpoint(path, _state())
  _rewrite(path, drop=('best_theta', 'stats_m2'))
  with pytest.raises(
    checkpoint.CheckpointError, match='missing arrays stats_m2, best_theta'
  ):
    checkpoint.load_checkpoint(path)


def test_wrong_format_version_is_refused(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  _rewrite(path, format_version=2)
  with pytest.raises(
    checkpoint.CheckpointError,
    match='format version 2; this code reads version 1',
  ):
    checkpoint.load_checkpoint(path)


def test_inconsistent_contents_are_reported_as_corrupt(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  _rewrite(path, obs_size=31)
  with pytest.raises(checkpoint.CheckpointError, match='corrupt'):
    checkpoint.load_checkpoint(path)
  checkpoint.save_checkpoint(path, _state())
  _rewrite(path, epoch=-3)
  with pytest.raises(checkpoint.CheckpointError, match='corrupt.*epoch'):
    checkpoint.load_checkpoint(path)


def test_shape_mismatch_names_both_shapes(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  with pytest.raises(checkpoint.CheckpointMismatchError) as error:
    checkpoint.load_checkpoint(
      path, expected_obs_size=31, expected_action_size=ACTION_SIZE
    )
  message = str(error.value)
  assert str(path) in message
  assert '(27, 12)' in message and '(31, 12)' in message
  assert "'random'" in message and "'bezier'" in message
  assert isinstance(error.value, checkpoint.CheckpointError)
  assert isinstance(error.value, ValueError)
  with pytest.raises(checkpoint.CheckpointMismatchError, match=r'\(any, 8\)'):
    checkpoint.load_checkpoint(path, expected_action_size=8)


def test_trainer_state_validation():
  with pytest.raises(ValueError, match='JSON object'):
    _state(config_json='[1, 2]')
  with pytest.raises(ValueError, match='JSON object string'):
    _state(config_json='{not json')
  with pytest.raises(ValueError, match='best_distance'):
    _state(best_distance=math.nan)
  with pytest.raises(ValueError, match='epoch'):
    _state(epoch=-1)
  with pytest.raises(ValueError, match='best_theta'):
    _state(best_theta=np.zeros((OBS_SIZE, 8)))
  with pytest.raises(ValueError, match='stats have 3 components'):
    _state(stats=normalizer.empty_stats(3))
  with pytest.raises(ValueError, match='theta must be finite'):
    _state(theta=np.full((OBS_SIZE, ACTION_SIZE), np.inf))


def test_trainer_state_is_immutable_and_canonical():
  state = _state(config_json='{"b": 1,   "a": [1, 2]}')
  assert state.config_json == '{"b":1,"a":[1,2]}'  # Key order is kept.
  with pytest.raises(ValueError):
    state.theta[0, 0] = 1.0
  with pytest.raises(AttributeError):
    state.epoch = 9


def test_a_zip_with_a_bad_member_is_corrupt(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  with zipfile.ZipFile(path, 'w') as archive:
    archive.writestr('metadata.npy', b'not an npy file')
  with pytest.raises(checkpoint.CheckpointError, match='corrupt'):
    checkpoint.load_checkpoint(path)


@pytest.mark.skipif(os.name != 'posix', reason='POSIX file modes.')
def test_saved_files_get_the_usual_mode(tmp_path):
  path = tmp_path / 'checkpoint.npz'
  checkpoint.save_checkpoint(path, _state())
  assert os.stat(path).st_mode & 0o777 == 0o644
