"""Writing an experiment's results: its JSON, its CSV and its policies.

The JSON holds everything (`jsonable`: non-finite numbers as null, a run as
its name); the CSV the table's rows, nested cells flattened to 'a.b'
columns, so that a spreadsheet reads them without this package.
"""

from collections.abc import Callable
from collections.abc import Iterable
from collections.abc import Sequence
import csv
from importlib import metadata
import json
import os
from typing import Any

import numpy as np

from rat_suite.common import maths_library
from rat_suite.common import run_files
from rat_suite.experiments import runs as runs_lib

VERSIONED_PACKAGES = ('mujoco', 'dm-control', 'numpy', 'numba')
"""The packages whose versions each results file records: another MuJoCo
release changes the physics in its last bits, and so every trained run."""


def jsonable(value):
  """`value` with every number, run and container as JSON writes it."""
  if isinstance(value, dict):
    return {str(k): jsonable(v) for k, v in value.items()}
  if isinstance(value, (list, tuple)):
    return [jsonable(v) for v in value]
  if isinstance(value, runs_lib.RunSpec):
    return value.name
  if isinstance(value, (np.floating, float)):
    return None if not np.isfinite(value) else float(value)
  if isinstance(value, np.integer):
    return int(value)
  if isinstance(value, np.bool_):
    return bool(value)
  return value


def flat_row(row: dict[str, Any]) -> dict[str, Any]:
  """One level of nesting flattened: {'a': {'b': 1}} -> {'a.b': 1}."""
  out = {}
  for key, value in row.items():
    if isinstance(value, dict):
      for inner, v in value.items():
        out[f'{key}.{inner}'] = v
    else:
      out[key] = value
  return out


def write_csv(path: str, rows: Sequence[dict[str, Any]]) -> None:
  """Rows (nested dicts flattened to 'a.b' columns) as a CSV file,
  atomically (`run_files.write_atomically`)."""
  flat = [flat_row(jsonable(r)) for r in rows]
  fields = []
  for row in flat:
    fields += [k for k in row if k not in fields]
  # A measure that is a cell in some rows and missing (None) in others
  # keeps only the cell's columns.
  fields = [k for k in fields if not any(f.startswith(k + '.') for f in fields)]

  def write(f) -> None:
    writer = csv.DictWriter(f, fieldnames=fields)
    writer.writeheader()
    for row in flat:
      writer.writerow(
        {
          k: ('' if v is None else f'{v:.6g}' if isinstance(v, float) else v)
          for k, v in row.items()
          if k in fields
        }
      )

  run_files.write_atomically(path, write)


def write_json(path: str, data: dict[str, Any]) -> None:
  """`data` (`jsonable`) as indented JSON with sorted keys, atomically."""
  # Serialised first: a value JSON cannot hold fails before any write.
  text = json.dumps(jsonable(data), indent=1, sort_keys=True) + '\n'
  run_files.write_text_atomically(path, text)


def copy_policy(
  results_dir: str, spec: runs_lib.RunSpec, files: Iterable[str]
) -> None:
  """A run's policy files into `<results_dir>/policies/<method>/<task>/
  seed_<n>/`, where the committed results keep them."""
  destination = os.path.join(
    results_dir, 'policies', spec.method, spec.task, f'seed_{spec.seed}'
  )
  os.makedirs(destination, exist_ok=True)
  for path in files:
    run_files.copy_atomically(
      path, os.path.join(destination, os.path.basename(path))
    )


def versions() -> dict[str, str]:
  """The installed version of each of `VERSIONED_PACKAGES`, and the C maths
  library's fingerprint ('c_maths_library': `maths_library.fingerprint`)."""
  out = {}
  for package in VERSIONED_PACKAGES:
    try:
      out[package] = metadata.version(package)
    except metadata.PackageNotFoundError:
      out[package] = 'not installed'
  out['c_maths_library'] = maths_library.fingerprint()
  return out


def write_result_files(
  folder: str,
  name: str,
  data: dict[str, Any],
  rows: Sequence[dict[str, Any]],
  draw: Callable[[str], object] | None,
) -> None:
  """`<folder>/<name>.png` (by `draw`, if any), `.csv` (`rows`) and `.json`
  (`data`): one experiment's result files, each written atomically. Callers
  hold a stop off around them (`stops.deferred`), so that a folder never
  holds a new CSV beside an old JSON."""
  os.makedirs(folder, exist_ok=True)
  if draw is not None:
    draw(os.path.join(folder, f'{name}.png'))
  write_csv(os.path.join(folder, f'{name}.csv'), rows)
  write_json(os.path.join(folder, f'{name}.json'), data)
