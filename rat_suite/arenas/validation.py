"""Checks of arena settings, with errors that name the setting."""

import numpy as np


def positive(value, field: str) -> float:
  """`value` as a float; ValueError unless it is a finite number > 0."""
  if isinstance(value, bool) or not (np.isfinite(value) and value > 0):
    raise ValueError(f'{field} must be a positive number, got {value!r}.')
  return float(value)


def non_negative(value, field: str) -> float:
  """`value` as a float; ValueError unless it is a finite number >= 0."""
  if isinstance(value, bool) or not (np.isfinite(value) and value >= 0):
    raise ValueError(f'{field} must be a number >= 0, got {value!r}.')
  return float(value)


def count(value, field: str, minimum: int = 0) -> int:
  """`value` as an int; ValueError unless it is an integer >= `minimum`."""
  if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or
      value < minimum):
    raise ValueError(f'{field} must be an integer >= {minimum}, got '
                     f'{value!r}.')
  return int(value)
