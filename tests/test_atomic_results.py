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
  from PIL import Image  # pylint: disable=g-import-not-at-top

  with Image.open(path) as image:  # A palette: a third of the bytes.
    assert image.mode == 'P'
    assert len(image.getcolors()) <= figures.PNG_COLOURS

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


def test_a_c_export_that_fails_mid_write_leaves_the_last_files(
  tmp_path, monkeypatch
):
  from test_export_c_values import _policy  # pylint: disable=g-import-not-at-top

  from rat_suite.export import c_policy  # pylint: disable=g-import-not-at-top

  out = str(tmp_path / 'c')
  c_policy.write_files(_policy(), out, 'double')
  before = {n: open(os.path.join(out, n)).read() for n in os.listdir(out)}
  assert sorted(before) == ['rat_policy.c', 'rat_policy.h']
  real_write = run_files.write_atomically

  def full_at_the_source(path, write, binary=False):
    if path.endswith('.c'):
      return real_write(path, lambda f: (f.write('/* half'), _full_disk()))
    return real_write(path, write, binary)

  monkeypatch.setattr(run_files, 'write_atomically', full_at_the_source)
  with pytest.raises(
    run_files.WriteError, match=r'rat_policy\.c: No space left'
  ):
    c_policy.write_files(_policy(std_floor=0.5), out, 'float')
  # The header is the new one; the source is the last complete one.
  assert sorted(os.listdir(out)) == ['rat_policy.c', 'rat_policy.h']
  assert (
    open(os.path.join(out, 'rat_policy.c')).read() == before['rat_policy.c']
  )
  assert (
    open(os.path.join(out, 'rat_policy.h')).read() != before['rat_policy.h']
  )
