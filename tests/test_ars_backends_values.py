"""The backends by value: shares of an epoch's jobs, the worker settings,
results in job order from a real pool, a worker that dies once replaced
(the epoch exact), one that keeps dying named, and workers ended on a stop.
The environment is a tiny dm_env; no rat is built.
"""

import os
import signal
import time

import numpy as np
import pytest
import test_ars_rollouts_values as ledger  # The rollout tests' ledger env.

from rat_suite.ars import backends
from rat_suite.ars import normalizer
from rat_suite.ars import rollouts

DIRECTIONS = np.stack([ledger._theta(1.0, 0.0), ledger._theta(0.0, 1.0)])
PAYLOAD = backends.EpochPayload(
  theta=ledger._theta(0.1, -0.2),
  stats=normalizer.empty_stats(2),
  directions=DIRECTIONS,
  noise=0.5,
)
JOBS = [
  backends.RolloutJob(0, 1, 3),
  backends.RolloutJob(0, -1, 3),
  backends.RolloutJob(1, 1, 6),
  backends.RolloutJob(1, -1, 6),
  backends.RolloutJob(-1, 0, 9, collect_stats=False),
]
# theta + sign * 0.5 * direction, as (w, u) of `ledger._theta`.
WEIGHTS = [(0.6, -0.2), (-0.4, -0.2), (0.1, 0.3), (0.1, -0.7), (0.1, -0.2)]


def _assert_by_hand(results):
  assert len(results) == len(JOBS)
  for r, job, (w, u) in zip(results, JOBS, WEIGHTS):
    total, length, falls, _ = ledger._expected(job.seed, w, u)
    assert r.total_reward == pytest.approx(total, rel=1e-13)
    assert (r.steps, r.terminated) == (length, falls)
    assert (r.observation_stats is None) == (not job.collect_stats)


@pytest.mark.parametrize(
  'count, parts, sizes',
  [
    (5, 2, [2, 3]),  # 2.5 rounds to 2.
    (6, 4, [2, 1, 1, 2]),  # 1.5, 3, 4.5 round (to even) to 2, 3, 4.
    (7, 3, [2, 3, 2]),
    (3, 5, [1, 1, 1]),  # Never an empty share.
    (4, 0, [4]),
    (4, 1, [4]),
    (1, 3, [1]),
  ],
)
def test_split_jobs_contiguous_shares(count, parts, sizes):
  jobs = [backends.RolloutJob(i, 1, i) for i in range(count)]
  shares = backends.split_jobs(jobs, parts)
  assert [len(s) for s in shares] == sizes
  assert [job for share in shares for job in share] == jobs
  assert all(isinstance(s, list) for s in shares)


def test_job_theta():
  np.testing.assert_array_equal(
    backends.job_theta(PAYLOAD, JOBS[0]), ledger._theta(0.6, -0.2)
  )
  np.testing.assert_array_equal(
    backends.job_theta(PAYLOAD, JOBS[3]), ledger._theta(0.1, -0.7)
  )
  np.testing.assert_array_equal(
    backends.job_theta(PAYLOAD, JOBS[4]), PAYLOAD.theta
  )


def test_num_workers_is_checked_and_zero_means_every_core():
  cores = len(os.sched_getaffinity(0))
  assert backends.default_num_workers() == cores
  assert backends._check_workers(0) == cores
  assert backends._check_workers(3) == 3
  for bad in (-1, True, 1.0, '2'):
    with pytest.raises(ValueError) as caught:
      backends._check_workers(bad)
    assert str(caught.value) == (
      f'num_workers must be an integer >= 0 (0: every core), got {bad!r}.'
    )


def test_make_backend_by_name():
  serial = backends.make_backend('serial', ledger.HOOKS)
  assert isinstance(serial, backends.SerialBackend)
  assert serial.num_workers == 1
  _assert_by_hand(serial.run(PAYLOAD, JOBS))
  # The same environment runs the next epoch's jobs.
  _assert_by_hand(serial.run(PAYLOAD, JOBS))
  with pytest.raises(ValueError) as caught:
    backends.make_backend('threads', ledger.HOOKS)
  assert str(caught.value) == (
    "Unknown backend 'threads'; allowed: serial, process, ray."
  )


def test_the_worker_environment_variables_are_restored(monkeypatch):
  monkeypatch.setenv('OMP_NUM_THREADS', '7')
  monkeypatch.delenv('MKL_NUM_THREADS', raising=False)
  with backends._single_threaded_math():
    assert os.environ['OMP_NUM_THREADS'] == '1'
    assert os.environ['OPENBLAS_NUM_THREADS'] == '1'
    assert os.environ['MKL_NUM_THREADS'] == '1'
  assert os.environ['OMP_NUM_THREADS'] == '7'
  assert 'MKL_NUM_THREADS' not in os.environ


def test_sigint_is_blocked_inside_and_restored_after():
  before = signal.pthread_sigmask(signal.SIG_BLOCK, [])
  with backends._sigint_blocked():
    assert signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])
  assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == before


def test_signal_handlers_are_kept():
  def mine(signum, frame):
    del signum, frame

  previous = signal.signal(signal.SIGTERM, mine)
  try:
    with backends._signal_handlers_kept():
      signal.signal(signal.SIGTERM, signal.SIG_DFL)
    assert signal.getsignal(signal.SIGTERM) is mine
  finally:
    signal.signal(signal.SIGTERM, previous)


class _Exited:
  def __init__(self, exitcode):
    self.exitcode = exitcode
    self.joined = None

  def join(self, timeout=None):
    self.joined = timeout


def test_dead_workers_are_named_with_their_exit_codes():
  processes = {
    11: _Exited(0),
    12: _Exited(-9),
    13: _Exited(None),
    14: _Exited(1),
  }
  assert backends._dead_workers(processes) == (
    'pid 12 (exit code -9), pid 14 (exit code 1)'
  )
  assert [p.joined for p in processes.values()] == [1.0] * 4
  assert backends._dead_workers({11: _Exited(0)}) == 'unknown'


# Workers of a real pool, on the ledger env.


class _DieOnce(ledger.LedgerBatch):
  """A ledger env that kills its worker in its first episode, while the
  marker file the test names does not exist yet."""

  def reset(self, env_ids, seeds):
    marker = os.environ['RAT_SUITE_TEST_DIE_ONCE']
    if not os.path.exists(marker):
      with open(marker, 'w'):
        pass
      os.kill(os.getpid(), signal.SIGKILL)
    return super().reset(env_ids, seeds)


def _always_die_batch():
  os.kill(os.getpid(), signal.SIGKILL)


def _worker_settings(env, env_id):
  """The worker's own settings, as a metric: 1000 if one BLAS thread, 100
  if SIGINT is ignored, 10 if SIGINT is not blocked."""
  del env, env_id
  return (
    1000.0 * (os.environ.get('OMP_NUM_THREADS') == '1')
    + 100.0 * (signal.getsignal(signal.SIGINT) is signal.SIG_IGN)
    + 10.0 * (signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, []))
  )


def _two_batch():
  return ledger.LedgerBatch(2)


def test_a_pool_gives_the_serial_results_in_job_order():
  hooks = rollouts.EnvironmentHooks(
    make_env=_two_batch,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
    episode_metric=_worker_settings,
  )
  lines = []
  with backends.ProcessPoolBackend(hooks, 2, log=lines.append) as pool:
    assert pool.num_workers == 2
    assert pool.worker_pids() == []  # They start with the first epoch.
    first = pool.run(PAYLOAD, JOBS)
    pids = pool.worker_pids()
    assert len(pids) == 2 and os.getpid() not in pids
    second = pool.run(PAYLOAD, JOBS[::-1])
    assert pool.worker_pids() == pids  # The same workers, the next epoch.
  _assert_by_hand(first)
  assert [r.total_reward for r in second] == [
    r.total_reward for r in first[::-1]
  ]
  assert {r.metric for r in first} == {1110.0}
  assert lines == []


def test_a_worker_that_dies_is_replaced_and_the_epoch_exact(
  tmp_path, monkeypatch
):
  monkeypatch.setenv('RAT_SUITE_TEST_DIE_ONCE', str(tmp_path / 'died'))
  hooks = rollouts.EnvironmentHooks(
    make_env=_DieOnce,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  lines = []
  with backends.ProcessPoolBackend(hooks, 2, log=lines.append) as pool:
    results = pool.run(PAYLOAD, JOBS)
  for r, job, (w, u) in zip(results, JOBS, WEIGHTS):
    assert r.total_reward == pytest.approx(
      ledger._expected(job.seed, w, u)[0], rel=1e-13
    )
  assert len(lines) == 1
  assert lines[0].startswith('Rollout worker(s) pid ')
  assert '(exit code -9' in lines[0]
  assert lines[0].endswith(
    "died; restarting the pool and re-running the epoch's rollouts "
    '(exact: every rollout is seeded).'
  )


def test_a_worker_that_keeps_dying_stops_the_run_naming_it():
  hooks = rollouts.EnvironmentHooks(
    make_env=_always_die_batch,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  lines = []
  pool = backends.ProcessPoolBackend(hooks, 1, max_restarts=1, log=lines.append)
  with pytest.raises(backends.WorkerDiedError) as caught:
    pool.run(PAYLOAD, JOBS)
  pool.close()
  message = str(caught.value)
  assert message.startswith('Rollout worker(s) pid ')
  assert message.endswith(
    'died 2 times in one epoch (killed, out of memory, or crashed); '
    'stopping. The last checkpoint is intact: rerun the same command to '
    'resume.'
  )
  assert len(lines) == 1 and 'exit code -9' in lines[0]


def test_terminate_ends_the_workers_at_once():
  hooks = rollouts.EnvironmentHooks(
    make_env=_two_batch,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  pool = backends.ProcessPoolBackend(hooks, 2)
  pool.run(PAYLOAD, JOBS)
  processes = list(pool._executor._processes.values())
  assert len(processes) == 2
  pool.terminate()
  for process in processes:
    process.join(timeout=5)
    assert process.exitcode == -signal.SIGTERM


def test_every_core_when_the_affinity_is_unknown(monkeypatch):
  monkeypatch.setattr(backends.os, 'sched_getaffinity', lambda pid: {3})
  assert backends.default_num_workers() == 1
  monkeypatch.delattr(backends.os, 'sched_getaffinity')
  monkeypatch.setattr(backends.os, 'cpu_count', lambda: 3)
  assert backends.default_num_workers() == 3
  monkeypatch.setattr(backends.os, 'cpu_count', lambda: None)
  assert backends.default_num_workers() == 1


class _Recorder:
  def __init__(self, hooks, num_workers=0, address=None, log=print):
    self.args = (hooks, num_workers, address, log)


def test_make_backend_hands_on_its_settings(monkeypatch):
  # Five cores, so that 2 workers asked for are not every core by chance.
  monkeypatch.setattr(backends, 'default_num_workers', lambda: 5)
  lines = []
  pool = backends.make_backend('process', ledger.HOOKS, 2, log=lines.append)
  assert isinstance(pool, backends.ProcessPoolBackend)
  assert pool.num_workers == 2 and pool.worker_pids() == []
  assert pool._hooks is ledger.HOOKS and pool._log == lines.append
  pool.close()
  every_core = backends.make_backend('process', ledger.HOOKS)
  assert every_core.num_workers == 5
  every_core.close()
  monkeypatch.setattr(backends, 'RayBackend', _Recorder)
  ray = backends.make_backend('ray', ledger.HOOKS, 3, '', log=lines.append)
  assert ray.args == (ledger.HOOKS, 3, None, lines.append)
  ray = backends.make_backend('ray', ledger.HOOKS, 0, 'ray://head:10001')
  assert ray.args == (ledger.HOOKS, 0, 'ray://head:10001', print)
  assert backends.make_backend('ray', ledger.HOOKS).args[1:3] == (0, None)


class _Stubborn(ledger.LedgerBatch):
  """A ledger env whose worker ignores SIGTERM (a worker stuck in C code)."""

  def __init__(self):
    super().__init__(2)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def test_terminate_kills_a_worker_that_ignores_sigterm_after_5_s():
  hooks = rollouts.EnvironmentHooks(
    make_env=_Stubborn,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  pool = backends.ProcessPoolBackend(hooks, 1)
  pool.run(PAYLOAD, JOBS)
  [process] = pool._executor._processes.values()
  started = time.monotonic()
  pool.terminate()
  elapsed = time.monotonic() - started
  process.join(timeout=5)
  assert process.exitcode == -signal.SIGKILL
  assert elapsed >= 4.5  # SIGTERM first, SIGKILL only after the grace.


class _Tracked(backends.Backend):
  def __init__(self):
    self.calls = []

  @property
  def num_workers(self):
    return 1

  def run(self, payload, jobs):
    return []

  def close(self):
    self.calls.append('close')


class _TrackedEnd(_Tracked):
  def terminate(self):
    self.calls.append('terminate')


def test_a_with_block_closes_on_success_and_ends_on_an_error():
  with _TrackedEnd() as backend:
    pass
  assert backend.calls == ['close']
  with pytest.raises(KeyError):
    with _TrackedEnd() as backend:
      raise KeyError('x')
  assert backend.calls == ['terminate']
  # The default terminate is close: a backend without workers keeps it.
  plain = _Tracked()
  plain.terminate()
  assert plain.calls == ['close']


def test_close_waits_for_the_workers_to_exit_cleanly():
  hooks = rollouts.EnvironmentHooks(
    make_env=_two_batch,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
  )
  with backends.ProcessPoolBackend(hooks, 2) as pool:
    pool.run(PAYLOAD, JOBS)
    processes = list(pool._executor._processes.values())
  assert [p.exitcode for p in processes] == [0, 0]  # Joined, not killed.


_SET_IN_THE_PARENT: list = []


def _inherited(env, env_id):
  """1 if this worker inherited the parent's module state (a fork)."""
  del env, env_id
  return float(len(_SET_IN_THE_PARENT))


def test_workers_are_spawned_not_forked_and_default_to_every_core():
  every_core = backends.ProcessPoolBackend(ledger.HOOKS)
  assert every_core.num_workers == backends.default_num_workers()
  every_core.close()
  hooks = rollouts.EnvironmentHooks(
    make_env=_two_batch,
    flatten=ledger._flatten,
    reset_with_seeds=ledger._reset,
    episode_metric=_inherited,
  )
  _SET_IN_THE_PARENT.append(1)
  try:
    with backends.ProcessPoolBackend(hooks, 1) as pool:
      results = pool.run(PAYLOAD, JOBS)
  finally:
    _SET_IN_THE_PARENT.clear()
  assert {r.metric for r in results} == {0.0}
