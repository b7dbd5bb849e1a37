"""The one layer of setting checks, with errors that name the setting.

ml_collections' ConfigDict checks the types of a config's fields; these
check the rest (finite, positive, one of a list) wherever a setting is read:
arenas, action interfaces, the task. (`rat_suite.ars` keeps its own checks:
it knows nothing of rat_suite.)
"""

from collections.abc import Sequence

import numpy as np


def _finite(value) -> bool:
  try:
    return not isinstance(value, bool) and bool(np.isfinite(float(value)))
  except (TypeError, ValueError):
    return False


def positive(value, field: str) -> float:
  """`value` as a float; ValueError unless it is a finite number > 0."""
  if not (_finite(value) and float(value) > 0):
    raise ValueError(f'{field} must be a positive number, got {value!r}.')
  return float(value)


def non_negative(value, field: str) -> float:
  """`value` as a float; ValueError unless it is a finite number >= 0."""
  if not (_finite(value) and float(value) >= 0):
    raise ValueError(f'{field} must be a number >= 0, got {value!r}.')
  return float(value)


def count(value, field: str, minimum: int = 0) -> int:
  """`value` as an int; ValueError unless it is an integer >= `minimum`."""
  if (
    isinstance(value, bool)
    or not isinstance(value, (int, np.integer))
    or value < minimum
  ):
    raise ValueError(f'{field} must be an integer >= {minimum}, got {value!r}.')
  return int(value)


def number(value, field: str) -> float:
  """`value` as a float; ValueError unless it is a finite number."""
  if not _finite(value):
    raise ValueError(f'{field} must be a finite number, got {value!r}.')
  return float(value)


def at_most(value, field: str, maximum: float) -> float:
  """`value` as a float; ValueError unless it is finite and <= `maximum`."""
  if number(value, field) > maximum:
    raise ValueError(f'{field} must be <= {maximum}, got {value!r}.')
  return float(value)


def choice(value, field: str, allowed: Sequence[str]) -> str:
  """`value`; ValueError naming `allowed` unless it is one of them."""
  if value not in allowed:
    raise ValueError(
      f'{field} must be one of {", ".join(allowed)}; got {value!r}.'
    )
  return value


def numbers(values, field: str, size: int) -> tuple[float, ...]:
  """`values` as `size` finite floats; ValueError otherwise."""
  try:
    out = tuple(float(v) for v in values)
  except (TypeError, ValueError):
    out = ()
  if len(out) != size or not all(np.isfinite(out)):
    raise ValueError(
      f'{field} must hold {size} finite numbers, got {values!r}.'
    )
  return out
