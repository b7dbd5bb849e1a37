"""The C maths library's fingerprint: stable, sensitive, and said aloud.

Committed results repeat bit for bit only under the maths library variant
they were made with (docs/twin.md); `maths_library` tells which one a
process has, and the evaluate script and every result file say it.
"""

import math
import os
import pathlib
import re
import subprocess
import sys

from rat_suite.common import maths_library
from rat_suite.experiments import writers

ROOT = pathlib.Path(__file__).resolve().parent.parent
# glibc's non-FMA variants, as a CPU without FMA (or AVX2) gets them; on
# such a CPU, or with another library, it changes nothing.
NO_FMA = {'GLIBC_TUNABLES': 'glibc.cpu.hwcaps=-AVX2,-FMA'}


def _python(args: list[str], env: dict[str, str] | None = None):
  """`python <args>` in a fresh process, from the repository root."""
  return subprocess.run(
    [sys.executable, *args],
    cwd=ROOT,
    env=dict(os.environ, MUJOCO_GL='egl', **(env or {})),
    capture_output=True,
    text=True,
    timeout=300,
    check=False,
  )


def _fingerprint_in_a_fresh_process(env: dict[str, str] | None = None) -> str:
  process = _python(
    [
      '-c',
      'from rat_suite.common import maths_library as m; print(m.fingerprint())',
    ],
    env,
  )
  assert process.returncode == 0, process.stderr
  return process.stdout.strip()


def test_the_fingerprint_is_one_per_machine():
  found = maths_library.fingerprint()
  assert re.fullmatch(r'libm-[0-9a-f]{16}', found)
  assert re.fullmatch(r'libm-[0-9a-f]{16}', maths_library.REFERENCE_FINGERPRINT)
  assert _fingerprint_in_a_fresh_process() == found
  assert writers.versions()['c_maths_library'] == found


def test_one_last_bit_of_one_function_changes_the_fingerprint():
  args = maths_library.arguments(100)
  assert args == maths_library.arguments(100)  # Fixed arguments.
  assert all(-10.0 <= a <= 10.0 for a in args) and len(set(args)) == 100
  plain = maths_library.fingerprint_of(
    maths_library.FUNCTIONS, math.atan2, args
  )
  chosen = args[37]

  def sin_one_ulp_off(x: float) -> float:
    value = math.sin(x)
    return math.nextafter(value, math.inf) if x == chosen else value

  functions = (('sin', sin_one_ulp_off),) + maths_library.FUNCTIONS[1:]
  assert plain == maths_library.fingerprint_of(
    maths_library.FUNCTIONS, math.atan2, list(args)
  )
  assert plain != maths_library.fingerprint_of(functions, math.atan2, args)
  assert plain != maths_library.fingerprint_of(
    maths_library.FUNCTIONS,
    lambda y, x: math.nextafter(math.atan2(y, x), 0.0),
    args,
  )


def test_the_note_names_both_libraries_and_where_to_read():
  assert (
    maths_library.mismatch_note(maths_library.REFERENCE_FINGERPRINT) is None
  )
  note = maths_library.mismatch_note('libm-0123456789abcdef')
  assert note is not None
  assert 'libm-0123456789abcdef' in note
  assert maths_library.REFERENCE_FINGERPRINT in note
  assert 'docs/twin.md' in note


def test_evaluate_says_so_exactly_when_the_library_is_another():
  # With and without glibc's non-FMA variants: wherever the fingerprint is
  # not the committed results' one, the evaluate script says so.
  for env in ({}, NO_FMA):
    found = _fingerprint_in_a_fresh_process(env)
    process = _python(
      [
        '-m',
        'rat_suite.scripts.evaluate',
        '--policy=zero',
        '--task=flat',
        '--episodes=1',
        '--episode_steps=10',
      ],
      env,
    )
    assert process.returncode == 0, process.stderr
    noted = "Note: This machine's C maths library" in process.stderr
    assert noted == (found != maths_library.REFERENCE_FINGERPRINT), env
    assert (found in process.stderr) == noted
