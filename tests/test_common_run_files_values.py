"""A run's files by value: the exact CSV and config text, the write error's
fields, what an atomic write leaves when it fails, and the whole message of
a refused resume; and campaign.json's exact text."""

import errno
import os

import ml_collections
import pytest

from rat_suite.common import run_files
from rat_suite.experiments import campaign


def test_a_write_error_names_the_file_and_keeps_the_cause():
  error = run_files.WriteError(
    '/d/p.csv', OSError(28, 'No space left on device')
  )
  assert isinstance(error, OSError)
  assert error.errno == errno.ENOSPC
  assert error.strerror == 'No space left on device'
  assert error.filename == '/d/p.csv'
  assert str(error) == 'cannot write /d/p.csv: No space left on device'
  # A cause without an errno or strerror is named by its text.
  bare = run_files.WriteError('/d/p.csv', OSError('the disk said no'))
  assert bare.errno is None
  assert str(bare) == 'cannot write /d/p.csv: the disk said no'


def test_writing_turns_an_oserror_into_a_write_error_once():
  with pytest.raises(run_files.WriteError) as caught:
    with run_files.writing('outer'):
      with run_files.writing('inner'):
        raise PermissionError(13, 'Permission denied', 'inner.tmp')
  assert caught.value.filename == 'inner'
  assert caught.value.errno == 13
  assert isinstance(caught.value.__cause__, PermissionError)
  with pytest.raises(KeyError):
    with run_files.writing('x'):
      raise KeyError('not a file error')


def test_write_progress_and_config_exactly(tmp_path):
  path = str(tmp_path / 'progress.csv')
  run_files.write_progress(
    path,
    ('epoch', 'value'),
    [{'epoch': 0, 'value': 1.5}, {'epoch': 1, 'value': -2}],
  )
  with open(path, newline='') as f:
    assert f.read() == 'epoch,value\r\n0,1.5\r\n1,-2\r\n'
  config = ml_collections.ConfigDict({'b': {'y': 1, 'x': 'z'}, 'a': 2.5})
  run_files.write_config(str(tmp_path / 'config.json'), config)
  with open(tmp_path / 'config.json') as f:
    assert f.read() == (
      '{\n  "a": 2.5,\n  "b": {\n    "x": "z",\n    "y": 1\n  }\n}'
    )
  assert sorted(os.listdir(tmp_path)) == ['config.json', 'progress.csv']


@pytest.mark.parametrize(
  'error, raised',
  [
    (OSError(28, 'No space left'), run_files.WriteError),
    (KeyboardInterrupt(), KeyboardInterrupt),  # A signal mid-write.
  ],
)
def test_a_failed_atomic_write_keeps_the_old_file_and_no_temporary(
  tmp_path, error, raised
):
  path = str(tmp_path / 'data.txt')
  run_files.write_atomically(path, lambda f: f.write('old'))

  def write(f):
    f.write('half')
    # The temporary: beside the file, hidden, this call's own.
    (temporary,) = [n for n in os.listdir(tmp_path) if n != 'data.txt']
    assert temporary.startswith('.data.txt.') and temporary.endswith('.tmp')
    raise error

  with pytest.raises(raised) as caught:
    run_files.write_atomically(path, write)
  if raised is run_files.WriteError:
    assert caught.value.filename == path
    assert str(caught.value) == f'cannot write {path}: No space left'
  assert os.listdir(tmp_path) == ['data.txt']
  with open(path) as f:
    assert f.read() == 'old'


def test_a_refused_resume_lists_five_settings_and_what_may_change():
  saved = {'a': 1, 'b': 2, 'c': 3, 'd': 4, 'e': 5, 'f': 6, 'n': {'keep': 1}}
  current = ml_collections.ConfigDict(
    {'a': 0, 'b': 0, 'c': 0, 'd': 0, 'e': 0, 'f': 0, 'n': {'keep': 2}}
  )
  with pytest.raises(RuntimeError) as caught:
    run_files.check_same_run(
      saved, current, 'run/ck.npz', ('n.keep', 'seed'), RuntimeError
    )
  assert str(caught.value) == (
    'run/ck.npz belongs to a run with another config (a: checkpoint 1, '
    'config 0; b: checkpoint 2, config 0; c: checkpoint 3, config 0; d: '
    'checkpoint 4, config 0; e: checkpoint 5, config 0). Use a new '
    "--workdir, or the checkpoint's config. A resumed run may change only "
    'n.keep, seed.'
  )
  # The resumable setting alone differs: no error.
  run_files.check_same_run(
    {'n': {'keep': 1}},
    ml_collections.ConfigDict({'n': {'keep': 9}}),
    'ck',
    ('n.keep',),
    RuntimeError,
  )


def test_flatten_with_a_prefix():
  assert run_files.flatten({'a': {'b': 1, 'c': {'d': 2}}, 'e': 3}, 'x.') == {
    'x.a.b': 1,
    'x.a.c.d': 2,
    'x.e': 3,
  }


def test_read_progress_keeps_rows_below_the_checkpoint(tmp_path):
  path = str(tmp_path / 'p.csv')
  with open(path, 'w') as f:
    f.write('epoch,v\n0,a\n1,b\n2,c\n3,d\n')
  assert [r['v'] for r in run_files.read_progress(path, 'epoch', 3)] == [
    'a',
    'b',
    'c',
  ]
  assert run_files.read_progress(path, 'epoch', 0) == []


def test_campaign_json_is_written_sorted_with_one_space_indents(
  tmp_path, monkeypatch
):
  def progress(root, protocol, workdir):
    assert (root, protocol, workdir) == (str(tmp_path / 'r'), 'proto', 'w')
    return {'zeta': [1, {'b': 2, 'a': None}], 'alpha': 'x'}

  monkeypatch.setattr(campaign, 'progress', progress)
  data = campaign.write_progress(str(tmp_path / 'r'), 'proto', 'w')
  assert data == {'zeta': [1, {'b': 2, 'a': None}], 'alpha': 'x'}
  with open(tmp_path / 'r' / 'campaign.json') as f:
    assert f.read() == (
      '{\n "alpha": "x",\n "zeta": [\n  1,\n  {\n   "a": null,\n'
      '   "b": 2\n  }\n ]\n}\n'
    )
  assert os.listdir(tmp_path / 'r') == ['campaign.json']


def test_the_campaign_writes_its_progress_before_and_after_every_run(
  tmp_path, monkeypatch
):
  from rat_suite.experiments import protocol as protocol_lib  # pylint: disable=g-import-not-at-top
  from rat_suite.experiments import runs as runs_lib  # pylint: disable=g-import-not-at-top

  events = []

  def progress(root, protocol, workdir):
    events.append(('progress', root, workdir))
    return {'n': len(events)}

  trained = set()

  def ensure_runs(
    root, specs, protocol, execution, log, poll, after_each, wait_for_others
  ):
    assert poll == 30.0  # The default: a runner looks again every 30 s.
    assert not wait_for_others  # No other runner: nothing left to wait for.
    for spec in specs:  # A cell's runs at once; progress after each.
      events.append(('run', root, [spec.name]))
      trained.add(spec)
      after_each(None)

  def status(root, spec, protocol):
    done = protocol.num_epochs if spec in trained else 0
    return runs_lib.RunStatus(spec, done, protocol.num_epochs)

  monkeypatch.setattr(campaign, 'progress', progress)
  monkeypatch.setattr(runs_lib, 'ensure_runs', ensure_runs)
  monkeypatch.setattr(runs_lib, 'status', status)
  paper = protocol_lib.get('paper')
  cells = (
    campaign.Cell('one', ('ours',), ('flat',), 'claim A'),
    campaign.Cell('two', ('rahme',), ('hills',), 'claim B'),
  )
  lines = []
  workdir = str(tmp_path)
  data = campaign.run(workdir, paper, log=lines.append, cells=cells)
  root = os.path.join(workdir, 'paper')
  names = [s.name for c in cells for s in c.specs(paper.seeds)]
  expected = [('progress', root, workdir)]
  for name in names:
    expected += [('run', root, [name]), ('progress', root, workdir)]
  expected.append(('progress', root, workdir))
  assert events == expected
  assert len(names) == 6
  assert data == {'n': len(expected)}
  assert lines == ["cell 'one' (claim A):", "cell 'two' (claim B):"]


def test_an_atomic_write_into_a_missing_directory_names_the_file(tmp_path):
  path = str(tmp_path / 'gone' / 'progress.csv')
  with pytest.raises(run_files.WriteError) as caught:
    run_files.write_progress(path, ('epoch',), [])
  assert caught.value.errno == errno.ENOENT
  assert str(caught.value) == f'cannot write {path}: No such file or directory'


def test_the_campaigns_time_left_is_the_sum_of_its_runs(tmp_path, monkeypatch):
  from rat_suite.experiments import protocol as protocol_lib  # pylint: disable=g-import-not-at-top

  monkeypatch.setattr(campaign, 'seconds_left', lambda status, protocol: 3600.0)
  data = campaign.progress(str(tmp_path), protocol_lib.get('paper'), 'w')
  # 108 runs of an hour each (the campaign's cells: tests/test_campaign.py).
  assert data['seconds_left_estimate'] == 388_800.0
  assert data['hours_left_estimate'] == 108.0
  monkeypatch.setattr(campaign, 'seconds_left', lambda status, protocol: 0.0)
  data = campaign.progress(str(tmp_path), protocol_lib.get('paper'), 'w')
  assert data['seconds_left_estimate'] == 0.0
  assert data['hours_left_estimate'] == 0.0


def test_two_writers_of_one_file_never_share_a_temporary(tmp_path):
  """A second writer of the same file (another campaign runner) finishing
  while the first is still writing: each rename is whole, the last wins, no
  temporary is left; the file gets the usual mode, not mkstemp's 0600."""
  path = str(tmp_path / 'campaign.json')

  def first(f):
    f.write('first, ')
    run_files.write_atomically(path, lambda g: g.write('second'))
    with open(path) as done:
      assert done.read() == 'second'
    f.write('whole')

  run_files.write_atomically(path, first)
  with open(path) as f:
    assert f.read() == 'first, whole'
  assert os.listdir(tmp_path) == ['campaign.json']
  assert os.stat(path).st_mode & 0o777 == 0o644


def test_an_unwritable_folder_is_a_write_error_naming_the_file(tmp_path):
  path = str(tmp_path / 'missing' / 'data.txt')
  with pytest.raises(run_files.WriteError) as caught:
    run_files.write_atomically(path, lambda f: f.write('x'))
  assert caught.value.filename == path
  assert caught.value.errno == errno.ENOENT
