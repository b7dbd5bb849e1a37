"""Where rollouts run: in this process, in local worker processes, or on Ray.

Every backend runs the `RolloutJob`s of one epoch and returns their results
in job order. A job's result depends only on the epoch's weights and
statistics, its direction and its seed, never on the worker, the batch it
ran in or the batch size, so a run gives the same weights with 1 worker, 2
workers or Ray, and any batch size.

Each worker holds one batched environment (`EnvironmentHooks.make_env`) and
runs its contiguous share of the epoch's jobs through it, a batch at a time.

- `SerialBackend`: one environment in this process (tests, debugging).
- `ProcessPoolBackend`: local worker processes ('spawn'), the default.
- `RayBackend`: Ray core actors, weights sent once per epoch (`ray.put`).

A worker that dies (killed by the OOM killer, a segfault) never hangs the
run: the pool or actor is replaced and the lost share re-run, which seeding
makes exact; after `max_restarts` deaths in one epoch the run stops with an
error naming the worker.

A run that stops (an error, or SIGTERM / SIGINT, `rat_suite.common.stops`)
ends its workers at once (`Backend.terminate`, which a `with` block calls on
an exception): none goes on computing rollouts for nobody. Pool workers
ignore SIGINT, so that Ctrl-C, which a terminal sends to every process of
the job, reaches the trainer alone and leaves the stop to it; on Linux a
worker is also killed when its parent dies, even by SIGKILL.
"""

import abc
from collections.abc import Callable
from collections.abc import Iterator
from collections.abc import Sequence
import concurrent.futures
import contextlib
import ctypes
import dataclasses
import itertools
import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, cast

import numpy as np

from rat_suite.ars import normalizer
from rat_suite.ars import rollouts
from rat_suite.ars import update

if TYPE_CHECKING:
  from ray import actor as ray_actor

BACKENDS = ('serial', 'process', 'ray')
DEFAULT_MAX_RESTARTS = 2


class WorkerDiedError(RuntimeError):
  """A rollout worker died, and replacing it did not help."""


@dataclasses.dataclass(frozen=True)
class EpochPayload:
  """What every rollout of an epoch shares: sent to each worker once."""

  theta: np.ndarray
  stats: normalizer.ObservationStats
  directions: np.ndarray
  noise: float
  std_floor: float = normalizer.DEFAULT_STD_FLOOR


@dataclasses.dataclass(frozen=True)
class RolloutJob:
  """One rollout: theta + sign * noise * directions[direction_index].

  sign 0 runs theta itself (the epoch's evaluation rollout).
  """

  direction_index: int
  sign: int
  seed: int
  collect_stats: bool = True
  level: float | None = None
  """The curriculum level's environment value (`curriculum`); None: the
  environment as it is (no curriculum, or a validation rollout)."""


def job_theta(payload: EpochPayload, job: RolloutJob) -> np.ndarray:
  if job.sign == 0:
    return np.asarray(payload.theta)
  return update.perturbed_theta(
    payload.theta,
    payload.directions[job.direction_index],
    payload.noise,
    job.sign,
  )


def run_jobs(
  env,
  hooks: rollouts.EnvironmentHooks,
  payload: EpochPayload,
  jobs: Sequence[RolloutJob],
) -> list[rollouts.RolloutResult]:
  """Runs jobs on one environment: the single code path of every backend."""
  if not jobs:
    return []
  thetas = np.stack([job_theta(payload, job) for job in jobs])
  return rollouts.run_rollouts(
    env,
    hooks,
    thetas,
    payload.stats,
    payload.std_floor,
    [job.seed for job in jobs],
    [job.collect_stats for job in jobs],
    [job.level for job in jobs],
  )


def split_jobs(
  jobs: Sequence[RolloutJob], parts: int
) -> list[list[RolloutJob]]:
  """Contiguous shares of `jobs`, as equal as can be, none empty."""
  parts = max(1, min(parts, len(jobs)))
  bounds = np.linspace(0, len(jobs), parts + 1).round().astype(int)
  return [list(jobs[a:b]) for a, b in itertools.pairwise(bounds)]


class Backend(abc.ABC):
  """Runs the rollouts of an epoch; a context manager that frees workers."""

  @abc.abstractmethod
  def run(
    self, payload: EpochPayload, jobs: Sequence[RolloutJob]
  ) -> list[rollouts.RolloutResult]:
    """Results of `jobs`, in the same order."""

  @property
  @abc.abstractmethod
  def num_workers(self) -> int:
    """How many batches run at once."""

  def close(self) -> None:  # noqa: B027 (a backend without workers keeps it)
    """Frees the workers."""

  def terminate(self) -> None:
    """Ends the workers now, whatever they are running (a stop, an error)."""
    self.close()

  def __enter__(self) -> 'Backend':
    return self

  def __exit__(self, exc_type, *exc_info) -> None:
    if exc_type is None:
      self.close()
    else:
      self.terminate()


class SerialBackend(Backend):
  """All rollouts in this process, one batch after another."""

  def __init__(self, hooks: rollouts.EnvironmentHooks) -> None:
    self._hooks = hooks
    self._env = hooks.make_env()

  @property
  def num_workers(self) -> int:
    return 1

  def run(self, payload, jobs):
    return run_jobs(self._env, self._hooks, payload, jobs)


# Each pool worker process holds one environment, built by the initializer.
_WORKER_ENV = None
_WORKER_HOOKS: rollouts.EnvironmentHooks | None = None


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _die_with_parent(parent_pid: int) -> None:
  """Has Linux SIGKILL this process when its parent dies (PR_SET_PDEATHSIG).

  The safety net for a parent killed by SIGKILL, which cleans nothing up.
  "Parent" is the thread that started the worker: `ProcessPoolBackend`
  starts its workers from the thread that calls `run`, the trainer's.
  """
  if not sys.platform.startswith('linux'):
    return
  try:
    prctl = ctypes.CDLL(None, use_errno=True).prctl
  except (OSError, AttributeError):
    return
  prctl.argtypes = [ctypes.c_int, ctypes.c_ulong]
  prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
  if os.getppid() != parent_pid:  # It died before the call: no signal comes.
    os._exit(1)


def _init_pool_worker(
  hooks: rollouts.EnvironmentHooks, parent_pid: int | None = None
) -> None:
  # One environment per worker process, built once (the pool's initializer).
  global _WORKER_ENV, _WORKER_HOOKS  # noqa: PLW0603
  # Ctrl-C is the trainer's to handle (the module doc); SIGINT was blocked
  # from the start (`_sigint_blocked`), and ignoring it discards one pending.
  signal.signal(signal.SIGINT, signal.SIG_IGN)
  signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
  if parent_pid is not None:
    _die_with_parent(parent_pid)
  _WORKER_HOOKS = hooks
  _WORKER_ENV = hooks.make_env()


def _run_in_pool_worker(payload: EpochPayload, jobs: Sequence[RolloutJob]):
  assert _WORKER_HOOKS is not None  # Set by the pool's initializer.
  return os.getpid(), run_jobs(_WORKER_ENV, _WORKER_HOOKS, payload, jobs)


@contextlib.contextmanager
def _single_threaded_math() -> Iterator[None]:
  """Workers inherit these: one BLAS thread each, or cores get oversubscribed."""
  names = ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS')
  saved = {name: os.environ.get(name) for name in names}
  os.environ.update({name: '1' for name in names})
  try:
    yield
  finally:
    for name, value in saved.items():
      if value is None:
        os.environ.pop(name, None)
      else:
        os.environ[name] = value


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
  """SIGINT blocked in this thread; the processes it starts inherit that.

  So a worker ignores Ctrl-C from its first instruction (multiprocessing
  starts its resource tracker the same way). A SIGINT that arrives meanwhile
  waits, and is delivered when the block ends.
  """
  if threading.current_thread() is not threading.main_thread():
    yield
    return
  previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
  try:
    yield
  finally:
    signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def _signal_handlers_kept() -> Iterator[None]:
  """The SIGTERM and SIGINT handlers as they were before the block.

  `ray.init` makes SIGTERM exit at once (sys.exit), which would skip the
  trainer's stop (`rat_suite.common.stops`): what a stop does is not Ray's to
  decide.
  """
  if threading.current_thread() is not threading.main_thread():
    yield
    return
  saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
  try:
    yield
  finally:
    for s, handler in saved.items():
      if handler is not None:
        signal.signal(s, handler)


def default_num_workers() -> int:
  """Every core this process may use."""
  try:
    return max(1, len(os.sched_getaffinity(0)))
  except AttributeError:
    return max(1, os.cpu_count() or 1)


def _check_workers(num_workers: int) -> int:
  if (
    isinstance(num_workers, bool)
    or not isinstance(num_workers, int)
    or (num_workers < 0)
  ):
    raise ValueError(
      f'num_workers must be an integer >= 0 (0: every core), '
      f'got {num_workers!r}.'
    )
  return num_workers or default_num_workers()


def _dead_workers(processes) -> str:
  """'pid N (exit code -9)' for each process that ended abnormally.

  Call it only after the broken executor's shutdown(wait=True): its manager
  thread reaps the workers, and a second waitpid racing it gets ECHILD and
  reads no exit code (CI lost the killed worker's name that way).
  """
  dead = []
  for pid, process in processes.items():
    process.join(timeout=1.0)
    if process.exitcode is not None and process.exitcode != 0:
      dead.append(f'pid {pid} (exit code {process.exitcode})')
  return ', '.join(dead) or 'unknown'


class ProcessPoolBackend(Backend):
  """Local worker processes ('spawn': safe with MuJoCo and EGL)."""

  def __init__(
    self,
    hooks: rollouts.EnvironmentHooks,
    num_workers: int = 0,
    max_restarts: int = DEFAULT_MAX_RESTARTS,
    log: Callable[[str], None] = print,
  ) -> None:
    self._hooks = hooks
    self._num_workers = _check_workers(num_workers)
    self._max_restarts = int(max_restarts)
    self._log = log
    self._executor = self._start()

  def _start(self) -> concurrent.futures.ProcessPoolExecutor:
    # Starts no process: the executor starts its workers at a submit.
    return concurrent.futures.ProcessPoolExecutor(
      self._num_workers,
      mp_context=multiprocessing.get_context('spawn'),
      initializer=_init_pool_worker,
      initargs=(self._hooks, os.getpid()),
    )

  @property
  def num_workers(self) -> int:
    return self._num_workers

  def worker_pids(self) -> list[int]:
    """Process ids of the live workers (they start with the first epoch)."""
    processes = getattr(self._executor, '_processes', None) or {}
    return sorted(processes)

  def run(self, payload, jobs):
    shares = split_jobs(jobs, self._num_workers)
    for attempt in range(self._max_restarts + 1):
      # The executor forgets its processes once broken: keep them to name
      # the dead one, from before the submit (a worker may die, and be
      # dropped, at once) and after it (the first submit starts them).
      processes = dict(getattr(self._executor, '_processes', None) or {})
      try:
        # A submit starts a worker while the pool has fewer than it needs:
        # the worker inherits the blocked SIGINT and one BLAS thread.
        with _sigint_blocked(), _single_threaded_math():
          futures = [
            self._executor.submit(_run_in_pool_worker, payload, share)
            for share in shares
          ]
        processes.update(getattr(self._executor, '_processes', None) or {})
        results = []
        for future in futures:
          results.extend(future.result()[1])
        return results
      except concurrent.futures.process.BrokenProcessPool:
        # The manager thread has terminated the other workers; waiting for
        # it to join them all is quick and leaves their exit codes set.
        self._executor.shutdown(wait=True, cancel_futures=True)
        dead = _dead_workers(processes)
        if attempt == self._max_restarts:
          raise WorkerDiedError(
            f'Rollout worker(s) {dead} died {attempt + 1} times in one '
            'epoch (killed, out of memory, or crashed); stopping. The last '
            'checkpoint is intact: rerun the same command to resume.'
          ) from None
        self._log(
          f'Rollout worker(s) {dead} died; restarting the pool and '
          "re-running the epoch's rollouts (exact: every rollout is "
          'seeded).'
        )
        self._executor = self._start()
    raise AssertionError('unreachable')

  def close(self) -> None:
    self._executor.shutdown(wait=True, cancel_futures=True)

  def terminate(self) -> None:
    """SIGTERM to every worker, SIGKILL to any still alive 5 s later."""
    processes = list(
      (getattr(self._executor, '_processes', None) or {}).values()
    )
    for process in processes:
      process.terminate()
    # Waits on the sentinels, which reap nothing: the pool's manager thread
    # reaps its workers (see `_dead_workers`).
    alive = {process.sentinel: process for process in processes}
    deadline = time.monotonic() + 5.0
    while alive and (left := deadline - time.monotonic()) > 0:
      for sentinel in multiprocessing.connection.wait(list(alive), left):
        alive.pop(cast(int, sentinel))
    for process in alive.values():
      process.kill()
    # The pool sees its workers gone and fails what is left: quick now.
    self._executor.shutdown(wait=True, cancel_futures=True)


class RayBackend(Backend):
  """Ray core actors, one environment each; weights go out once per epoch."""

  def __init__(
    self,
    hooks: rollouts.EnvironmentHooks,
    num_workers: int = 0,
    address: str | None = None,
    max_restarts: int = DEFAULT_MAX_RESTARTS,
    log: Callable[[str], None] = print,
  ) -> None:
    try:
      import ray  # pylint: disable=g-import-not-at-top
    except ImportError as error:
      raise ImportError(
        "The 'ray' backend needs Ray: pip install -e '.[ray]'"
      ) from error
    self._ray = ray
    self._hooks = hooks
    self._max_restarts = int(max_restarts)
    self._log = log
    self._started_ray = False
    requested = _check_workers(num_workers)
    if not ray.is_initialized():
      with _single_threaded_math(), _signal_handlers_kept():
        if address:
          # A running cluster sets its own resources: Ray refuses num_cpus.
          ray.init(
            address=address,
            log_to_driver=False,
            logging_level=logging.WARNING,  # Not its own INFO lines.
          )
        else:
          ray.init(
            address='local',
            num_cpus=requested,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
          )
      self._started_ray = True
    self._num_workers = num_workers or max(
      1, int(ray.available_resources().get('CPU', 1))
    )
    self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RayActor)
    self._actors = [
      self._actor_class.remote(hooks) for _ in range(self._num_workers)
    ]

  @property
  def num_workers(self) -> int:
    return self._num_workers

  @property
  def actors(self) -> list:
    return list(self._actors)

  def run(self, payload, jobs):
    ray = self._ray
    payload_ref = ray.put(payload)
    shares = split_jobs(jobs, self._num_workers)
    results: list = [None] * len(shares)
    pending = list(range(len(shares)))
    for attempt in range(self._max_restarts + 1):
      refs = {
        k: self._actors[k].run.remote(payload_ref, shares[k]) for k in pending
      }
      failed = []
      for k, ref in refs.items():
        try:
          results[k] = ray.get(ref)
        except ray.exceptions.RayActorError:
          failed.append(k)
      if not failed:
        return [r for share in results for r in share]
      if attempt == self._max_restarts:
        raise WorkerDiedError(
          f'Ray rollout actor(s) {failed} died {attempt + 1} times in one '
          'epoch; stopping. The last checkpoint is intact: rerun the same '
          'command to resume.'
        )
      self._log(
        f'Ray rollout actor(s) {failed} died; replacing them and '
        're-running their rollouts (exact: every rollout is seeded).'
      )
      for k in failed:
        self._actors[k] = self._actor_class.remote(self._hooks)
      pending = failed
    raise AssertionError('unreachable')

  def close(self) -> None:
    for actor in self._actors:
      # Ray types what `.remote()` makes as a handle or the class: a handle.
      self._ray.kill(cast('ray_actor.ActorHandle[_RayActor]', actor))
    self._actors = []
    if self._started_ray:
      self._ray.shutdown()
      self._started_ray = False


class _RayActor:
  """A Ray actor holding one environment (made remote in RayBackend)."""

  def __init__(self, hooks: rollouts.EnvironmentHooks) -> None:
    self._hooks = hooks
    self._env = hooks.make_env()

  def pid(self) -> int:
    return os.getpid()

  def run(self, payload: EpochPayload, jobs: Sequence[RolloutJob]):
    return run_jobs(self._env, self._hooks, payload, jobs)


def make_backend(
  name: str,
  hooks: rollouts.EnvironmentHooks,
  num_workers: int = 0,
  ray_address: str = '',
  log: Callable[[str], None] = print,
) -> Backend:
  """The backend `name` ('serial', 'process' or 'ray').

  `ray_address` ('' for a local instance) applies to 'ray' only.
  """
  if name == 'serial':
    return SerialBackend(hooks)
  if name == 'process':
    return ProcessPoolBackend(hooks, num_workers, log=log)
  if name == 'ray':
    return RayBackend(hooks, num_workers, address=ray_address or None, log=log)
  raise ValueError(f'Unknown backend {name!r}; allowed: {", ".join(BACKENDS)}.')
