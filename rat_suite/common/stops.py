"""Stops on SIGTERM and SIGINT that leave a run resumable and nothing running.

The training scripts (train, train_ppo, reproduce) run their `main` inside
`script_exit`: there SIGTERM (`kill`, a scheduler's preemption, `docker
stop`) and SIGINT (Ctrl-C) raise `Stopped` in the main thread, wherever it
is. On the way out the trainers end their workers (`Backend.terminate`) and
the runner releases its lock files, each adding a note that says where it
was; the script prints one line, with the command that resumes, and exits
with 128 + the signal's number, as a shell reports a process the signal
killed. A run's files are written atomically, and an epoch's progress row
and checkpoint are written inside `deferred()`, so a stop keeps the last
complete checkpoint and never leaves a half-written pair.

A second signal while a stop is under way is ignored: cleaning up is
bounded (workers get SIGTERM, then SIGKILL) and finishes by itself.

A `Stopped` raised inside a finaliser (a `__del__`, a weakref callback, a
generator the garbage collector closes) is swallowed there: Python prints
"Exception ignored" and goes on, and since later signals are ignored, the
run would never stop. The block's `sys.unraisablehook` catches that case
and delivers the signal again, so that it is raised in the code the
finaliser interrupted.

A file of the run that cannot be written (a full disk, a read-only or
missing directory) stops the script the same way, with one line naming the
path and the cause (`run_files.WriteError`) and exit status 1.
"""

from collections.abc import Iterator
import contextlib
import dataclasses
import errno
import os
import shlex
import shutil
import signal
import sys
import threading
import time

from rat_suite.common import run_files

SIGNALS = (signal.SIGTERM, signal.SIGINT)
WRITE_FAILED_STATUS = 1

# Errors of the file system that a user fixes (space, permissions), said in
# one line; any other OSError is a bug or a broken file and keeps its
# traceback.
_FILE_SYSTEM_ERRNOS = frozenset(
  (
    errno.ENOSPC,
    errno.EDQUOT,
    errno.EROFS,
    errno.EACCES,
    errno.EPERM,
    errno.ENOTDIR,
  )
)


class Stopped(BaseException):
  """SIGTERM or SIGINT arrived; raised in the main thread.

  A BaseException, as KeyboardInterrupt is: an `except Exception` on the way
  out must not swallow it.
  """

  def __init__(self, signum: int) -> None:
    super().__init__(signum)
    self.signum = int(signum)

  @property
  def signal_name(self) -> str:
    return signal.Signals(self.signum).name

  @property
  def exit_status(self) -> int:
    """What a shell reports for a process the signal killed."""
    return 128 + self.signum

  def __str__(self) -> str:
    return f'stopped by {self.signal_name}'


@dataclasses.dataclass
class _StopState:
  """The stop in progress, of this process's main thread."""

  signum: int | None = None  # The first signal's number.
  raised: bool = False  # Whether `Stopped` was raised for it.
  defer_depth: int = 0  # How many `deferred` blocks are open.


_STATE = _StopState()


def requested() -> int | None:
  """The signal that asked for a stop, or None."""
  return _STATE.signum


def _handle(signum: int, frame) -> None:
  del frame
  if _STATE.signum is not None:
    return  # A stop is under way; it finishes by itself.
  _STATE.signum = signum
  if _STATE.defer_depth == 0:
    _STATE.raised = True
    raise Stopped(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
  """A block that a stop does not interrupt: it takes effect at the end."""
  _STATE.defer_depth += 1
  try:
    yield
  finally:
    _STATE.defer_depth -= 1
  if (
    _STATE.defer_depth == 0 and _STATE.signum is not None and not _STATE.raised
  ):
    _STATE.raised = True
    raise Stopped(_STATE.signum)


# How long the re-delivery of a swallowed stop waits: long enough for the
# finaliser that swallowed it to return first (a signal handled inside it
# would be swallowed again, and delivered again).
_REDELIVERY_DELAY_S = 0.01


def _redeliver(signum: int) -> None:
  time.sleep(_REDELIVERY_DELAY_S)
  os.kill(os.getpid(), signum)


def _swallowed_stops_redelivered(previous_hook):
  """A `sys.unraisablehook` that sends a swallowed stop's signal again."""

  def hook(unraisable) -> None:
    exc_type = unraisable.exc_type
    if not (isinstance(exc_type, type) and issubclass(exc_type, Stopped)):
      previous_hook(unraisable)
      return
    signum = _STATE.signum
    if signum is None:
      return
    # As if it had not come: the handler raises it again. From a thread,
    # after a moment: a signal sent from here would be handled in this
    # hook, whose exceptions Python swallows too.
    _STATE.signum, _STATE.raised = None, False
    threading.Thread(target=_redeliver, args=(signum,), daemon=True).start()

  return hook


@contextlib.contextmanager
def handling_signals() -> Iterator[None]:
  """SIGTERM and SIGINT raise `Stopped` inside the block (main thread only).

  After a stop the handler stays, ignoring further signals while the
  process exits; otherwise the previous handlers come back. A stop that a
  finaliser swallowed is delivered again (the module doc).
  """
  if threading.current_thread() is not threading.main_thread():
    yield
    return
  _STATE.signum, _STATE.raised, _STATE.defer_depth = None, False, 0
  previous = {s: signal.signal(s, _handle) for s in SIGNALS}
  previous_hook = sys.unraisablehook
  sys.unraisablehook = _swallowed_stops_redelivered(previous_hook)
  try:
    yield
  finally:
    sys.unraisablehook = previous_hook
    if _STATE.signum is None:
      for s, handler in previous.items():
        signal.signal(s, handler)


def launched_script() -> str | None:
  """The module `python -m rat_suite.scripts.<name>` is starting, else None.

  Python sets `sys.argv[0]` to '-m' while it imports the module's packages
  (then to the module's path); its own options, '-m' among them, come
  first in `sys.orig_argv`.
  """
  if sys.argv[:1] != ['-m']:
    return None
  argv = sys.orig_argv
  module = argv[argv.index('-m') + 1] if '-m' in argv[:-1] else ''
  return module if module.startswith('rat_suite.scripts.') else None


def handle_signals_while_starting(module: str) -> None:
  """Until absl calls `module`'s `main`: SIGTERM and SIGINT end it in one line.

  A script's imports (dm_control, MuJoCo, numba) take seconds; a stop then
  says so in one line and exits with 128 + the signal's number. The
  previous handlers come back just before `main` runs (absl's
  `call_after_init`), where `script_exit` takes over.
  """
  # Imported here: the rest of this module does not need absl.
  from absl import app  # pylint: disable=g-import-not-at-top

  command = resume_command(module)

  def stop_while_starting(signum: int, frame) -> None:
    # Nothing has run yet: no file written, no worker started, so ending
    # the process here loses nothing; a KeyboardInterrupt would print the
    # import machinery's traceback instead.
    del frame
    print(
      f'rat_suite: stopped by {signal.Signals(signum).name} while starting; '
      f'nothing had run. Run again: {command}',
      file=sys.stderr,
      flush=True,
    )
    os._exit(128 + signum)

  previous = {s: signal.signal(s, stop_while_starting) for s in SIGNALS}

  def restore() -> None:
    for s, handler in previous.items():
      signal.signal(s, handler)

  app.call_after_init(restore)


def _interpreter() -> str:
  """'python' when that names this interpreter on PATH, else its path."""
  name = os.path.basename(sys.executable)
  found = shutil.which(name)
  # Not realpath: a virtual environment's python links to the base one.
  if found and os.path.abspath(found) == os.path.abspath(sys.executable):
    return name
  return sys.executable


def resume_command(module: str, argv: list[str] | None = None) -> str:
  """The command that runs `module` again with this call's arguments."""
  args = sys.argv[1:] if argv is None else argv
  return shlex.join([_interpreter(), '-m', module, *args])


def run_note(what: str, total: int, saved: int, workdir: str) -> str:
  """Where a trainer stopped: 'in epoch 3 of 10 of runs/x (its checkpoint
  holds epochs 1-2)'; `what` is 'epoch' or 'update'."""
  held = (
    f'{what}s 1-{saved}'
    if saved > 1
    else f'{what} 1'
    if saved
    else 'nothing yet'
  )
  if saved >= total:
    return f'after the last {what} of {workdir} (its checkpoint holds {held})'
  return (
    f'in {what} {saved + 1} of {total} of {workdir} (its checkpoint holds '
    f'{held})'
  )


def _notes(error: BaseException) -> str:
  # Added on the way out, innermost first: printed outermost first.
  return ', '.join(reversed(getattr(error, '__notes__', [])))


def stop_message(stop: Stopped, command: str) -> str:
  where = _notes(stop)
  return f'rat_suite: {stop}{" " + where if where else ""}. Resume: {command}'


def write_failed_message(error: OSError, command: str) -> str:
  if isinstance(error, run_files.WriteError):
    cause = str(error)
  else:
    cause = f'{error.filename}: {error.strerror}'
  where = _notes(error)
  return (
    f'rat_suite: {cause}{"; stopped " + where if where else ""}. '
    f'Resume once it can be written: {command}'
  )


def is_file_system_error(error: BaseException) -> bool:
  """A write the user can fix: no space, no permission, no directory."""
  if isinstance(error, run_files.WriteError):
    return True
  return (
    isinstance(error, OSError)
    and error.errno in _FILE_SYSTEM_ERRNOS
    and error.filename is not None
  )


@contextlib.contextmanager
def noted(where: str) -> Iterator[None]:
  """Adds `where` to a stop or a file-system error that leaves the block,
  so that the one-line message says where it came (`stop_message`)."""
  try:
    yield
  except BaseException as error:
    if isinstance(error, Stopped) or is_file_system_error(error):
      error.add_note(where)
    raise


@contextlib.contextmanager
def script_exit(module: str) -> Iterator[None]:
  """A script's main: clean stops and file-system errors in one line.

  Args:
    module: The script's module ('rat_suite.scripts.train'): the resume
      command runs it again with the same arguments.

  Raises:
    SystemExit: 128 + the signal's number after a stop, 1 after a write
      that failed; the line went to stderr.
  """
  with handling_signals():
    try:
      yield
    except Stopped as stop:
      print(stop_message(stop, resume_command(module)), file=sys.stderr)
      sys.stderr.flush()
      raise SystemExit(stop.exit_status) from None
    except OSError as error:
      if not is_file_system_error(error):
        raise
      print(
        write_failed_message(error, resume_command(module)), file=sys.stderr
      )
      sys.stderr.flush()
      raise SystemExit(WRITE_FAILED_STATUS) from None
