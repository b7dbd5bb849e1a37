"""The Ray backend, the pool worker's own functions and the pool's
`terminate`, by value, in this process.

The Ray backend runs against a stand-in for the part of Ray's API it uses
(`_FakeRay`: actors are objects here, an object ref a thunk), which records
every call, so that what the backend asks of Ray (its `init` arguments, one
`put` an epoch, actors of one CPU that Ray never restarts, a dead actor
replaced and only its share re-run, actors killed and Ray shut down only if
the backend started it) is checked against hand-written expectations. The
real Ray runs in `test_trainer.py::test_ray_backend_runs_and_matches` and
`test_stops.py::test_sigterm_stops_training_on_ray_and_ends_ray`.

The pool worker's initializer and job function run here too, with the
kernel call they make (`prctl`) recorded; a subprocess checks the real one.
The pool's `terminate` runs on stand-in processes and a stand-in clock, so
that its grace period is checked to the second without waiting for it
(`test_ars_backends_values.py` ends a real stubborn worker).
"""

import concurrent.futures
import ctypes
import logging
import os
import signal
import subprocess
import sys

import pytest
import test_ars_backends_values as values  # Its payload, jobs and results.
import test_ars_rollouts_values as ledger

from rat_suite.ars import backends


class _ActorDiedError(Exception):
  """The stand-in's `ray.exceptions.RayActorError`."""


class _Handle:
  """An actor handle: the actor object itself, and the shares it ran."""

  def __init__(self, ray: '_FakeRay', number: int, actor) -> None:
    self.ray, self.number, self.actor = ray, number, actor
    self.shares: list[list[backends.RolloutJob]] = []
    self.killed = False
    self.run = self  # `handle.run.remote(...)`, as Ray spells a method call.

  def remote(self, payload_ref, share):
    kind, payload = payload_ref
    assert kind == 'ref', 'the payload goes out by reference (ray.put)'
    self.shares.append(list(share))

    def result():
      if self.ray.dies(self.number):
        raise _ActorDiedError(f'actor {self.number}')
      return self.actor.run(payload, share)

    return result


class _ActorClass:
  def __init__(self, ray: '_FakeRay', cls) -> None:
    self.ray, self.cls = ray, cls

  def remote(self, hooks):
    handle = _Handle(self.ray, len(self.ray.handles), self.cls(hooks))
    self.ray.handles.append(handle)
    return handle


class _FakeRay:
  """Ray's API as the backend uses it, recording each call."""

  class exceptions:  # noqa: N801 (Ray's module name)
    RayActorError = _ActorDiedError

  def __init__(self, initialized=False, cpus=3.0, dies=lambda number: False):
    self.calls: list[tuple] = []
    self.handles: list[_Handle] = []
    self.initialized = initialized
    self.cpus = cpus
    self.dies = dies

  def is_initialized(self):
    return self.initialized

  def init(self, **kwargs):
    self.calls.append(('init', kwargs, os.environ.get('OMP_NUM_THREADS')))
    self.initialized = True
    # As ray.init does: SIGTERM exits at once.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))

  def available_resources(self):
    return {'CPU': self.cpus}

  def remote(self, **options):
    self.calls.append(('remote', options))
    return lambda cls: _ActorClass(self, cls)

  def put(self, value):
    self.calls.append(('put',))
    return ('ref', value)

  def get(self, ref):
    return ref()

  def kill(self, handle):
    handle.killed = True
    self.calls.append(('kill', handle.number))

  def shutdown(self):
    self.calls.append(('shutdown',))
    self.initialized = False


@pytest.fixture
def fake_ray(monkeypatch):
  def install(**settings):
    ray = _FakeRay(**settings)
    monkeypatch.setitem(sys.modules, 'ray', ray)
    return ray

  # The stand-in's init sets a SIGTERM handler, as Ray's does.
  saved = signal.getsignal(signal.SIGTERM)
  yield install
  signal.signal(signal.SIGTERM, saved)


def _calls(ray, kind):
  return [call for call in ray.calls if call[0] == kind]


def test_ray_started_by_the_backend_runs_shares_and_is_shut_down(
  fake_ray, monkeypatch
):
  ray = fake_ray(cpus=3.0)
  monkeypatch.setattr(backends, 'default_num_workers', lambda: 5)
  monkeypatch.delenv('OMP_NUM_THREADS', raising=False)
  before = signal.getsignal(signal.SIGTERM)
  backend = backends.RayBackend(values.ledger.HOOKS)
  # A local Ray of every core (5 here); the init sees one BLAS thread.
  assert _calls(ray, 'init') == [
    (
      'init',
      {
        'address': 'local',
        'num_cpus': 5,
        'include_dashboard': False,
        'log_to_driver': False,
        'logging_level': logging.WARNING,  # Ray's INFO lines kept quiet.
      },
      '1',
    )
  ]
  assert 'OMP_NUM_THREADS' not in os.environ
  assert signal.getsignal(signal.SIGTERM) is before  # Not Ray's exit.
  # 0 workers: as many actors as Ray has CPUs, one CPU each, never restarted.
  assert backend.num_workers == 3
  assert _calls(ray, 'remote') == [
    ('remote', {'num_cpus': 1, 'max_restarts': 0})
  ]
  assert [h.number for h in backend.actors] == [0, 1, 2]
  backend.actors.clear()  # A copy: the backend keeps its own.
  assert len(backend.actors) == 3
  values._assert_by_hand(backend.run(values.PAYLOAD, values.JOBS))
  # Each actor ran its contiguous share once; the payload was put once.
  assert [h.shares for h in ray.handles] == [
    [share] for share in backends.split_jobs(values.JOBS, 3)
  ]
  assert len(_calls(ray, 'put')) == 1
  backend.run(values.PAYLOAD, values.JOBS[:2])
  assert len(_calls(ray, 'put')) == 2
  assert [len(h.shares) for h in ray.handles] == [2, 2, 1]  # 2 jobs, 2 shares.
  backend.close()
  assert ray.calls[-4:] == [
    ('kill', 0),
    ('kill', 1),
    ('kill', 2),
    ('shutdown',),
  ]
  assert backend.actors == []
  backend.close()  # Once shut down, Ray is not shut down again.
  assert len(_calls(ray, 'shutdown')) == 1


def test_a_running_ray_is_joined_and_left_running(fake_ray):
  ray = fake_ray(initialized=True, cpus=7.0)
  backend = backends.RayBackend(values.ledger.HOOKS, num_workers=2)
  assert _calls(ray, 'init') == []
  assert backend.num_workers == 2  # Asked for: not Ray's 7 CPUs.
  assert len(backend.actors) == 2
  values._assert_by_hand(backend.run(values.PAYLOAD, values.JOBS))
  backend.close()
  assert _calls(ray, 'kill') == [('kill', 0), ('kill', 1)]
  assert _calls(ray, 'shutdown') == []
  assert ray.initialized


def test_a_cluster_address_sets_no_cpus(fake_ray):
  ray = fake_ray(cpus=0.5)
  backend = backends.RayBackend(values.ledger.HOOKS, address='ray://head:10001')
  assert _calls(ray, 'init') == [
    (
      'init',
      {
        'address': 'ray://head:10001',
        'log_to_driver': False,
        'logging_level': logging.WARNING,
      },
      '1',
    )
  ]
  assert backend.num_workers == 1  # Half a CPU: still one actor.
  backend.close()
  assert _calls(ray, 'shutdown') == [('shutdown',)]


def test_ray_without_a_cpu_count_gets_one_actor(fake_ray):
  ray = fake_ray()
  ray.available_resources = dict  # No 'CPU' entry (none free right now).
  backend = backends.RayBackend(values.ledger.HOOKS)
  assert backend.num_workers == 1 and len(backend.actors) == 1


def test_a_ray_actor_that_dies_is_replaced_and_only_its_share_rerun(fake_ray):
  ray = fake_ray(cpus=3.0, dies=lambda number: number == 1)
  lines = []
  backend = backends.RayBackend(values.ledger.HOOKS, log=lines.append)
  values._assert_by_hand(backend.run(values.PAYLOAD, values.JOBS))
  assert lines == [
    'Ray rollout actor(s) [1] died; replacing them and re-running their '
    'rollouts (exact: every rollout is seeded).'
  ]
  shares = backends.split_jobs(values.JOBS, 3)
  # Actor 3 took the dead one's place and ran its share; the others ran once.
  assert [h.shares for h in ray.handles] == [
    [shares[0]],
    [shares[1]],
    [shares[2]],
    [shares[1]],
  ]
  assert [h.number for h in backend.actors] == [0, 3, 2]
  assert len(_calls(ray, 'put')) == 1  # The same payload ref for the re-run.
  backend.close()
  assert _calls(ray, 'kill') == [('kill', 0), ('kill', 3), ('kill', 2)]


@pytest.mark.parametrize('max_restarts, tries', [(2, 3), (0, 1)])
def test_a_ray_actor_that_keeps_dying_stops_the_run_naming_it(
  fake_ray, max_restarts, tries
):
  # Actors 0 and 2 live; slot 1 dies every time, whichever actor fills it.
  ray = fake_ray(cpus=3.0, dies=lambda number: number not in (0, 2))
  lines = []
  backend = backends.RayBackend(
    values.ledger.HOOKS, max_restarts=max_restarts, log=lines.append
  )
  with pytest.raises(backends.WorkerDiedError) as caught:
    backend.run(values.PAYLOAD, values.JOBS)
  assert str(caught.value) == (
    f'Ray rollout actor(s) [1] died {tries} times in one epoch; stopping. '
    'The last checkpoint is intact: rerun the same command to resume.'
  )
  assert len(lines) == tries - 1
  assert len(ray.handles) == 3 + tries - 1  # A replacement after each death.


def test_ray_missing_is_an_error_naming_the_extra(monkeypatch):
  monkeypatch.setitem(sys.modules, 'ray', None)  # `import ray` fails.
  with pytest.raises(ImportError) as caught:
    backends.RayBackend(values.ledger.HOOKS)
  assert str(caught.value) == (
    "The 'ray' backend needs Ray: pip install -e '.[ray]'"
  )


def _counted_hooks():
  """The ledger env's hooks, and the list of the environments they built."""
  made = []

  def make_env():
    made.append(ledger.LedgerBatch())
    return made[-1]

  hooks = ledger.rollouts.EnvironmentHooks(
    make_env=make_env,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  return hooks, made


def test_a_ray_actor_holds_one_environment_and_runs_jobs_on_it():
  hooks, made = _counted_hooks()
  actor = backends._RayActor(hooks)
  assert actor.pid() == os.getpid()
  values._assert_by_hand(actor.run(values.PAYLOAD, values.JOBS))
  values._assert_by_hand(actor.run(values.PAYLOAD, values.JOBS))
  assert len(made) == 1  # Built once, with the actor.


# ------------------------------------------------ the pool worker, here --
@pytest.fixture
def worker_state(monkeypatch):
  """The worker's globals, SIGINT handler and signal mask restored after."""
  monkeypatch.setattr(backends, '_WORKER_ENV', None)
  monkeypatch.setattr(backends, '_WORKER_HOOKS', None)
  handler = signal.getsignal(signal.SIGINT)
  mask = signal.pthread_sigmask(signal.SIG_BLOCK, [])
  yield
  signal.signal(signal.SIGINT, handler)
  signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def test_a_pool_worker_ignores_sigint_and_runs_jobs_on_its_one_env(
  worker_state, monkeypatch
):
  parents = []
  monkeypatch.setattr(backends, '_die_with_parent', parents.append)
  hooks, made = _counted_hooks()
  # As the pool starts it: SIGINT blocked (`_sigint_blocked`).
  signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
  backends._init_pool_worker(hooks)
  assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
  assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
  assert parents == []  # No parent named: no death signal asked for.
  assert backends._WORKER_HOOKS is hooks and backends._WORKER_ENV is made[0]
  pid, results = backends._run_in_pool_worker(values.PAYLOAD, values.JOBS)
  assert pid == os.getpid()
  values._assert_by_hand(results)
  backends._init_pool_worker(hooks, 4321)
  assert parents == [4321]
  assert len(made) == 2


class _Libc:
  def __init__(self, calls):
    self.calls = calls
    self.prctl = self

  def __call__(self, *args):
    self.calls.append(('prctl', list(self.argtypes), args))
    return 0


class _ExitCalledError(Exception):
  pass


def _record_exit(code):
  raise _ExitCalledError(code)


def test_die_with_parent_asks_linux_for_sigkill(monkeypatch):
  calls = []
  monkeypatch.setattr(sys, 'platform', 'linux')
  monkeypatch.setattr(
    backends.ctypes,
    'CDLL',
    lambda name, use_errno: (
      calls.append(('CDLL', name, use_errno)) or _Libc(calls)
    ),
  )
  monkeypatch.setattr(backends.os, '_exit', _record_exit)
  backends._die_with_parent(os.getppid())
  assert calls == [
    ('CDLL', None, True),
    ('prctl', [ctypes.c_int, ctypes.c_ulong], (1, signal.SIGKILL)),
  ]
  # The parent gone before the call: no signal would come, so it exits now.
  with pytest.raises(_ExitCalledError) as caught:
    backends._die_with_parent(os.getppid() + 1)
  assert caught.value.args == (1,)


@pytest.mark.parametrize('error', [OSError, AttributeError])
def test_die_with_parent_without_prctl_does_nothing(monkeypatch, error):
  def no_libc(name, use_errno):
    raise error('no libc')

  monkeypatch.setattr(sys, 'platform', 'linux')
  monkeypatch.setattr(backends.ctypes, 'CDLL', no_libc)
  monkeypatch.setattr(backends.os, '_exit', _record_exit)
  backends._die_with_parent(os.getppid() + 1)  # Neither asks nor exits.


def test_die_with_parent_is_linux_only(monkeypatch):
  monkeypatch.setattr(sys, 'platform', 'darwin')
  monkeypatch.setattr(backends.ctypes, 'CDLL', _record_exit)
  monkeypatch.setattr(backends.os, '_exit', _record_exit)
  backends._die_with_parent(os.getppid() + 1)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='Linux only')
def test_die_with_parent_sets_the_real_death_signal():
  # PR_GET_PDEATHSIG (2) reads back what the worker asked for.
  code = (
    'import ctypes, os\n'
    'from rat_suite.ars import backends\n'
    'backends._die_with_parent(os.getppid())\n'
    'value = ctypes.c_int()\n'
    'ctypes.CDLL(None).prctl(2, ctypes.byref(value))\n'
    'print(value.value)\n'
  )
  out = subprocess.run(
    [sys.executable, '-c', code], capture_output=True, text=True, check=True
  )
  assert out.stdout.strip() == str(int(signal.SIGKILL))


# ------------------------------------------- the pool's terminate, here --
class _Clock:
  def __init__(self):
    self.now = 100.0

  def __call__(self):
    return self.now


class _Process:
  """A worker that exits `exits_after` s after SIGTERM (None: never)."""

  def __init__(self, sentinel, exits_after, log):
    self.sentinel, self.exits_after, self.log = sentinel, exits_after, log

  def terminate(self):
    self.log.append(('terminate', self.sentinel))

  def kill(self):
    self.log.append(('kill', self.sentinel))


class _Executor:
  def __init__(self, processes, log):
    self._processes = processes
    self.log = log

  def shutdown(self, **kwargs):
    self.log.append(('shutdown', kwargs))


def _pool_on(executor):
  """A ProcessPoolBackend holding `executor`, built without starting one."""
  pool = backends.ProcessPoolBackend.__new__(backends.ProcessPoolBackend)
  pool._executor = executor
  return pool


def test_terminate_gives_sigterm_5_s_then_kills_what_is_left(monkeypatch):
  clock, log, waits = _Clock(), [], []
  start = clock.now
  # Worker 11 exits 4.5 s after SIGTERM; worker 12 never does.
  processes = {
    pid: _Process(sentinel, after, log)
    for pid, sentinel, after in ((1, 11, 4.5), (2, 12, None))
  }
  exits = {p.sentinel: p.exits_after for p in processes.values()}

  def wait(sentinels, timeout):
    # Returns the sentinels of workers that exit within `timeout`, at the
    # first exit; the clock moves on to it (or by the whole timeout).
    waits.append(timeout)
    due = sorted(
      (start + exits[s], s)
      for s in sentinels
      if exits[s] is not None and start + exits[s] <= clock.now + timeout
    )
    if not due:
      clock.now += timeout
      return []
    clock.now = due[0][0]
    return [s for at, s in due if at == due[0][0]]

  monkeypatch.setattr(backends.time, 'monotonic', clock)
  monkeypatch.setattr(backends.multiprocessing.connection, 'wait', wait)
  pool = _pool_on(_Executor(processes, log))
  pool.terminate()
  # The whole 5 s grace at first; after the first exit, what is left of it.
  assert waits == [5.0, pytest.approx(0.5)]
  assert clock.now == pytest.approx(start + 5.0)
  assert log == [
    ('terminate', 11),
    ('terminate', 12),
    ('kill', 12),  # Only the one still alive.
    ('shutdown', {'wait': True, 'cancel_futures': True}),
  ]


def test_terminate_waits_no_more_once_all_have_exited(monkeypatch):
  clock, log, waits = _Clock(), [], []
  processes = {1: _Process(11, 0.2, log)}

  def wait(sentinels, timeout):
    waits.append(timeout)
    clock.now += 0.2
    return list(sentinels)

  monkeypatch.setattr(backends.time, 'monotonic', clock)
  monkeypatch.setattr(backends.multiprocessing.connection, 'wait', wait)
  pool = _pool_on(_Executor(processes, log))
  pool.terminate()
  assert waits == [5.0]
  assert [entry[0] for entry in log] == ['terminate', 'shutdown']


# ------------------------- the pool's run and close on a stand-in executor --
class _Worker:
  def __init__(self, exitcode):
    self.exitcode = exitcode

  def join(self, timeout):
    assert timeout == 1.0


class _Future:
  def __init__(self, outcome):
    self.outcome = outcome

  def result(self):
    if isinstance(self.outcome, Exception):
      raise self.outcome
    return self.outcome


class _PoolExecutor:
  """Workers appear at the first submit, as in a real pool; a broken pool
  fails every share, a sound one runs it here on one environment."""

  def __init__(self, workers, broken, log):
    self._workers, self.broken, self.log = workers, broken, log
    self._processes = {}
    self.env = ledger.LedgerBatch()

  def submit(self, function, payload, share):
    assert function is backends._run_in_pool_worker
    self._processes = dict(self._workers)
    self.log.append(('submit', id(self), len(share)))
    if self.broken:
      return _Future(concurrent.futures.process.BrokenProcessPool('gone'))
    return _Future(
      (1, backends.run_jobs(self.env, ledger.HOOKS, payload, share))
    )

  def shutdown(self, **kwargs):
    self.log.append(('shutdown', id(self), kwargs))


def _stand_in_pool(executors, max_restarts=2):
  """A ProcessPoolBackend of 2 workers whose executors are `executors`."""
  lines = []
  pool = backends.ProcessPoolBackend(
    ledger.HOOKS, 2, max_restarts=max_restarts, log=lines.append
  )
  pool._executor.shutdown()  # The real one started no process yet.
  started = iter(executors)
  pool._executor = next(started)
  pool._start = lambda: next(started)
  return pool, lines


def test_a_broken_pool_is_shut_down_named_and_replaced_once():
  log = []
  broken = _PoolExecutor({101: _Worker(-9), 102: _Worker(0)}, True, log)
  sound = _PoolExecutor({103: _Worker(None), 104: _Worker(None)}, False, log)
  pool, lines = _stand_in_pool([broken, sound])
  values._assert_by_hand(pool.run(values.PAYLOAD, values.JOBS))
  # Only the worker that ended abnormally is named (102 exited cleanly).
  assert lines == [
    'Rollout worker(s) pid 101 (exit code -9) died; restarting the pool and '
    "re-running the epoch's rollouts (exact: every rollout is seeded)."
  ]
  assert log == [
    ('submit', id(broken), 2),
    ('submit', id(broken), 3),
    ('shutdown', id(broken), {'wait': True, 'cancel_futures': True}),
    ('submit', id(sound), 2),
    ('submit', id(sound), 3),
  ]
  assert pool._executor is sound
  pool.close()
  assert log[-1] == (
    'shutdown',
    id(sound),
    {'wait': True, 'cancel_futures': True},
  )


@pytest.mark.parametrize('max_restarts', [0, 1])
def test_a_pool_broken_every_time_stops_naming_its_dead(max_restarts):
  log = []
  executors = [
    _PoolExecutor({200 + k: _Worker(-11)}, True, log)
    for k in range(max_restarts + 1)
  ]
  pool, lines = _stand_in_pool(executors, max_restarts)
  with pytest.raises(backends.WorkerDiedError) as caught:
    pool.run(values.PAYLOAD, values.JOBS)
  last = 200 + max_restarts
  assert str(caught.value) == (
    f'Rollout worker(s) pid {last} (exit code -11) died {max_restarts + 1} '
    'times in one epoch (killed, out of memory, or crashed); stopping. The '
    'last checkpoint is intact: rerun the same command to resume.'
  )
  assert len(lines) == max_restarts
  assert [entry[0] for entry in log].count('shutdown') == max_restarts + 1


@pytest.mark.parametrize('workers', [1, 3])
def test_the_pool_starts_at_most_as_many_processes_as_workers(workers):
  # Not every core (the executor's own default): what was asked for.
  pool = backends.ProcessPoolBackend(ledger.HOOKS, workers)
  assert pool._executor._max_workers == workers
  pool.close()
