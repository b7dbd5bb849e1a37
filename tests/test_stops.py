"""Clean stops and clear file-system errors (docs/stops.md).

Real signals on real processes: a training script in a subprocess with a
pool of 2 rollout workers, stopped by SIGTERM (sent to the trainer alone,
as `kill` does) or SIGINT (sent to its whole process group, as a terminal's
Ctrl-C is), must end every process it started, keep its last checkpoint,
print one line with the command that resumes, exit with 128 + the signal,
and resume when that command is run. File-system errors: a write that fails
(a patched write raising ENOSPC, a real full tmpfs, a read-only one, a work
directory under a regular file) stops with one line naming the file and the
cause, and leaves no temporary file.
"""

import contextlib
import csv
import errno
import glob
import os
import pathlib
import re
import shlex
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from test_trainer import tiny_config  # The trainer tests' tiny run.

from rat_suite import training
from rat_suite.ars import checkpoint
from rat_suite.ars import trainer
from rat_suite.common import run_files
from rat_suite.common import stops
from rat_suite.experiments import measure

ROOT = pathlib.Path(__file__).resolve().parent.parent

# A run long enough never to finish during a test, with epochs short enough
# (2 x 2 + 1 rollouts of 300 steps on 2 workers) to checkpoint within
# seconds.
_ARS_ARGS = (
  '--config=configs/quick.py',
  '--config.env.episode_steps=300',
  '--config.ars.num_directions=2',
  '--config.ars.top_directions=1',
  '--config.ars.num_epochs=10000',
  '--config.backend=process',
  '--config.num_workers=2',
)
_STOP_LINE = re.compile(
  r'^rat_suite: stopped by (SIGTERM|SIGINT) (?P<where>.*)\. '
  r'Resume: (?P<command>.*)$'
)


# --- Processes -----------------------------------------------------------


def _children(pid: int) -> set[int]:
  """Every live descendant of `pid` (psutil when installed, else /proc)."""
  try:
    import psutil  # pylint: disable=g-import-not-at-top
  except ImportError:
    parents: dict[int, int] = {}
    for entry in os.listdir('/proc'):
      if entry.isdigit():
        try:
          with open(f'/proc/{entry}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        except OSError:
          continue
        if fields[0] != 'Z':
          parents[int(entry)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
      frontier = {c for c, p in parents.items() if p in frontier} - found
      found |= frontier
    return found
  try:
    return {
      c.pid
      for c in psutil.Process(pid).children(recursive=True)
      if c.status() != psutil.STATUS_ZOMBIE
    }
  except psutil.NoSuchProcess:
    return set()


def _alive(pid: int) -> bool:
  """Running (not a zombie: an orphan's is reaped by init, maybe never)."""
  try:
    with open(f'/proc/{pid}/stat') as f:
      return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
  except OSError:
    return False


def _wait_until(predicate, timeout: float, what: str) -> None:
  deadline = time.monotonic() + timeout
  while not predicate():
    if time.monotonic() > deadline:
      raise AssertionError(f'timed out after {timeout} s waiting for {what}')
    time.sleep(0.05)


class _Script:
  """A script in a subprocess, its output in files (no pipe fills up)."""

  def __init__(self, argv, folder: pathlib.Path, name: str) -> None:
    self.out = folder / f'{name}.out'
    self.err = folder / f'{name}.err'
    env = dict(os.environ, PYTHONUNBUFFERED='1', MUJOCO_GL='egl')
    with open(self.out, 'w') as out, open(self.err, 'w') as err:
      self.process = subprocess.Popen(
        argv,
        cwd=ROOT,
        env=env,
        stdout=out,
        stderr=err,
        start_new_session=True,  # Its own process group, as a shell job's.
      )
    self.pid = self.process.pid

  def stdout(self) -> str:
    return self.out.read_text()

  def stderr(self) -> str:
    return self.err.read_text()

  def stop(self, signum: int, group: bool = False) -> float:
    """Sends `signum`; the seconds until the script exited."""
    started = time.monotonic()
    if group:
      os.killpg(self.pid, signum)
    else:
      os.kill(self.pid, signum)
    self.process.wait(timeout=30)
    return time.monotonic() - started

  def kill(self) -> None:
    with contextlib.suppress(ProcessLookupError):
      os.killpg(self.pid, signal.SIGKILL)
    self.process.wait(timeout=30)


@contextlib.contextmanager
def _script(argv, folder, name):
  script = _Script(argv, folder, name)
  try:
    yield script
  finally:
    if script.process.poll() is None:
      script.kill()
    for pid in _children(script.pid):
      with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


def _module(name, *args):
  return [sys.executable, '-m', name, *args]


def _saved_epochs(workdir) -> int:
  path = os.path.join(workdir, trainer.CHECKPOINT_NAME)
  if not os.path.exists(path):
    return 0
  try:
    return checkpoint.load_checkpoint(path).epoch
  except checkpoint.CheckpointError:
    return 0  # Being replaced right now: os.replace makes that unlikely.


def _stop_line(script: _Script, status: int, others: str = '') -> re.Match:
  """The one line of a clean stop, checked: exit status, no traceback.

  `others`: a pattern of lines that others print (Ray's start-up line).
  """
  stderr = script.stderr()
  assert script.process.returncode == status, stderr
  assert 'Traceback' not in stderr, stderr
  lines = [
    line
    for line in stderr.splitlines()
    if not (others and re.search(others, line))
  ]
  assert len(lines) == 1, stderr
  match = _STOP_LINE.match(lines[0])
  assert match, lines[0]
  return match


def _assert_nothing_left(pids: set[int]) -> None:
  # The resource tracker exits once the last process holding its pipe has.
  _wait_until(
    lambda: not any(_alive(p) for p in pids), 10, f'processes {pids} to end'
  )


def _run_resumed(command: str, module: str, prefix: list[str]) -> list[str]:
  """The argv of the printed command, checked to run `module` here."""
  words = shlex.split(command)
  assert words[1:3] == ['-m', module], command
  assert words[0] in (
    'python',
    sys.executable,
    os.path.basename(sys.executable),
  )
  return prefix + words[3:]


# --- Real signals on a real pool -----------------------------------------


def _start_ars(tmp_path, *extra):
  workdir = tmp_path / 'work'
  argv = _module(
    'rat_suite.scripts.train', *_ARS_ARGS, f'--workdir={workdir}', *extra
  )
  return workdir, _script(argv, tmp_path, 'run')


def _pool_started(script: _Script, workdir) -> set[int]:
  """Waits for a checkpoint and both workers; the script's processes."""
  _wait_until(
    lambda: _saved_epochs(workdir) >= 1 or script.process.poll() is not None,
    60,
    'the first checkpoint',
  )
  assert script.process.poll() is None, script.stderr()
  # The resource tracker and the 2 workers.
  _wait_until(lambda: len(_children(script.pid)) >= 3, 30, 'the workers')
  return _children(script.pid)


def test_sigterm_stops_training_and_its_workers_and_the_command_resumes(
  tmp_path,
):
  workdir, started = _start_ars(tmp_path)
  with started as script:
    children = _pool_started(script, workdir)
    seconds = script.stop(signal.SIGTERM)
    match = _stop_line(script, 143)
  _assert_nothing_left(children | {script.pid})
  assert seconds < 10, seconds
  saved = _saved_epochs(workdir)
  assert saved >= 1
  assert match['where'] == (
    f'in epoch {saved + 1} of 10000 of {workdir} (its checkpoint holds '
    + (f'epochs 1-{saved})' if saved > 1 else 'epoch 1)')
  )
  assert not glob.glob(str(workdir / '*tmp'))
  prefix = _module('rat_suite.scripts.train')
  argv = _run_resumed(match['command'], 'rat_suite.scripts.train', prefix)
  assert argv[3:] == [*_ARS_ARGS, f'--workdir={workdir}']
  # The printed command resumes: the run goes on from its checkpoint.
  with _script(argv, tmp_path, 'resumed') as again:
    _wait_until(
      lambda: (
        _saved_epochs(workdir) > saved or again.process.poll() is not None
      ),
      60,
      'an epoch after the resume',
    )
    assert f'Resuming {workdir}/checkpoint.npz after epoch {saved}.' in (
      again.stdout()
    )
    again.stop(signal.SIGTERM)
    _stop_line(again, 143)
  with open(workdir / trainer.PROGRESS_NAME) as f:
    epochs = [int(row['epoch']) for row in csv.DictReader(f)]
  assert epochs == list(range(len(epochs))) and len(epochs) > saved


def test_ctrl_c_to_the_process_group_stops_training_and_its_workers(tmp_path):
  """A terminal sends SIGINT to every process of the job: the workers ignore
  it (no KeyboardInterrupt of theirs), the trainer stops them."""
  workdir, started = _start_ars(tmp_path)
  with started as script:
    children = _pool_started(script, workdir)
    script.stop(signal.SIGINT, group=True)
    match = _stop_line(script, 130)
  _assert_nothing_left(children | {script.pid})
  assert 'its checkpoint holds epoch' in match['where']
  state = checkpoint.load_checkpoint(workdir / trainer.CHECKPOINT_NAME)
  assert state.epoch >= 1 and np.all(np.isfinite(state.theta))


def test_sigterm_stops_training_on_ray_and_ends_ray(tmp_path):
  """Ray's actors, raylet and GCS end with the run; Ray's own SIGTERM
  handler (exit at once) does not replace the trainer's."""
  pytest.importorskip('ray')
  workdir, started = _start_ars(tmp_path, '--config.backend=ray')
  with started as script:
    _wait_until(
      lambda: _saved_epochs(workdir) >= 1 or script.process.poll() is not None,
      60,
      'the first checkpoint',
    )
    children = _children(script.pid)
    assert len(children) >= 3  # Ray's processes and its 2 actors.
    script.stop(signal.SIGTERM)
    # Ray's logger lines (its start-up INFO, a WARNING under load) are
    # Ray's own, from Python and from its C++ core (glog's `[date time I pid
    # tid] file.cc:N:`, e.g. the auth token a fresh machine's first start
    # generates); an ERROR is not filtered.
    match = _stop_line(
      script,
      143,
      others=r'^(?:\S+ \S+\t(?:DEBUG|INFO|WARNING) |\[\S+ \S+ [IW] \d+ \d+\] )',
    )
  _assert_nothing_left(children | {script.pid})
  assert 'its checkpoint holds epoch' in match['where']


@pytest.mark.skipif(
  not sys.platform.startswith('linux'), reason='PR_SET_PDEATHSIG is Linux'
)
def test_workers_die_with_a_trainer_killed_by_sigkill(tmp_path):
  workdir, started = _start_ars(tmp_path)
  with started as script:
    children = _pool_started(script, workdir)
    script.stop(signal.SIGKILL)
    assert script.process.returncode == -signal.SIGKILL
  _assert_nothing_left(children)


def test_sigterm_stops_ppo_training_and_the_command_resumes(tmp_path):
  pytest.importorskip(
    'stable_baselines3', reason="needs the 'ppo' extra: pip install -e '.[ppo]'"
  )
  from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top

  workdir = tmp_path / 'ppo'
  args = [
    '--config=configs/ppo_joint.py:flat',
    f'--workdir={workdir}',
    '--config.env.episode_steps=100',
    '--config.env.batch_size=2',
    '--config.ppo.n_steps=100',
    '--config.ppo.batch_size=200',
    '--config.ppo.n_epochs=1',
    '--config.ppo.total_steps=10000000',
  ]
  path = workdir / ppo_checkpoint.CHECKPOINT_NAME

  def updates():
    try:
      return ppo_checkpoint.load(path).meta['updates']
    except (OSError, ppo_checkpoint.CheckpointError):
      return 0

  argv = _module('rat_suite.scripts.train_ppo', *args)
  with _script(argv, tmp_path, 'ppo') as script:
    _wait_until(
      lambda: updates() >= 1 or script.process.poll() is not None,
      60,
      'the first PPO checkpoint',
    )
    script.stop(signal.SIGTERM)
    match = _stop_line(script, 143)
  saved = updates()
  assert saved >= 1 and f'in update {saved + 1} of ' in match['where']
  assert not glob.glob(str(workdir / '*tmp'))
  prefix = _module('rat_suite.scripts.train_ppo')
  argv = _run_resumed(match['command'], 'rat_suite.scripts.train_ppo', prefix)
  assert argv[3:] == args
  with _script(argv, tmp_path, 'resumed') as again:
    _wait_until(
      lambda: updates() > saved or again.process.poll() is not None,
      60,
      'an update after the resume',
    )
    assert f'after update {saved} ' in again.stdout(), again.stderr()
    again.stop(signal.SIGINT, group=True)
    _stop_line(again, 130)


# The reproduce script on a protocol of its own, registered before its main
# runs (the real protocols train for minutes before their first checkpoint).
_REPRODUCE_TINY = """
import runpy, sys
from rat_suite.experiments import protocol
protocol.PROTOCOLS['tiny'] = protocol.Protocol(
  name='tiny', num_epochs=10000, seeds=(0,), validation_episodes=1,
  test_episodes=1, trace_episodes=1, episode_steps=300, settle_steps=10,
  num_directions=2, top_directions=1)
sys.argv[0] = 'reproduce'
runpy.run_module('rat_suite.scripts.reproduce', run_name='__main__')
"""


def test_sigterm_stops_the_reproduce_runner_and_releases_its_lock(tmp_path):
  workdir = tmp_path / 'reproduce'
  args = [
    '--experiment=fig5',
    f'--workdir={workdir}',
    '--protocol=tiny',
    f'--results_dir={tmp_path / "results"}',
    '--backend=process',
    '--num_workers=2',
  ]
  run = workdir / 'tiny' / 'runs' / 'ours' / 'flat' / 'seed_0'
  prefix = [sys.executable, '-c', _REPRODUCE_TINY]
  with _script(prefix + args, tmp_path, 'reproduce') as script:
    _wait_until(
      lambda: _saved_epochs(run) >= 1 or script.process.poll() is not None,
      60,
      'the first checkpoint of the first run',
    )
    assert (run / 'training.lock').read_text() == str(script.pid)
    _wait_until(lambda: len(_children(script.pid)) >= 3, 30, 'the workers')
    children = _children(script.pid)
    script.stop(signal.SIGTERM)
    match = _stop_line(script, 143)
  _assert_nothing_left(children | {script.pid})
  saved = _saved_epochs(run)
  assert match['where'].startswith(
    f'in experiment fig5, at run [1/16 ours/flat/seed_0], in epoch {saved + 1}'
    f' of 10000 of {run} ('
  )
  assert not glob.glob(str(workdir / '**' / '*.lock'), recursive=True)
  assert not glob.glob(str(workdir / '**' / '*tmp'), recursive=True)
  argv = _run_resumed(match['command'], 'rat_suite.scripts.reproduce', prefix)
  assert argv[3:] == args
  with _script(argv, tmp_path, 'resumed') as again:
    _wait_until(
      lambda: _saved_epochs(run) > saved or again.process.poll() is not None,
      60,
      'an epoch after the resume',
    )
    assert f'resuming after epoch {saved}:' in again.stdout(), again.stderr()
    again.stop(signal.SIGTERM)
    _stop_line(again, 143)
  assert not (run / 'training.lock').exists()


def _catches(pid: int, signum: int) -> bool:
  """Whether `pid` has a handler of its own for `signum` (/proc's SigCgt)."""
  try:
    with open(f'/proc/{pid}/status') as f:
      for line in f:
        if line.startswith('SigCgt:'):
          return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
  except OSError:
    pass
  return False


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_a_stop_while_the_script_imports_is_one_line(tmp_path, signum):
  workdir, started = _start_ars(tmp_path)
  with started as script:
    # Python catches SIGINT from the start, SIGTERM only once the scripts'
    # package has set its handler; the imports after it (dm_control, MuJoCo,
    # the trainer) take a second or more, the wait here milliseconds.
    _wait_until(
      lambda: (
        _catches(script.pid, signal.SIGTERM)
        or script.process.poll() is not None
      ),
      30,
      'the start handler',
    )
    script.stop(signum)
  stderr = script.stderr()
  assert script.process.returncode == 128 + signum, stderr
  assert 'Traceback' not in stderr, stderr
  command = stops.resume_command(
    'rat_suite.scripts.train', [*_ARS_ARGS, f'--workdir={workdir}']
  )
  assert stderr.splitlines() == [
    f'rat_suite: stopped by {signal.Signals(signum).name} while starting; '
    f'nothing had run. Run again: {command}'
  ]
  assert not workdir.exists()


def test_the_start_handler_is_only_for_a_script_run_as_main(monkeypatch):
  for argv0, orig_argv, module in (
    (
      '-m',
      ['python', '-m', 'rat_suite.scripts.train', '-m', 'x'],
      'rat_suite.scripts.train',
    ),
    (
      '-m',
      ['python', '-X', 'importtime', '-m', 'rat_suite.scripts.evaluate'],
      'rat_suite.scripts.evaluate',
    ),
    ('-m', ['python', '-m', 'pytest', '-m', 'rat_suite.scripts.train'], None),
    # Once the module runs, sys.argv[0] is its path.
    (
      '/x/rat_suite/scripts/train.py',
      ['python', '-m', 'rat_suite.scripts.train'],
      None,
    ),
    ('tool.py', ['python', 'tool.py', '-m', 'rat_suite.scripts.train'], None),
    ('-c', ['python', '-c', 'pass'], None),
  ):
    monkeypatch.setattr(sys, 'argv', [argv0])
    monkeypatch.setattr(sys, 'orig_argv', orig_argv)
    assert stops.launched_script() == module, orig_argv
  # This process (pytest) imported the scripts' package: no handler of its
  # own for SIGTERM came with it.
  import rat_suite.scripts  # noqa: F401  # pylint: disable=g-import-not-at-top,unused-import

  assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


# --- The signal handling itself, in this process --------------------------


def test_a_stop_waits_for_a_deferred_block_and_a_second_signal_is_ignored():
  previous = signal.getsignal(signal.SIGTERM)
  finished = []
  with pytest.raises(stops.Stopped) as stopped:
    with stops.handling_signals():
      with stops.deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)  # Ignored: a stop is under way.
        time.sleep(0.01)
        finished.append(True)
  assert finished == [True]
  assert stopped.value.signum == signal.SIGTERM
  assert stopped.value.exit_status == 143
  assert str(stopped.value) == 'stopped by SIGTERM'
  signal.signal(signal.SIGTERM, previous)
  signal.signal(signal.SIGINT, signal.default_int_handler)
  with stops.handling_signals():
    pass
  # Without a stop the handlers come back.
  assert signal.getsignal(signal.SIGTERM) is previous


class _StopsInItsFinaliser:
  """Signals this process in `__del__`: the handler raises there."""

  def __init__(self, signum: int) -> None:
    self.signum = signum

  def __del__(self) -> None:
    os.kill(os.getpid(), self.signum)
    sum(range(100))  # Bytecodes after the signal: its handler runs here.


def test_a_stop_that_a_finaliser_swallowed_is_raised_again():
  previous_hook = sys.unraisablehook
  went_on = []
  with pytest.raises(stops.Stopped) as stopped:
    with stops.handling_signals():
      _StopsInItsFinaliser(signal.SIGTERM)  # Collected at once.
      deadline = time.monotonic() + 10
      while time.monotonic() < deadline:
        pass  # The redelivered signal stops this loop.
      went_on.append(True)
  assert not went_on
  assert stopped.value.signum == signal.SIGTERM
  assert sys.unraisablehook is previous_hook
  signal.signal(signal.SIGTERM, signal.SIG_DFL)
  signal.signal(signal.SIGINT, signal.default_int_handler)


def test_other_exceptions_of_finalisers_reach_the_previous_hook(monkeypatch):
  seen = []
  monkeypatch.setattr(sys, 'unraisablehook', seen.append)

  class Fails:
    def __del__(self) -> None:
      raise ValueError('in a finaliser')

  with stops.handling_signals():
    Fails()
  assert [type(u.exc_value) for u in seen] == [ValueError]
  assert sys.unraisablehook == seen.append


def test_the_message_lists_where_outermost_first():
  stop = stops.Stopped(signal.SIGINT)
  stop.add_note(stops.run_note('epoch', 10, 2, 'runs/x'))
  stop.add_note('at run [1/2 ours/flat/seed_0]')
  assert stops.stop_message(stop, 'python -m m --a=b') == (
    'rat_suite: stopped by SIGINT at run [1/2 ours/flat/seed_0], in epoch 3 '
    'of 10 of runs/x (its checkpoint holds epochs 1-2). Resume: python -m m '
    '--a=b'
  )
  assert stops.run_note('update', 5, 0, 'w') == (
    'in update 1 of 5 of w (its checkpoint holds nothing yet)'
  )
  assert stops.run_note('epoch', 5, 5, 'w') == (
    'after the last epoch of w (its checkpoint holds epochs 1-5)'
  )
  assert stops.resume_command('m', ['--x=a b']).endswith("-m m '--x=a b'")


# --- File-system errors --------------------------------------------------


def _no_space(*args, **kwargs):
  raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_failed_atomic_write_names_the_file_and_leaves_no_temporary(
  tmp_path, monkeypatch
):
  path = str(tmp_path / 'progress.csv')
  run_files.write_progress(path, ['epoch'], [{'epoch': 0}])
  monkeypatch.setattr(os, 'fsync', _no_space)
  with pytest.raises(run_files.WriteError) as error:
    run_files.write_progress(path, ['epoch'], [{'epoch': 0}, {'epoch': 1}])
  assert str(error.value) == f'cannot write {path}: No space left on device'
  assert error.value.errno == errno.ENOSPC
  assert os.listdir(tmp_path) == ['progress.csv']
  assert run_files.read_progress(path, 'epoch', 10) == [{'epoch': '0'}]


@pytest.mark.parametrize(
  'failing', ['progress', 'checkpoint'], ids=['progress', 'checkpoint']
)
def test_a_full_disk_in_training_keeps_the_checkpoint(
  tmp_path, monkeypatch, failing
):
  training.train(tiny_config(epochs=1), str(tmp_path), log=lambda _: None)
  before = checkpoint.load_checkpoint(tmp_path / trainer.CHECKPOINT_NAME)
  if failing == 'progress':
    monkeypatch.setattr(csv.DictWriter, 'writerows', _no_space)
    name = trainer.PROGRESS_NAME
  else:
    monkeypatch.setattr(np, 'savez', _no_space)
    name = trainer.CHECKPOINT_NAME
  with pytest.raises(run_files.WriteError) as error:
    training.train(tiny_config(epochs=3), str(tmp_path), log=lambda _: None)
  assert str(error.value) == (
    f'cannot write {tmp_path / name}: No space left on device'
  )
  assert error.value.__notes__ == [
    f'in epoch 2 of 3 of {tmp_path} (its checkpoint holds epoch 1)'
  ]
  assert sorted(os.listdir(tmp_path)) == sorted(
    [trainer.CHECKPOINT_NAME, trainer.CONFIG_NAME, trainer.PROGRESS_NAME]
  )
  after = checkpoint.load_checkpoint(tmp_path / trainer.CHECKPOINT_NAME)
  np.testing.assert_array_equal(after.theta, before.theta)


def test_a_full_disk_in_ppo_training_keeps_the_checkpoint(
  tmp_path, monkeypatch
):
  pytest.importorskip(
    'stable_baselines3', reason="needs the 'ppo' extra: pip install -e '.[ppo]'"
  )
  from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top
  from rat_suite.ppo import rat_env  # pylint: disable=g-import-not-at-top

  config = rat_env.default_config('joint', 'flat')
  config.env.episode_steps = 50
  config.env.batch_size = 2
  config.ppo.n_steps = 50
  config.ppo.batch_size = 100
  config.ppo.n_epochs = 1
  config.ppo.total_steps = 300
  quiet = lambda _: None  # noqa: E731
  rat_env.train(config, str(tmp_path), max_updates_this_call=1, log=quiet)
  path = tmp_path / ppo_checkpoint.CHECKPOINT_NAME
  replace = os.replace

  def no_space_for_the_checkpoint(source, target):
    if os.fspath(target).endswith(ppo_checkpoint.CHECKPOINT_NAME):
      _no_space()
    replace(source, target)

  monkeypatch.setattr(os, 'replace', no_space_for_the_checkpoint)
  with pytest.raises(run_files.WriteError) as error:
    rat_env.train(config, str(tmp_path), log=quiet)
  monkeypatch.undo()
  assert str(error.value) == f'cannot write {path}: No space left on device'
  assert error.value.__notes__ == [
    f'in update 2 of 3 of {tmp_path} (its checkpoint holds update 1)'
  ]
  assert not [name for name in os.listdir(tmp_path) if 'tmp' in name]
  assert ppo_checkpoint.load(path).meta['updates'] == 1


def test_a_failed_cache_write_leaves_no_temporary(tmp_path, monkeypatch):
  path = str(tmp_path / 'cache' / 'm.json')
  monkeypatch.setattr(measure.json, 'dump', _no_space)
  with pytest.raises(OSError, match='No space left'):
    measure._store(path, {'k': 1}, [1.0])  # pylint: disable=protected-access
  assert os.listdir(tmp_path / 'cache') == []


def _train_once(workdir, *extra):
  return subprocess.run(
    _module(
      'rat_suite.scripts.train',
      '--config=configs/quick.py',
      '--config.env.episode_steps=40',
      '--config.env.settle_steps=10',
      '--config.ars.num_directions=2',
      '--config.ars.top_directions=1',
      '--config.ars.num_epochs=3',
      '--config.backend=serial',
      f'--workdir={workdir}',
      *extra,
    ),
    cwd=ROOT,
    capture_output=True,
    text=True,
    timeout=120,
    check=False,
  )


def _write_failed(result, path, cause) -> None:
  assert result.returncode == 1, result.stderr
  assert 'Traceback' not in result.stderr, result.stderr
  [line] = result.stderr.splitlines()
  assert line.startswith(f'rat_suite: cannot write {path}: {cause}'), line
  assert 'Resume once it can be written: ' in line


def test_a_work_directory_that_cannot_be_made_is_one_line(tmp_path):
  """Root ignores chmod: a path under a regular file cannot be made."""
  (tmp_path / 'file').write_text('')
  workdir = tmp_path / 'file' / 'run'
  _write_failed(_train_once(workdir), workdir, 'Not a directory')


def test_an_export_directory_that_cannot_be_made_is_one_line(tmp_path):
  (tmp_path / 'file').write_text('')
  out = tmp_path / 'file' / 'c'
  checkpoint = ROOT / 'results/short/policies/ours/random/seed_0/checkpoint.npz'
  result = subprocess.run(
    _module(
      'rat_suite.scripts.export_c',
      f'--checkpoint={checkpoint}',
      f'--output_dir={out}',
    ),
    cwd=ROOT,
    capture_output=True,
    text=True,
    check=False,
    timeout=120,
  )
  assert result.returncode == 1, result.stderr
  assert 'Traceback' not in result.stderr, result.stderr
  [line] = result.stderr.splitlines()
  assert line.startswith(f'rat_suite: {out}: Not a directory. '), line
  command = stops.resume_command(
    'rat_suite.scripts.export_c',
    [f'--checkpoint={checkpoint}', f'--output_dir={out}'],
  )
  assert line.endswith(f'Resume once it can be written: {command}'), line


@contextlib.contextmanager
def _tmpfs(path: pathlib.Path, size: str):
  path.mkdir()
  mounted = subprocess.run(
    ['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
    capture_output=True,
    text=True,
    check=False,
  )
  if mounted.returncode != 0:
    pytest.skip(f'cannot mount a tmpfs here: {mounted.stderr.strip()}')
  try:
    yield path
  finally:
    subprocess.run(['umount', '-l', str(path)], check=False)


def test_a_real_full_disk_and_a_read_only_one_stop_with_one_line(tmp_path):
  with _tmpfs(tmp_path / 'disk', '512k') as disk:
    workdir = disk / 'run'
    first = _train_once(workdir, '--max_epochs_this_call=1')
    assert first.returncode == 0, first.stderr
    # Fill what is left of the disk.
    with contextlib.suppress(OSError), open(disk / 'filler', 'wb') as f:
      while True:
        f.write(b'\0' * 4096)
        f.flush()
    _write_failed(
      _train_once(workdir), workdir / trainer.CONFIG_NAME, 'No space left'
    )
    assert sorted(os.listdir(workdir)) == sorted(
      [trainer.CHECKPOINT_NAME, trainer.CONFIG_NAME, trainer.PROGRESS_NAME]
    )
    assert _saved_epochs(workdir) == 1
    os.remove(disk / 'filler')
    subprocess.run(['mount', '-o', 'remount,ro', str(disk)], check=True)
    _write_failed(
      _train_once(workdir), workdir / trainer.CONFIG_NAME, 'Read-only'
    )
    assert _saved_epochs(workdir) == 1
