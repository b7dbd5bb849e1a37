"""The files of a training run in its work directory, for any trainer.

A run's config is saved with its checkpoint and only the run it came from
may resume it; its progress is a CSV with one row per iteration, rewritten
atomically so that a killed run leaves the old file or the new one. The ARS
trainer and the PPO trainer (`rat_suite.ppo`) both keep their runs this way.

A write that fails (a full disk, a read-only directory) leaves no temporary
file and raises `WriteError`, which names the file and the cause.

A finished run's progress may be kept compressed beside where the CSV was
(`compress_progress`: the campaign does so, to keep its results small);
every reader takes either, and a trainer that resumes such a run writes the
plain CSV again.
"""

from collections.abc import Callable
from collections.abc import Iterator
from collections.abc import Mapping
from collections.abc import Sequence
import contextlib
import csv
import gzip
import json
import os
import shutil
import tempfile
from typing import IO, Any

import ml_collections


def config_json(config: ml_collections.ConfigDict) -> str:
  """The config as canonical JSON (sorted keys): what a checkpoint keeps."""
  return json.dumps(config.to_dict(), sort_keys=True)


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
  """Nested dicts as one dict with dotted keys ('ars.noise')."""
  out = {}
  for key, value in tree.items():
    name = f'{prefix}{key}'
    if isinstance(value, Mapping):
      out.update(flatten(value, name + '.'))
    else:
      out[name] = value
  return out


SETTINGS_ADDED_LATER: dict[str, Any] = {}
"""Setting -> the value that runs from before the setting existed computed
with. A checkpoint without the setting matches a config with that value, so
adding a setting does not orphan earlier runs. Filled by
`register_added_setting` in the modules that own the settings."""


def register_added_setting(name: str, value_before: Any) -> None:
  """Declares that dotted setting `name` is new, and what earlier runs did."""
  SETTINGS_ADDED_LATER[name] = value_before


def check_same_run(
  saved: Mapping[str, Any],
  config: ml_collections.ConfigDict,
  path: str,
  resumable: Sequence[str],
  error: type[Exception],
) -> None:
  """Raises `error` unless `config` is the saved run's, up to `resumable`.

  Args:
    saved: The config the checkpoint at `path` was written with.
    config: This call's config.
    path: The checkpoint, for the message.
    resumable: Dotted settings a resumed run may change.
    error: The exception class to raise.
  """
  saved = flatten(saved)
  current = flatten(json.loads(config_json(config)))
  for name, value in SETTINGS_ADDED_LATER.items():
    if name not in saved and name in current:
      saved[name] = value
  differing = sorted(
    name
    for name in set(saved) | set(current)
    if name not in resumable and saved.get(name) != current.get(name)
  )
  if differing:
    details = '; '.join(
      f'{name}: checkpoint {saved.get(name)!r}, config {current.get(name)!r}'
      for name in differing[:5]
    )
    raise error(
      f'{path} belongs to a run with another config ({details}). Use a new '
      f"--workdir, or the checkpoint's config. A resumed run may change "
      f'only {", ".join(resumable)}.'
    )


def check_same_twin(
  saved: str, current: str, path: str, error: type[Exception]
) -> None:
  """Raises `error` naming both fingerprints unless they agree: a run
  resumes only on the twin it was trained on (`rat_suite.twin`).

  Args:
    saved: The fingerprint stored with the checkpoint at `path`; '' for a
      file from before fingerprints.
    current: The fingerprint of the environment this call builds.
    path: The checkpoint, for the message.
    error: The exception class to raise.
  """
  if saved == current:
    return
  shown = saved or 'none (written before twin fingerprints)'
  raise error(
    f'{path} was trained on twin {shown}; this code builds twin '
    f'{current or "none"}. Resuming would mix two twins in one run: use a '
    'new --workdir, or resume with the code, MuJoCo and dm_control that '
    'made it.'
  )


COMPRESSED_SUFFIX = '.gz'
"""A compressed progress CSV is the CSV's path with this added."""


def progress_rows(path: str) -> list[dict[str, str]] | None:
  """Every row of the progress CSV at `path`, or of its compressed copy
  (`path` + COMPRESSED_SUFFIX); None when there is neither."""
  for name, opener in ((path, open), (path + COMPRESSED_SUFFIX, gzip.open)):
    try:
      with opener(name, 'rt', newline='') as f:
        return list(csv.DictReader(f))
    except FileNotFoundError:
      continue
  return None


def progress_numbers(rows: Sequence[Mapping[str, str]]) -> dict[str, list]:
  """The columns of progress rows as floats (True/False as 1/0), by name."""

  def number(text: str) -> float:
    return float(text == 'True') if text in ('True', 'False') else float(text)

  if not rows:
    return {}
  return {key: [number(row[key]) for row in rows] for key in rows[0]}


def read_progress(path: str, index_field: str, keep: int) -> list[dict]:
  """Rows of an earlier progress CSV whose `index_field` is below `keep`
  (the iterations a checkpoint holds); [] when there is no file."""
  return [
    row
    for row in progress_rows(path) or []
    # A short row has None for its missing fields: not a row to keep.
    if (row.get(index_field) or '').isdigit() and int(row[index_field]) < keep
  ]


def compress_progress(path: str) -> bool:
  """Replaces the progress CSV at `path` by its gzip copy, `path` +
  COMPRESSED_SUFFIX (level 9, no name or time in the header: the same rows
  give the same bytes); False when there is no plain CSV. For finished
  runs: a resumed one writes the plain CSV again (`write_progress`)."""
  try:
    with open(path, 'rb') as f:
      data = f.read()
  except FileNotFoundError:
    return False
  packed = gzip.compress(data, compresslevel=9, mtime=0)
  write_atomically(
    path + COMPRESSED_SUFFIX, lambda f: f.write(packed), binary=True
  )
  os.remove(path)
  return True


class WriteError(OSError):
  """A file of a run could not be written: 'cannot write PATH: CAUSE'."""

  def __init__(self, path: str, cause: OSError) -> None:
    super().__init__(cause.errno, cause.strerror or str(cause), path)

  def __str__(self) -> str:
    return f'cannot write {self.filename}: {self.strerror}'


@contextlib.contextmanager
def writing(path: str) -> Iterator[None]:
  """Turns an OSError inside the block into a `WriteError` naming `path`.

  The writes of a full disk fail in `write`, `flush` or `fsync`, whose
  errors name no file; the file meant is `path`, not its temporary.
  """
  try:
    yield
  except WriteError:
    raise
  except OSError as error:
    raise WriteError(os.fspath(path), error) from error


def write_atomically(
  path: str, write: Callable[[IO[Any]], Any], binary: bool = False
) -> None:
  """Calls write(file) on a temporary file, fsyncs it, renames it to path.

  On any failure (a full disk, a signal) the temporary file is removed and
  path is left as it was; an OSError comes out as a `WriteError`. The file
  is text (newlines as written) unless `binary`. The temporary
  (`.<name>.<random>.tmp` beside it) is this call's own, so that two
  processes writing one file (two campaign runners' progress, a report's
  cache) never write into each other's: the last rename wins, whole.
  """
  with writing(path):
    fd, tmp = tempfile.mkstemp(
      prefix=f'.{os.path.basename(path)}.',
      suffix='.tmp',
      dir=os.path.dirname(os.path.abspath(path)),
    )
    try:
      with open(fd, 'wb') if binary else open(fd, 'w', newline='') as f:
        # mkstemp makes the file owner-only; results get the usual mode.
        os.chmod(tmp, 0o644)
        write(f)
        f.flush()
        os.fsync(f.fileno())
      os.replace(tmp, path)
    except BaseException:
      with contextlib.suppress(OSError):
        os.remove(tmp)
      raise


def write_text_atomically(path: str, text: str) -> None:
  """`text` as the file at `path`, atomically (`write_atomically`)."""
  write_atomically(path, lambda f: f.write(text))


def copy_atomically(source: str, destination: str) -> None:
  """A copy of the file `source` at `destination`, atomically, with the
  source's times and mode. A source that cannot be read is its own error
  (an OSError naming it); a failing write is a `WriteError`."""
  with open(source, 'rb') as original:
    write_atomically(
      destination, lambda f: shutil.copyfileobj(original, f), binary=True
    )
  shutil.copystat(source, destination)


def write_progress(
  path: str, fields: Sequence[str], rows: Sequence[Mapping[str, Any]]
) -> None:
  """Writes the progress CSV atomically (a compressed copy from before, now
  stale, is removed)."""

  def write(f):
    writer = csv.DictWriter(f, fieldnames=list(fields))
    writer.writeheader()
    writer.writerows(rows)

  write_atomically(path, write)
  with contextlib.suppress(FileNotFoundError):
    os.remove(path + COMPRESSED_SUFFIX)


def write_config(path: str, config: ml_collections.ConfigDict) -> None:
  """The run's config, readable (config.json), written atomically."""
  write_atomically(
    path,
    lambda f: f.write(config.to_json_best_effort(indent=2, sort_keys=True)),
  )
