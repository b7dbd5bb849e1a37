"""Where rollouts run: in this process, in a local process pool, or on Ray.

Every backend runs a list of `RolloutJob`s for one epoch and returns their
results in job order. A job's result depends only on the epoch's weights and
statistics, its direction and its terrain seed, never on which worker ran
it, so a run gives the same weights with 1 worker, 2 workers or Ray.

- `SerialBackend`: one environment in this process (tests, debugging).
- `ProcessPoolBackend`: long-lived local worker processes, one environment
  each; the default, using every core, with nothing to set up.
- `RayBackend`: Ray core actors, the epoch's weights sent once per epoch with
  `ray.put`; for users who outgrow one machine (`pip install ray`).
"""

import abc
import contextlib
import dataclasses
import multiprocessing
import os
from typing import Any, Iterator, Sequence

from dm_control import composer
import numpy as np

from rat_suite import rollout
from rat_suite.ars import normalizer
from rat_suite.ars import update

BACKENDS = ('serial', 'process', 'ray')


@dataclasses.dataclass(frozen=True)
class EnvConfig:
  """A picklable recipe for the environment each worker builds."""
  task: str
  controller: str
  controller_config: dict[str, Any]
  task_kwargs: dict[str, Any]

  def make(self) -> composer.Environment:
    import rat_suite  # pylint: disable=g-import-not-at-top
    return rat_suite.load(self.task, controller=self.controller,
                          controller_config=self.controller_config or None,
                          **self.task_kwargs)


@dataclasses.dataclass(frozen=True)
class EpochPayload:
  """What every rollout of an epoch shares: sent to each worker once."""
  theta: np.ndarray
  stats: normalizer.ObservationStats
  directions: np.ndarray
  noise: float
  max_steps: int | None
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


def run_job(engine: rollout.RolloutEngine, payload: EpochPayload,
            job: RolloutJob) -> rollout.RolloutResult:
  """Runs one job on an engine: the single code path of every backend."""
  if job.sign == 0:
    theta = payload.theta
  else:
    theta = update.perturbed_theta(payload.theta,
                                   payload.directions[job.direction_index],
                                   payload.noise, job.sign)
  return engine.run(theta, payload.stats, seed=job.seed,
                    max_steps=payload.max_steps,
                    collect_stats=job.collect_stats,
                    std_floor=payload.std_floor)


class Backend(abc.ABC):
  """Runs the rollouts of an epoch; a context manager that frees workers."""

  @abc.abstractmethod
  def run(self, payload: EpochPayload,
          jobs: Sequence[RolloutJob]) -> list[rollout.RolloutResult]:
    """Results of `jobs`, in the same order."""

  @property
  @abc.abstractmethod
  def num_workers(self) -> int:
    """How many rollouts run at once."""

  def close(self) -> None:
    """Frees the workers."""

  def __enter__(self) -> 'Backend':
    return self

  def __exit__(self, *exc_info) -> None:
    self.close()


class SerialBackend(Backend):
  """All rollouts in this process, one after another."""

  def __init__(self, env_config: EnvConfig) -> None:
    self._engine = rollout.RolloutEngine(env_config.make())

  @property
  def num_workers(self) -> int:
    return 1

  def run(self, payload, jobs):
    return [run_job(self._engine, payload, job) for job in jobs]


# Each pool worker process holds one engine, built once by the initializer.
_WORKER_ENGINE: rollout.RolloutEngine | None = None


def _init_pool_worker(env_config: EnvConfig) -> None:
  global _WORKER_ENGINE
  _WORKER_ENGINE = rollout.RolloutEngine(env_config.make())


def _run_in_pool_worker(payload_and_job) -> rollout.RolloutResult:
  payload, job = payload_and_job
  return run_job(_WORKER_ENGINE, payload, job)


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


def default_num_workers() -> int:
  """Every core this process may use."""
  try:
    return max(1, len(os.sched_getaffinity(0)))
  except AttributeError:
    return max(1, os.cpu_count() or 1)


class ProcessPoolBackend(Backend):
  """Long-lived local worker processes ('spawn': safe with MuJoCo and EGL)."""

  def __init__(self, env_config: EnvConfig, num_workers: int = 0) -> None:
    if num_workers < 0:
      raise ValueError(f'num_workers must be >= 0 (0: every core), got '
                       f'{num_workers!r}.')
    self._num_workers = num_workers or default_num_workers()
    context = multiprocessing.get_context('spawn')
    with _single_threaded_math():
      self._pool = context.Pool(self._num_workers,
                                initializer=_init_pool_worker,
                                initargs=(env_config,))

  @property
  def num_workers(self) -> int:
    return self._num_workers

  def run(self, payload, jobs):
    # chunksize 1: episodes that end early in a fall leave no core idle.
    return self._pool.map(_run_in_pool_worker,
                          [(payload, job) for job in jobs], chunksize=1)

  def close(self) -> None:
    self._pool.close()
    self._pool.join()


class RayBackend(Backend):
  """Ray core actors, one environment each; weights go out once per epoch."""

  def __init__(self, env_config: EnvConfig, num_workers: int = 0,
               address: str | None = None) -> None:
    try:
      import ray  # pylint: disable=g-import-not-at-top
    except ImportError as error:
      raise ImportError("The 'ray' backend needs Ray: pip install -e '.[ray]'"
                        ) from error
    if num_workers < 0:
      raise ValueError(f'num_workers must be >= 0 (0: every core), got '
                       f'{num_workers!r}.')
    self._ray = ray
    self._started_ray = False
    if not ray.is_initialized():
      with _single_threaded_math():
        if address:
          # A running cluster sets its own resources: Ray refuses num_cpus.
          ray.init(address=address, log_to_driver=False)
        else:
          ray.init(address='local',
                   num_cpus=num_workers or default_num_workers(),
                   include_dashboard=False, log_to_driver=False)
      self._started_ray = True
    self._num_workers = num_workers or max(
        1, int(ray.available_resources().get('CPU', 1)))
    actor_class = ray.remote(num_cpus=1)(_RayRolloutActor)
    self._actors = [actor_class.remote(env_config)
                    for _ in range(self._num_workers)]

  @property
  def num_workers(self) -> int:
    return self._num_workers

  def run(self, payload, jobs):
    payload_ref = self._ray.put(payload)
    pool = self._ray.util.ActorPool(self._actors)
    return list(pool.map(lambda actor, job: actor.run.remote(payload_ref, job),
                         list(jobs)))

  def close(self) -> None:
    for actor in self._actors:
      self._ray.kill(actor)
    self._actors = []
    if self._started_ray:
      self._ray.shutdown()
      self._started_ray = False


class _RayRolloutActor:
  """A Ray actor holding one engine (made remote in RayBackend)."""

  def __init__(self, env_config: EnvConfig) -> None:
    self._engine = rollout.RolloutEngine(env_config.make())

  def run(self, payload: EpochPayload, job: RolloutJob) -> rollout.RolloutResult:
    return run_job(self._engine, payload, job)


def make_backend(name: str, env_config: EnvConfig, num_workers: int = 0,
                 ray_address: str = '') -> Backend:
  """The backend `name` ('serial', 'process' or 'ray').

  `ray_address` ('' for a local instance) applies to 'ray' only.
  """
  if name == 'serial':
    return SerialBackend(env_config)
  if name == 'process':
    return ProcessPoolBackend(env_config, num_workers)
  if name == 'ray':
    return RayBackend(env_config, num_workers, address=ray_address or None)
  raise ValueError(f'Unknown backend {name!r}; allowed: {", ".join(BACKENDS)}.')
