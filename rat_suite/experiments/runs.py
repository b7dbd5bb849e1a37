"""Training runs, one folder each: skipped when finished, resumed when not.

A run is (method, training task, seed) and lives in
`<root>/runs/<method>/<task>/seed_<seed>/`, where `<root>` is the workdir's
folder for the protocol (`<workdir>/<protocol>`), so runs of two protocols
never mix. Experiments that need the same run share it: Table IV's runs of
our method on the fixed scenes are Fig. 5's.

Several runners may share one workdir (e.g. two experiments started side by
side on a machine's cores): a runner trains a run only while it holds the
run's lock, a kernel lock (`flock`) on the file `training.lock`, which also
names its process id for the messages. A run locked by another process is
left to it and waited for after the others. The kernel drops a lock when
its process ends, however it ends (SIGKILL included), so a killed runner's
run is free at once and resumes from its checkpoint: no stale lock, and no
process that later gets the dead runner's pid can keep it. Runners in
several containers on one kernel share locks too; runners on two machines
(a network file system) must not share a workdir. A runner that stops
(SIGTERM, Ctrl-C, a full disk: `rat_suite.common.stops`) releases its lock
on the way out, and notes on the exception the run it was training.
"""

from collections.abc import Callable
from collections.abc import Iterable
from collections.abc import Sequence
import dataclasses
import fcntl
import os
import time

from rat_suite.common import run_files
from rat_suite.common import stops
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import protocol as protocol_lib


@dataclasses.dataclass(frozen=True, order=True)
class RunSpec:
  """One training run."""

  method: str
  task: str
  seed: int

  @property
  def name(self) -> str:
    return f'{self.method}/{self.task}/seed_{self.seed}'


@dataclasses.dataclass(frozen=True)
class RunStatus:
  """Where one run stands, read from its folder.

  Attributes:
    spec: The run.
    epochs_done: Epochs its checkpoint holds (0: not started).
    num_epochs: The protocol's epochs.
    trained_by: Another live process that holds its lock, or None (this
      process's own lock counts as none: `lock_holder`).
  """

  spec: RunSpec
  epochs_done: int
  num_epochs: int
  trained_by: int | None = None

  @property
  def finished(self) -> bool:
    """All epochs done and let go by any other runner: a lock still held
    means that runner may not have written its last files yet. The one
    rule of "finished" (runner, progress file, report)."""
    return self.epochs_done >= self.num_epochs and self.trained_by is None

  @property
  def started(self) -> bool:
    """Whether it has epochs done or a runner training it (0 epochs yet)."""
    return bool(self.epochs_done) or self.trained_by is not None

  def describe(self) -> str:
    """E.g. 'ours/random/seed_1 (173/500 epochs, in training)'."""
    if self.finished:
      return f'{self.spec.name} ({self.epochs_done} epochs)'
    if not self.epochs_done:
      where = 'not started'
    else:
      where = f'{self.epochs_done}/{self.num_epochs} epochs'
    if self.trained_by is not None:
      where += ', in training'
    return f'{self.spec.name} ({where})'


def run_dir(root: str, spec: RunSpec) -> str:
  return os.path.join(root, 'runs', spec.method, spec.task, f'seed_{spec.seed}')


def specs_for(
  method_names: Iterable[str], tasks: Iterable[str], seeds: Iterable[int]
) -> list[RunSpec]:
  """Every (method, task, seed) of trained methods, in a stable order."""
  tasks, seeds = list(tasks), list(seeds)
  return [
    RunSpec(m, t, s)
    for m in method_names
    if methods_lib.get(m).trained
    for t in tasks
    for s in seeds
  ]


def status(
  root: str, spec: RunSpec, protocol: protocol_lib.Protocol
) -> RunStatus:
  done = methods_lib.trainer_of(spec.method).epochs_done(
    spec, protocol, run_dir(root, spec)
  )
  return RunStatus(
    spec, done, protocol.num_epochs, lock_holder(run_dir(root, spec))
  )


LOCK_NAME = 'training.lock'

# The locks this process holds: lock file path -> its open descriptor (the
# kernel lock lives as long as the descriptor).
_HELD: dict[str, int] = {}

# How long a claim retries a lock it finds taken: another process's
# `lock_holder` holds it shared for microseconds; a runner holds it for a
# whole run.
_CLAIM_TRIES, _CLAIM_RETRY_S = 5, 0.01


def _lock_path(directory: str) -> str:
  return os.path.realpath(os.path.join(directory, LOCK_NAME))


def lock_holder(directory: str) -> int | None:
  """The process (not this one) that holds the run's lock, or None; 0 while
  it has taken the lock and not yet written its id."""
  path = _lock_path(directory)
  if path in _HELD:
    return None
  try:
    descriptor = os.open(path, os.O_RDONLY)
  except OSError:
    return None  # No lock file: nobody holds it.
  try:
    try:
      fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
      text = os.read(descriptor, 32).decode(errors='replace').strip()
      return int(text) if text.isdigit() else 0
    return None  # Free (closing the descriptor drops the shared lock).
  finally:
    os.close(descriptor)


def claim(directory: str) -> bool:
  """Takes the run's lock; False when another process holds it.

  The lock is the kernel's on the file's inode, so after taking it the file
  must still be the one at the path: a runner that releases a lock removes
  its file first, and a lock taken on that removed file is no lock.
  """
  path = _lock_path(directory)
  if path in _HELD:
    return True
  with run_files.writing(directory):
    os.makedirs(directory, exist_ok=True)
  tries = 0
  while True:
    try:
      descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
      raise run_files.WriteError(path, error) from error
    try:
      fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      os.close(descriptor)
      tries += 1
      if tries >= _CLAIM_TRIES:
        return False
      time.sleep(_CLAIM_RETRY_S)
      continue
    try:
      same = os.path.samestat(os.fstat(descriptor), os.stat(path))
    except FileNotFoundError:
      same = False
    if not same:  # Released and removed meanwhile: take the new file's.
      os.close(descriptor)
      continue
    _HELD[path] = descriptor
    try:
      with run_files.writing(path):
        os.ftruncate(descriptor, 0)
        os.write(descriptor, str(os.getpid()).encode())
    except BaseException:
      release(directory)
      raise
    return True


def release(directory: str) -> None:
  """Drops this process's lock of the run, if it holds it: the file goes
  first, then the lock (see `claim`); another process's lock stays."""
  path = _lock_path(directory)
  descriptor = _HELD.pop(path, None)
  if descriptor is None:
    return
  try:
    os.remove(path)
  except FileNotFoundError:
    pass
  finally:
    os.close(descriptor)


def ensure_runs(
  root: str,
  specs: Sequence[RunSpec],
  protocol: protocol_lib.Protocol,
  execution: methods_lib.Execution,
  log: Callable[[str], None] = print,
  poll_seconds: float = 30.0,
  after_each: Callable[[RunStatus], object] | None = None,
  wait_for_others: bool = True,
) -> list[RunStatus]:
  """Trains every run of `specs` that is not finished; their final status.

  A finished run (its checkpoint holds `protocol.num_epochs` epochs of this
  very config) is skipped without building an environment; an unfinished one
  resumes from its checkpoint; a folder holding another config's run is an
  error, not overwritten. A run that another live runner is training (see
  the module doc) is left to it; once the others are done, this waits for
  it, checking every `poll_seconds`, and trains it itself if that runner
  dies first. With `wait_for_others` False it returns instead, the runs
  that live runners hold left out of the list. `after_each`, if given, gets
  each run's status as this runner finishes (or skips) it, while its lock
  is still held.
  """
  unique = sorted(set(specs), key=specs.index)
  done: dict[RunSpec, RunStatus] = {}
  waiting_logged = set()
  while len(done) < len(unique):
    progressed = False
    for k, spec in enumerate(unique):
      if spec in done:
        continue
      prefix = f'[{k + 1}/{len(unique)} {spec.name}]'
      directory = run_dir(root, spec)
      claimed = False
      holder = None
      try:
        with stops.noted(f'at run {prefix}'):
          # A stop waits for the claim: the lock is then ours to release.
          with stops.deferred():
            holder = lock_holder(directory)
            claimed = holder is None and claim(directory)
          if claimed:
            done[spec] = _ensure_one(
              root, spec, protocol, execution, log, prefix
            )
            progressed = True
            if after_each is not None:
              after_each(done[spec])
      finally:
        if claimed:
          release(directory)
      if not claimed and spec not in waiting_logged:
        who = f'process {holder}' if holder else 'another process'
        log(f'{prefix} being trained by {who}: left to it.')
        waiting_logged.add(spec)
    if len(done) < len(unique) and not progressed:
      if not wait_for_others:
        break
      time.sleep(poll_seconds)
  return [done[spec] for spec in unique if spec in done]


def _ensure_one(
  root: str,
  spec: RunSpec,
  protocol: protocol_lib.Protocol,
  execution: methods_lib.Execution,
  log: Callable[[str], None],
  prefix: str,
) -> RunStatus:
  """Trains or resumes one run, or skips it when finished."""
  current = status(root, spec, protocol)
  if current.finished:
    log(f'{prefix} finished ({current.epochs_done} epochs): skipped.')
    return current
  left = protocol.num_epochs - current.epochs_done
  trainer = methods_lib.trainer_of(spec.method)
  estimate = trainer.seconds_left(spec.task, protocol, left)
  what = (
    f'resuming after epoch {current.epochs_done}'
    if current.epochs_done
    else 'training'
  )
  log(
    f'{prefix} {what}: {left} epochs, about '
    f'{protocol_lib.format_seconds(estimate)}.'
  )
  started = time.perf_counter()
  trainer.train(
    spec,
    protocol,
    execution,
    run_dir(root, spec),
    log=lambda line: log(f'{prefix} {line}'),
  )
  log(
    f'{prefix} done in '
    f'{protocol_lib.format_seconds(time.perf_counter() - started)}.'
  )
  return status(root, spec, protocol)
