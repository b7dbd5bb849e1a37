"""Which C maths library variant this process computes with.

MuJoCo's steps and this project's compiled kernels call the C library's
`sin`, `cos`, `exp`, `atan2`, ... ; glibc picks one of several variants of
each at load time (with and without FMA), and the variants differ in the
last bit on a few arguments in ten thousand. That is enough for an episode
to become another one after a thousand steps (docs/twin.md, "What does not
repeat"), so committed results repeat bit for bit only under the variants
they were made with. `fingerprint` tells which a process has, from the
bits of Python's `math` functions (which call the same library) over fixed
arguments; `REFERENCE_FINGERPRINT` is the one the committed results, the
golden run included, were made under.
"""

from collections.abc import Callable
from collections.abc import Sequence
import functools
import hashlib
import itertools
import math
import struct

import numpy as np

REFERENCE_FINGERPRINT = 'libm-f5abad0616b9ce13'
"""The committed results' maths library: glibc 2.36 on x86-64 with AVX2 and
FMA (its FMA variants)."""

ARGUMENTS = 20_000
"""How many arguments each function is fingerprinted on: at a few in ten
thousand differing, some 50 values tell two variants apart."""

FUNCTIONS: tuple[tuple[str, Callable[[float], float]], ...] = (
  ('sin', math.sin),
  ('cos', math.cos),
  ('exp', math.exp),
  ('tanh', math.tanh),
  ('atan', math.atan),
  ('log', lambda x: math.log(abs(x))),
)
"""The one-argument functions fingerprinted (with `atan2` on neighbours)."""


def arguments(count: int = ARGUMENTS) -> list[float]:
  """`count` fixed arguments, uniform in [-10, 10] (PCG64's bits are the
  same on every machine)."""
  return np.random.default_rng(20261224).uniform(-10.0, 10.0, count).tolist()


def fingerprint_of(
  functions: Sequence[tuple[str, Callable[[float], float]]],
  atan2: Callable[[float, float], float],
  args: Sequence[float],
) -> str:
  """'libm-' and 16 hex digits of a SHA-256 over the bits of each function
  of `functions` on `args` and of `atan2` on each neighbouring pair."""
  digest = hashlib.sha256()
  for name, function in functions:
    digest.update(name.encode('ascii'))
    digest.update(struct.pack(f'<{len(args)}d', *map(function, args)))
  digest.update(b'atan2')
  pairs = [atan2(a, b) for a, b in itertools.pairwise(args)]
  digest.update(struct.pack(f'<{len(pairs)}d', *pairs))
  return 'libm-' + digest.hexdigest()[:16]


@functools.cache
def fingerprint() -> str:
  """This process's maths library (`fingerprint_of` the library's own
  functions on `arguments()`); fixed for the process's life."""
  return fingerprint_of(FUNCTIONS, math.atan2, arguments())


def mismatch_note(found: str | None = None) -> str | None:
  """None when `found` (this process's `fingerprint()` by default) is the
  committed results' maths library; else what a reader should know."""
  found = fingerprint() if found is None else found
  if found == REFERENCE_FINGERPRINT:
    return None
  return (
    f"This machine's C maths library ({found}) is not the one the committed "
    f'results were made with ({REFERENCE_FINGERPRINT}: glibc 2.36 with FMA '
    'on x86-64): MuJoCo and the kernels compute other last bits here, so '
    'episodes drift apart from the committed ones and the figures differ '
    'from the committed digits (docs/twin.md, "What does not repeat").'
  )
