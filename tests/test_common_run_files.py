"""A run's files: resume only the same run, progress written atomically."""

import gzip

import ml_collections
import pytest

from rat_suite.common import run_files


def _config(noise=0.05, epochs=10):
  return ml_collections.ConfigDict(
    {'ars': {'noise': noise, 'num_epochs': epochs}, 'seed': 0}
  )


def test_flatten_gives_dotted_names():
  assert run_files.flatten({'a': {'b': 1, 'c': {'d': 2}}, 'e': 3}) == {
    'a.b': 1,
    'a.c.d': 2,
    'e': 3,
  }


def test_a_resumable_change_passes_and_another_names_the_field():
  saved = _config().to_dict()
  run_files.check_same_run(
    saved, _config(epochs=20), 'ck', ('ars.num_epochs',), RuntimeError
  )
  with pytest.raises(
    RuntimeError,
    match=r'ars\.noise: checkpoint 0\.05, '
    r'config 0\.1',
  ):
    run_files.check_same_run(
      saved, _config(noise=0.1), 'ck', ('ars.num_epochs',), RuntimeError
    )


def test_progress_round_trip_keeps_only_the_checkpointed_rows(tmp_path):
  path = str(tmp_path / 'progress.csv')
  rows = [{'epoch': i, 'value': i * 1.5} for i in range(4)]
  run_files.write_progress(path, ('epoch', 'value'), rows)
  kept = run_files.read_progress(path, 'epoch', 2)
  assert [(int(r['epoch']), float(r['value'])) for r in kept] == [
    (0, 0.0),
    (1, 1.5),
  ]
  assert run_files.read_progress(str(tmp_path / 'none.csv'), 'epoch', 2) == []
  assert sorted(p.name for p in tmp_path.iterdir()) == ['progress.csv']


def test_a_setting_added_later_matches_only_at_the_value_runs_had_before(
  monkeypatch,
):
  monkeypatch.setitem(run_files.SETTINGS_ADDED_LATER, 'a.new', 'old_way')
  saved = {'a': {'x': 1}}  # Written before 'a.new' existed.
  config = ml_collections.ConfigDict({'a': {'x': 1, 'new': 'old_way'}})
  run_files.check_same_run(saved, config, 'ckpt', (), ValueError)
  config.a.new = 'new_way'
  with pytest.raises(ValueError, match="a.new: checkpoint 'old_way'"):
    run_files.check_same_run(saved, config, 'ckpt', (), ValueError)
  # A checkpoint that has the setting is compared as it is.
  with pytest.raises(ValueError, match='a.new'):
    run_files.check_same_run(
      {'a': {'x': 1, 'new': 'other'}},
      ml_collections.ConfigDict({'a': {'x': 1, 'new': 'old_way'}}),
      'ckpt',
      (),
      ValueError,
    )


def test_a_setting_only_one_side_has_is_a_difference():
  # The saved run lacks a setting this config has (and that no one declared
  # as added later), or has one this config lacks: both are another run.
  saved = run_files.flatten({'ars': {'noise': 0.05}})
  config = ml_collections.ConfigDict({'ars': {'noise': 0.05, 'extra': 1}})
  with pytest.raises(
    ValueError,
    match=r'^ck belongs to a run with another config \(ars\.extra: '
    r'checkpoint None, config 1\)\. Use a new --workdir',
  ):
    run_files.check_same_run(
      {'ars': {'noise': 0.05}}, config, 'ck', (), ValueError
    )
  assert saved == {'ars.noise': 0.05}
  fewer = ml_collections.ConfigDict({'ars': {}})
  with pytest.raises(ValueError, match=r'ars\.noise: checkpoint 0\.05, config'):
    run_files.check_same_run(
      {'ars': {'noise': 0.05}}, fewer, 'ck', (), ValueError
    )
  # Two differences are joined by '; '.
  both = ml_collections.ConfigDict({'ars': {'noise': 0.1, 'extra': 1}})
  with pytest.raises(
    ValueError, match=r'ars\.extra: checkpoint None, config 1; ars\.noise'
  ):
    run_files.check_same_run(
      {'ars': {'noise': 0.05}}, both, 'ck', (), ValueError
    )


def test_config_json_sorts_the_keys():
  config = ml_collections.ConfigDict({'b': 1, 'a': {'d': 2, 'c': 3}})
  assert run_files.config_json(config) == '{"a": {"c": 3, "d": 2}, "b": 1}'


def test_register_added_setting_keeps_what_earlier_runs_did(monkeypatch):
  monkeypatch.setattr(run_files, 'SETTINGS_ADDED_LATER', {})
  run_files.register_added_setting('env.new_thing', 0.5)
  assert run_files.SETTINGS_ADDED_LATER == {'env.new_thing': 0.5}


def test_read_progress_skips_rows_without_the_index(tmp_path):
  path = tmp_path / 'progress.csv'
  path.write_text('value,epoch\n0,a\nb,\nc,x\nd,1\ne,2\nf\n')
  rows = run_files.read_progress(str(path), 'epoch', 2)
  # '', 'x' and a short row (no epoch at all: None) are skipped.
  assert [r['value'] for r in rows] == ['d']
  # A file without the index column at all keeps nothing.
  assert run_files.read_progress(str(path), 'update', 5) == []


def test_check_same_twin_messages_whole():
  with pytest.raises(ValueError) as error:
    run_files.check_same_twin('', 'twin-b', 'ck', ValueError)
  assert str(error.value) == (
    'ck was trained on twin none (written before twin fingerprints); this '
    'code builds twin twin-b. Resuming would mix two twins in one run: use '
    'a new --workdir, or resume with the code, MuJoCo and dm_control that '
    'made it.'
  )
  with pytest.raises(ValueError) as error:
    run_files.check_same_twin('twin-a', '', 'ck', ValueError)
  assert 'this code builds twin none. Resuming' in str(error.value)


def test_a_compressed_progress_reads_as_the_plain_one(tmp_path):
  path = str(tmp_path / 'progress.csv')
  rows = [{'epoch': i, 'value': i * 1.5, 'fell': i == 2} for i in range(4)]
  run_files.write_progress(path, ('epoch', 'value', 'fell'), rows)
  plain = run_files.progress_rows(path)
  with open(path, 'rb') as f:
    data = f.read()
  assert run_files.compress_progress(path)
  assert sorted(p.name for p in tmp_path.iterdir()) == ['progress.csv.gz']
  assert run_files.progress_rows(path) == plain
  assert run_files.read_progress(path, 'epoch', 2) == plain[:2]
  # No name and no time in the header: the same rows give the same bytes.
  with open(path + '.gz', 'rb') as f:
    packed = f.read()
  assert packed == gzip.compress(data, compresslevel=9, mtime=0)
  assert packed[4:8] == b'\0\0\0\0'  # mtime
  assert not run_files.compress_progress(path)  # Nothing plain left.
  assert run_files.progress_rows(str(tmp_path / 'none.csv')) is None


def test_progress_numbers_by_hand():
  rows = [
    {'epoch': '1', 'advance': '0.5', 'fell': 'False'},
    {'epoch': '2', 'advance': '-1e-3', 'fell': 'True'},
  ]
  assert run_files.progress_numbers(rows) == {
    'epoch': [1.0, 2.0],
    'advance': [0.5, -0.001],
    'fell': [0.0, 1.0],
  }
  assert run_files.progress_numbers([]) == {}


def test_writing_a_resumed_runs_progress_removes_its_stale_compressed_copy(
  tmp_path,
):
  path = str(tmp_path / 'progress.csv')
  run_files.write_progress(path, ('epoch',), [{'epoch': 0}])
  run_files.compress_progress(path)
  rows = run_files.read_progress(path, 'epoch', 1) + [{'epoch': 1}]
  run_files.write_progress(path, ('epoch',), rows)
  assert sorted(p.name for p in tmp_path.iterdir()) == ['progress.csv']
  assert [r['epoch'] for r in run_files.progress_rows(path)] == ['0', '1']
