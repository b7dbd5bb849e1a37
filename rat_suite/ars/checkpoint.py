"""Atomic trainer checkpoints (.npz, no pickle).

A checkpoint is an uncompressed `np.savez` archive of float64 arrays plus
`metadata`, a 0-d unicode array holding a JSON object; it loads with
`allow_pickle=False`. It holds both the last and the best policy, so it is
also the file that evaluation, the viewer and users load a policy from.

  Arrays: theta, stats_count, stats_mean, stats_m2, best_theta,
    best_stats_count, best_stats_mean, best_stats_m2.
  Metadata: format, format_version, obs_size, action_size, controller_name,
    task_name, epoch, best_distance (null: no evaluation yet), best_epoch,
    wall_time_s, twin_fingerprint (what made the physics: `rat_suite.twin`;
    '' in files from before it), curriculum_level (the next epoch's level of
    a run with a curriculum; absent in files from before it: 0) and config
    (a JSON object).

Writes are atomic: the archive goes to a temporary file in the target's
directory, is flushed and fsynced, then `os.replace`d over the target, and
the directory is fsynced. A run killed at any moment leaves the previous file
or the new one, never half a file.
"""

import dataclasses
import json
import math
import os
import tempfile
from typing import Any

import numpy as np

from rat_suite.ars import normalizer

CHECKPOINT_FORMAT = 'rat_suite.ars.checkpoint'
FORMAT_VERSION = 1

PathLike = str | os.PathLike

POLICY_CHOICES = ('best', 'last')
"""Which of a checkpoint's two policies to use (`TrainerState.policy`)."""


class CheckpointError(ValueError):
  """A checkpoint that cannot be used; the message names it."""


def check_policy_choice(which: str) -> None:
  """ValueError unless `which` is one of `POLICY_CHOICES`."""
  if which not in POLICY_CHOICES:
    raise ValueError(f"which must be 'best' or 'last', got {which!r}.")


class CheckpointMismatchError(CheckpointError):
  """A valid file whose policy shape does not fit the task and controller."""


def _canonical_json_object(text: str, what: str) -> str:
  try:
    value = json.loads(text)
  except (TypeError, json.JSONDecodeError) as error:
    raise ValueError(f'{what} must be a JSON object string: {error}.') from None
  if not isinstance(value, dict):
    raise ValueError(
      f'{what} must encode a JSON object, got a {type(value).__name__}.'
    )
  # Canonical strict JSON, so that save -> load returns the identical string.
  return json.dumps(value, separators=(',', ':'), allow_nan=False)


def _frozen_matrix(values, name: str) -> np.ndarray:
  matrix = np.array(values, dtype=np.float64, copy=True)
  if matrix.ndim != 2:
    raise ValueError(
      f'{name} must be 2-D (obs_size, action_size), got shape {matrix.shape}.'
    )
  if not np.all(np.isfinite(matrix)):
    raise ValueError(f'{name} must be finite.')
  matrix.setflags(write=False)
  return matrix


def _check_stats(stats, name: str, obs_size: int) -> None:
  if not isinstance(stats, normalizer.ObservationStats):
    raise ValueError(
      f'{name} must be an ObservationStats, got {type(stats).__name__}.'
    )
  if stats.size != obs_size:
    raise ValueError(
      f'{name} have {stats.size} components, theta expects obs_size {obs_size}.'
    )


@dataclasses.dataclass(frozen=True, eq=False)
class TrainerState:
  """Everything needed to resume training bit-for-bit after `epoch` epochs.

  No random-generator state is stored, because none is needed: all
  randomness (directions, terrain) is derived from (run_seed, epoch,
  direction index) by `rat_suite.common.seeding`, and the run seed is part of
  the config. Save after an epoch's update and statistics merge.

  Attributes:
    epoch: Number of completed epochs, which is the index of the next one.
    theta: Current weights, shape (obs_size, action_size).
    stats: Running observation statistics that epoch `epoch` normalises with.
    best_theta: Weights with the best evaluation distance so far (theta
      itself before any evaluation).
    best_stats: The statistics that go with best_theta.
    best_distance: Best evaluation distance in metres; -inf before any.
    best_epoch: Index of the epoch that produced best_theta; -1 before any.
    config_json: The run's configuration, a JSON object string; stored in
      canonical form (compact separators, key order kept).
    controller_name: Name of the action interface, for messages.
    task_name: Name of the training task, for messages.
    wall_time_s: Training wall time used so far, for resumed runs.
    twin_fingerprint: The environment's fingerprint (`EnvironmentHooks`):
      what made the physics this state was trained on; '' when unknown.
    curriculum_level: The level epoch `epoch` trains at (`curriculum`); 0
      for a run without a curriculum.
  """

  epoch: int
  theta: np.ndarray
  stats: normalizer.ObservationStats
  best_theta: np.ndarray
  best_stats: normalizer.ObservationStats
  best_distance: float
  best_epoch: int
  config_json: str
  controller_name: str = ''
  task_name: str = ''
  wall_time_s: float = 0.0
  twin_fingerprint: str = ''
  curriculum_level: int = 0

  def __post_init__(self):
    if (
      isinstance(self.epoch, bool)
      or int(self.epoch) != self.epoch
      or self.epoch < 0
    ):
      raise ValueError(
        f'epoch must be a non-negative integer, got {self.epoch!r}.'
      )
    theta = _frozen_matrix(self.theta, 'theta')
    best_theta = _frozen_matrix(self.best_theta, 'best_theta')
    if best_theta.shape != theta.shape:
      raise ValueError(
        f'best_theta has shape {best_theta.shape}, theta {theta.shape}.'
      )
    _check_stats(self.stats, 'stats', theta.shape[0])
    _check_stats(self.best_stats, 'best_stats', theta.shape[0])
    best_distance = float(self.best_distance)
    if math.isnan(best_distance) or best_distance == math.inf:
      raise ValueError(
        f'best_distance must be finite or -inf, got {self.best_distance!r}.'
      )
    if (
      isinstance(self.best_epoch, bool)
      or int(self.best_epoch) != self.best_epoch
      or self.best_epoch < -1
    ):
      raise ValueError(
        f'best_epoch must be an integer >= -1, got {self.best_epoch!r}.'
      )
    if (
      isinstance(self.curriculum_level, bool)
      or int(self.curriculum_level) != self.curriculum_level
      or self.curriculum_level < 0
    ):
      raise ValueError(
        'curriculum_level must be a non-negative integer, got '
        f'{self.curriculum_level!r}.'
      )
    object.__setattr__(self, 'curriculum_level', int(self.curriculum_level))
    wall_time_s = float(self.wall_time_s)
    if not (math.isfinite(wall_time_s) and wall_time_s >= 0):
      raise ValueError(
        f'wall_time_s must be finite and >= 0, got {self.wall_time_s!r}.'
      )
    config_json = _canonical_json_object(self.config_json, 'config_json')
    object.__setattr__(self, 'epoch', int(self.epoch))
    object.__setattr__(self, 'theta', theta)
    object.__setattr__(self, 'best_theta', best_theta)
    object.__setattr__(self, 'best_distance', best_distance)
    object.__setattr__(self, 'best_epoch', int(self.best_epoch))
    object.__setattr__(self, 'wall_time_s', wall_time_s)
    object.__setattr__(self, 'config_json', config_json)
    object.__setattr__(self, 'controller_name', str(self.controller_name))
    object.__setattr__(self, 'task_name', str(self.task_name))
    object.__setattr__(self, 'twin_fingerprint', str(self.twin_fingerprint))

  @property
  def obs_size(self) -> int:
    return int(self.theta.shape[0])

  @property
  def action_size(self) -> int:
    return int(self.theta.shape[1])

  @property
  def config(self) -> dict[str, Any]:
    """config_json parsed; a fresh dict at each call."""
    return json.loads(self.config_json)

  def uses_best(self, which: str) -> bool:
    """Whether `which` ('best' or 'last') picks the best policy: 'best'
    stays the last one until an evaluation has chosen a best."""
    check_policy_choice(which)
    return which == 'best' and self.best_epoch >= 0

  def policy(
    self, which: str = 'best'
  ) -> tuple[np.ndarray, normalizer.ObservationStats]:
    """(theta, stats) of the policy `which` picks (`uses_best`)."""
    if self.uses_best(which):
      return self.best_theta, self.best_stats
    return self.theta, self.stats


# Writing.


def _fsync_directory(directory: str) -> None:
  # Makes the rename itself durable. Not possible on every platform or file
  # system (Windows, some network mounts); the rename is atomic regardless.
  try:
    fd = os.open(directory, os.O_RDONLY)
  except OSError:
    return
  try:
    os.fsync(fd)
  except OSError:
    pass
  finally:
    os.close(fd)


def _atomic_savez(path: PathLike, arrays: dict[str, np.ndarray]) -> None:
  target = os.path.abspath(os.fspath(path))
  directory = os.path.dirname(target)
  fd, temp_path = tempfile.mkstemp(
    prefix=f'.{os.path.basename(target)}.', suffix='.tmp', dir=directory
  )
  try:
    with os.fdopen(fd, 'wb') as handle:
      # mkstemp makes the file owner-only; give checkpoints the usual mode.
      os.chmod(temp_path, 0o644)
      # A file object, not a name: np.savez would append '.npz' to a name.
      # numpy's stubs let a key 'allow_pickle' take that flag; the keys are
      # the checkpoint's field names.
      np.savez(handle, **arrays)  # type: ignore[arg-type]
      handle.flush()
      os.fsync(handle.fileno())
    os.replace(temp_path, target)
  except BaseException:
    # Also on KeyboardInterrupt: never leave the temporary file behind.
    try:
      os.unlink(temp_path)
    except FileNotFoundError:
      pass
    raise
  _fsync_directory(directory)


def _stats_arrays(
  prefix: str, stats: normalizer.ObservationStats
) -> dict[str, np.ndarray]:
  return {
    f'{prefix}count': np.array(stats.count, dtype=np.float64),
    f'{prefix}mean': stats.mean,
    f'{prefix}m2': stats.m2,
  }


def _metadata_array(metadata: dict[str, Any]) -> np.ndarray:
  return np.array(json.dumps(metadata, allow_nan=False))


def save_checkpoint(path: PathLike, state: TrainerState) -> None:
  """Writes `state` to `path` atomically (see the module doc)."""
  best_distance = state.best_distance
  metadata = {
    'format': CHECKPOINT_FORMAT,
    'format_version': FORMAT_VERSION,
    'epoch': state.epoch,
    'obs_size': state.obs_size,
    'action_size': state.action_size,
    # JSON has no -inf; null means "no evaluation yet".
    'best_distance': best_distance if math.isfinite(best_distance) else None,
    'best_epoch': state.best_epoch,
    'controller_name': state.controller_name,
    'task_name': state.task_name,
    'wall_time_s': state.wall_time_s,
    'twin_fingerprint': state.twin_fingerprint,
    'curriculum_level': state.curriculum_level,
    'config': json.loads(state.config_json),
  }
  _atomic_savez(
    path,
    {
      'theta': state.theta,
      **_stats_arrays('stats_', state.stats),
      'best_theta': state.best_theta,
      **_stats_arrays('best_stats_', state.best_stats),
      'metadata': _metadata_array(metadata),
    },
  )


# Reading.


def _read_archive(path: PathLike) -> tuple[str, dict[str, np.ndarray]]:
  """Every array of the archive, read eagerly; a decoding failure raises."""
  shown = os.fspath(path)
  if not os.path.isfile(shown):
    raise FileNotFoundError(2, f'No checkpoint at {shown!r}', shown)
  try:
    loaded = np.load(shown, allow_pickle=False)
    if not isinstance(loaded, np.lib.npyio.NpzFile):
      raise CheckpointError(
        f'{shown!r} is corrupt or not a checkpoint: it is not an .npz archive.'
      )
    with loaded as archive:
      arrays = {name: archive[name] for name in archive.files}
  except CheckpointError:
    raise
  except Exception as error:  # pylint: disable=broad-except
    # np.load fails on random or truncated bytes in many ways: BadZipFile,
    # zlib and CRC errors, EOFError, ValueError("pickled data"), OSError...
    raise CheckpointError(
      f'{shown!r} is corrupt or truncated: it cannot be read as an .npz '
      f'archive ({type(error).__name__}: {error}).'
    ) from error
  # NpzFile returns the raw bytes of a member that is not an .npy array.
  not_arrays = sorted(
    name for name, value in arrays.items() if not isinstance(value, np.ndarray)
  )
  if not_arrays:
    raise CheckpointError(
      f'{shown!r} is corrupt: entries that are not arrays: '
      f'{", ".join(not_arrays)}.'
    )
  return shown, arrays


def _metadata(
  shown: str, arrays: dict[str, np.ndarray], expected_format: str
) -> dict[str, Any]:
  raw = arrays.get('metadata')
  if raw is None:
    raise CheckpointError(
      f"{shown!r} is corrupt or not a checkpoint: no 'metadata' entry."
    )
  if raw.shape != () or raw.dtype.kind != 'U':
    raise CheckpointError(
      f"{shown!r} is corrupt: 'metadata' is not a JSON string."
    )
  try:
    metadata = json.loads(str(raw))
  except json.JSONDecodeError as error:
    raise CheckpointError(
      f'{shown!r} is corrupt: its metadata is not valid JSON ({error}).'
    ) from None
  if not isinstance(metadata, dict):
    raise CheckpointError(
      f'{shown!r} is corrupt: its metadata is not a JSON object.'
    )
  found_format = metadata.get('format')
  if found_format != expected_format:
    raise CheckpointError(
      f'{shown!r} has format {found_format!r}, expected {expected_format!r}.'
    )
  version = metadata.get('format_version')
  if version != FORMAT_VERSION:
    raise CheckpointError(
      f'{shown!r} has format version {version!r}; this code reads version '
      f'{FORMAT_VERSION} only.'
    )
  return metadata


def _require(
  shown: str, mapping: dict[str, Any], names: tuple[str, ...], what: str
) -> None:
  missing = [name for name in names if name not in mapping]
  if missing:
    raise CheckpointError(
      f'{shown!r} is corrupt or incomplete: missing '
      f'{what} {", ".join(missing)}.'
    )


def _theta(
  shown: str, arrays: dict[str, np.ndarray], name: str, metadata: dict[str, Any]
) -> np.ndarray:
  theta = arrays[name]
  expected = (metadata['obs_size'], metadata['action_size'])
  if theta.dtype.kind != 'f' or theta.shape != expected:
    raise CheckpointError(
      f'{shown!r} is corrupt: {name!r} has shape {theta.shape} and dtype '
      f'{theta.dtype}, its metadata says a float array of shape {expected}.'
    )
  if not np.all(np.isfinite(theta)):
    raise CheckpointError(f'{shown!r} is corrupt: {name!r} holds NaN or inf.')
  return theta


def _stats(
  shown: str, arrays: dict[str, np.ndarray], prefix: str
) -> normalizer.ObservationStats:
  try:
    return normalizer.ObservationStats(
      float(arrays[f'{prefix}count']),
      arrays[f'{prefix}mean'],
      arrays[f'{prefix}m2'],
    )
  except (TypeError, ValueError) as error:
    raise CheckpointError(
      f'{shown!r} is corrupt: bad {prefix}* statistics ({error})'
    ) from None


def _check_expected_shape(
  shown: str,
  metadata: dict[str, Any],
  expected_obs_size: int | None,
  expected_action_size: int | None,
) -> None:
  obs_size, action_size = metadata['obs_size'], metadata['action_size']
  if (expected_obs_size is None or expected_obs_size == obs_size) and (
    expected_action_size is None or expected_action_size == action_size
  ):
    return
  want_obs = 'any' if expected_obs_size is None else expected_obs_size
  want_action = 'any' if expected_action_size is None else expected_action_size
  raise CheckpointMismatchError(
    f'{shown!r} holds a policy for task {metadata["task_name"]!r} with '
    f'controller {metadata["controller_name"]!r}: theta of shape '
    f'({obs_size}, {action_size}) (obs {obs_size}, action {action_size}), '
    f'but the current task and controller expect theta of shape '
    f'({want_obs}, {want_action}) (obs {want_obs}, action {want_action}). '
    f'Use the observables and controller the policy was trained with.'
  )


_COMMON_FIELDS = ('obs_size', 'action_size', 'controller_name', 'task_name')


def load_checkpoint(
  path: PathLike,
  expected_obs_size: int | None = None,
  expected_action_size: int | None = None,
) -> TrainerState:
  """Reads a checkpoint written by `save_checkpoint`.

  Args:
    path: The checkpoint file.
    expected_obs_size: If given, the obs size the current task produces.
    expected_action_size: If given, the action size the controller takes.

  Returns:
    The saved TrainerState, bit-identical to the one saved.

  Raises:
    FileNotFoundError: if there is no file at `path`.
    CheckpointMismatchError: for a valid checkpoint whose theta does not fit
      the expected sizes; the message names both shapes.
    CheckpointError: for a corrupt or truncated file, another kind of file,
      another format version or missing fields; the message names the path.
  """
  shown, arrays = _read_archive(path)
  metadata = _metadata(shown, arrays, CHECKPOINT_FORMAT)
  _require(
    shown,
    metadata,
    _COMMON_FIELDS
    + ('epoch', 'best_distance', 'best_epoch', 'wall_time_s', 'config'),
    'metadata fields',
  )
  _require(
    shown,
    arrays,
    (
      'theta',
      'stats_count',
      'stats_mean',
      'stats_m2',
      'best_theta',
      'best_stats_count',
      'best_stats_mean',
      'best_stats_m2',
    ),
    'arrays',
  )
  theta = _theta(shown, arrays, 'theta', metadata)
  best_theta = _theta(shown, arrays, 'best_theta', metadata)
  _check_expected_shape(
    shown, metadata, expected_obs_size, expected_action_size
  )
  stats = _stats(shown, arrays, 'stats_')
  best_stats = _stats(shown, arrays, 'best_stats_')
  best_distance = metadata['best_distance']
  try:
    return TrainerState(
      epoch=metadata['epoch'],
      theta=theta,
      stats=stats,
      best_theta=best_theta,
      best_stats=best_stats,
      best_distance=-math.inf if best_distance is None else best_distance,
      best_epoch=metadata['best_epoch'],
      config_json=json.dumps(metadata['config']),
      controller_name=metadata['controller_name'],
      task_name=metadata['task_name'],
      wall_time_s=metadata['wall_time_s'],
      twin_fingerprint=metadata.get('twin_fingerprint', ''),
      curriculum_level=metadata.get('curriculum_level', 0),
    )
  except (TypeError, ValueError) as error:
    raise CheckpointError(
      f'{shown!r} is corrupt: an invalid field ({error})'
    ) from None
