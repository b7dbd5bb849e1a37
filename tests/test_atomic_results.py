"""Results files are written atomically: a failure mid-write leaves the last
complete file and no temporary (tables, JSON, figures, copied policies)."""

import csv
import errno
import os

import numpy as np
import pytest

from rat_suite.common import run_files
from rat_suite.experiments import figures
from rat_suite.experiments import writers


def _full_disk(*args, **kwargs):
  raise OSError(errno.ENOSPC, 'No space left on device')


def test_a_table_that_fails_mid_write_leaves_the_last_one(
  tmp_path, monkeypatch
):
  path = str(tmp_path / 'table.csv')
  writers.write_csv(path, [{'a': 1.0, 'b': 'x'}])
  before = open(path).read()
  assert before == 'a,b\n1,x\n'
  # The header is written, then the disk is full at the first row.
  monkeypatch.setattr(csv.DictWriter, 'writerow', _full_disk)
  with pytest.raises(
    run_files.WriteError, match=rf'^cannot write {path}: No space left'
  ):
    writers.write_csv(path, [{'a': 2.0, 'b': 'y'}])
  assert open(path).read() == before
  assert os.listdir(tmp_path) == ['table.csv']


def test_json_that_cannot_be_serialised_touches_nothing(tmp_path):
  path = str(tmp_path / 'result.json')
  writers.write_json(path, {'advance': 1.5})
  before = open(path).read()
  assert before == '{\n "advance": 1.5\n}\n'
  with pytest.raises(TypeError):
    writers.write_json(path, {'advance': object()})
  assert open(path).read() == before
  assert os.listdir(tmp_path) == ['result.json']


def test_a_figure_that_fails_mid_write_leaves_the_last_one(tmp_path):
  pyplot = figures._pyplot()  # pylint: disable=protected-access
  path = str(tmp_path / 'curve.png')
  figure = pyplot.figure()
  pyplot.plot([0, 1], [0, 1])
  figures._save(figure, path)  # pylint: disable=protected-access
  before = open(path, 'rb').read()
  assert before[:8] == b'\x89PNG\r\n\x1a\n'

  def failing_savefig(f, **kwargs):
    f.write(b'\x89PNG partial')
    _full_disk()

  failing = pyplot.figure()
  failing.savefig = failing_savefig
  with pytest.raises(run_files.WriteError, match='No space left'):
    figures._save(failing, path)  # pylint: disable=protected-access
  assert not pyplot.fignum_exists(failing.number)  # Closed all the same.
  assert open(path, 'rb').read() == before
  assert os.listdir(tmp_path) == ['curve.png']


def test_a_copy_keeps_bytes_and_times_and_a_missing_source_names_itself(
  tmp_path,
):
  source = tmp_path / 'checkpoint.npz'
  np.savez(source, theta=np.arange(3.0))
  os.utime(source, (1_000_000_000, 1_000_000_000))
  destination = str(tmp_path / 'copy.npz')
  run_files.copy_atomically(str(source), destination)
  assert open(destination, 'rb').read() == source.read_bytes()
  assert os.stat(destination).st_mtime == 1_000_000_000
  missing = str(tmp_path / 'missing.npz')
  with pytest.raises(FileNotFoundError, match='missing.npz'):
    run_files.copy_atomically(missing, destination)
  assert sorted(os.listdir(tmp_path)) == ['checkpoint.npz', 'copy.npz']
