"""The run locks of `runs` (several runners on one workdir): one holder at
a time, whatever the timing; free the moment the holder's process ends."""

import multiprocessing
import os
import signal

import pytest
import test_reproduce

from rat_suite.experiments import runs

_FORK = multiprocessing.get_context('fork')
_NEEDS_FORK = pytest.mark.skipif(
  'fork' not in multiprocessing.get_all_start_methods(), reason='needs fork'
)


def _run_together(target, count: int, *args) -> list:
  """Runs `target(barrier, results, *args)` in `count` forked processes
  that start together (a barrier); what each put on `results`."""
  barrier, results = _FORK.Barrier(count), _FORK.Queue()
  processes = [
    _FORK.Process(target=target, args=(barrier, results, *args))
    for _ in range(count)
  ]
  for process in processes:
    process.start()
  got = [results.get(timeout=60) for _ in processes]
  for process in processes:
    process.join(10)
    assert process.exitcode == 0
  return got


def test_a_claim_is_exclusive_and_released(tmp_path):
  directory = str(tmp_path / 'run')
  assert runs.lock_holder(directory) is None  # No folder, no lock.
  assert runs.claim(directory)
  assert runs.claim(directory)  # Already ours.
  path = os.path.join(directory, runs.LOCK_NAME)
  with open(path) as f:
    assert f.read() == str(os.getpid())  # Named for the messages.
  assert runs.lock_holder(directory) is None  # Ours is not another's.
  runs.release(directory)
  assert not os.path.exists(path)
  runs.release(directory)  # Nothing held: nothing to do.


def test_another_process_s_lock_is_left_and_freed_when_it_is_killed(tmp_path):
  directory = str(tmp_path / 'run')
  other = test_reproduce.lock_holding_process(directory)
  try:
    assert runs.lock_holder(directory) == other.pid
    assert not runs.claim(directory)
    runs.release(directory)  # Not ours: stays.
    assert runs.lock_holder(directory) == other.pid
  finally:
    other.send_signal(signal.SIGKILL)
    other.wait()
  # The kernel dropped the lock with the process: its file is left behind,
  # but no lock, and the run is free at once.
  assert os.path.exists(os.path.join(directory, runs.LOCK_NAME))
  assert runs.lock_holder(directory) is None
  assert runs.claim(directory)
  runs.release(directory)


def test_a_lock_file_naming_a_live_process_holds_nothing(tmp_path):
  """A pid in the file is a name, not the lock: a live process that got a
  dead runner's pid (or a lock file of another kind) keeps no run."""
  directory = tmp_path / 'run'
  directory.mkdir()
  (directory / runs.LOCK_NAME).write_text(str(os.getppid()))
  assert runs.lock_holder(str(directory)) is None
  assert runs.claim(str(directory))
  runs.release(str(directory))


def _contend(barrier, results, directory, rounds):
  """Claims and releases `rounds` times, marking its hold with a file that
  only one holder may create; puts (claims, overlaps) on `results`."""
  marker = os.path.join(directory, 'holder')
  claims = overlaps = 0
  barrier.wait()
  for _ in range(rounds):
    if not runs.claim(directory):
      continue
    claims += 1
    try:
      os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
      overlaps += 1
    else:
      os.remove(marker)
    runs.release(directory)
  results.put((claims, overlaps))


@_NEEDS_FORK
def test_runners_racing_for_one_run_never_hold_it_together(tmp_path):
  """Claims and releases from 4 processes at once: never two holders."""
  directory = str(tmp_path / 'run')
  os.makedirs(directory)
  outcomes = _run_together(_contend, 4, directory, 300)
  assert sum(overlaps for _, overlaps in outcomes) == 0
  assert sum(claims for claims, _ in outcomes) > 0


def _claim_as_a_runner_does(barrier, results, directory):
  barrier.wait()
  results.put(runs.lock_holder(directory) is None and runs.claim(directory))
  barrier.wait()  # Held until every claim is in.


@_NEEDS_FORK
def test_two_runners_restarted_together_on_a_killed_runner_s_run(tmp_path):
  """Both runners were killed, both restart at once and reach the run the
  first was training: its lock file names a dead process. One takes it.
  (The old lock, a file whose pid said who held it, let both in on 27 of
  200 such trials.)"""
  dead = _FORK.Process(target=lambda: None)
  dead.start()
  dead.join()
  both = 0
  for trial in range(60):
    directory = tmp_path / f'run_{trial}'
    directory.mkdir()
    (directory / runs.LOCK_NAME).write_text(str(dead.pid))
    got = _run_together(_claim_as_a_runner_does, 2, str(directory))
    both += all(got)
    assert any(got), trial  # Not both left out either.
  assert both == 0


@_NEEDS_FORK
def test_of_runners_starting_together_on_a_free_run_one_takes_it(tmp_path):
  got = _run_together(_claim_as_a_runner_does, 6, str(tmp_path / 'run'))
  assert got.count(True) == 1
