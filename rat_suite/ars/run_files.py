"""The files of a training run in its work directory, for any trainer.

A run's config is saved with its checkpoint and only the run it came from
may resume it; its progress is a CSV with one row per iteration, rewritten
atomically so that a killed run leaves the old file or the new one. The ARS
trainer and the PPO trainer (`rat_suite.ppo`) both keep their runs this way.
"""

from collections.abc import Callable
from collections.abc import Mapping
from collections.abc import Sequence
import csv
import json
import os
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


def read_progress(path: str, index_field: str, keep: int) -> list[dict]:
  """Rows of an earlier progress CSV whose `index_field` is below `keep`
  (the iterations a checkpoint holds); [] when there is no file."""
  if not os.path.exists(path):
    return []
  with open(path, newline='') as f:
    return [
      row
      for row in csv.DictReader(f)
      if row.get(index_field, '').isdigit() and int(row[index_field]) < keep
    ]


def write_atomically(path: str, write: Callable[[IO[str]], Any]) -> None:
  """Calls write(file) on a temporary file, fsyncs it, renames it to path."""
  tmp = path + '.tmp'
  with open(tmp, 'w', newline='') as f:
    write(f)
    f.flush()
    os.fsync(f.fileno())
  os.replace(tmp, path)


def write_progress(
  path: str, fields: Sequence[str], rows: Sequence[Mapping[str, Any]]
) -> None:
  """Writes the progress CSV atomically."""

  def write(f):
    writer = csv.DictWriter(f, fieldnames=list(fields))
    writer.writeheader()
    writer.writerows(rows)

  write_atomically(path, write)


def write_config(path: str, config: ml_collections.ConfigDict) -> None:
  """The run's config, readable (config.json), written atomically."""
  write_atomically(
    path,
    lambda f: f.write(config.to_json_best_effort(indent=2, sort_keys=True)),
  )
