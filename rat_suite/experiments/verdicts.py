"""Verdicts on the paper's claims from per-seed values, by a written rule.

A claim here says that one policy (say ours trained on 'random') does
better on a measure than another (Rahme et al.'s, trained the same way),
tested on the same test episodes. The unit of evidence is the run seed:
each seed's mean over its test episodes (`statistics.seed_mean`), because
the test episodes are the same for every run and what varies between
reruns of the paper is the training seed.

The rule (`Rule`, `ahead`), with d the difference of the two means in the
claim's favour (ours - theirs when higher is better, theirs - ours when
lower is) and se the standard error of that difference,
se = sqrt(s_ours^2 / n_ours + s_theirs^2 / n_theirs), s the sample std
(ddof 1) over seeds:

  pending         either side has fewer than `Rule.seeds` finished seeds:
                  no verdict yet, whatever the values so far;
  confirmed       d > `Rule.margin` x se and d > `Rule.min_difference`;
  refuted         -d > `Rule.margin` x se and -d > `Rule.min_difference`
                  (the other side is ahead, by as much);
  not separable   otherwise: with this many seeds the difference is within
                  the seeds' spread.

With 3 seeds a side and the default margin of 2, d must exceed
2 x sqrt((s_ours^2 + s_theirs^2) / 3), about 1.6 times the two sides'
root-mean-square seed std: close to a one-sided Welch test at 95 %
(t = 2.13 at 4 degrees of freedom), and deliberately no finer, since 3
seeds give a rough estimate of the spread.
"""

from collections.abc import Sequence
import dataclasses
import math
from typing import Any

CONFIRMED = 'confirmed'
REFUTED = 'refuted'
NOT_SEPARABLE = 'not separable'
PENDING = 'pending'


@dataclasses.dataclass(frozen=True)
class Rule:
  """The thresholds of the decision rule (module docstring).

  Attributes:
    seeds: Finished seeds each side needs before a verdict (the protocol's
      seeds: 3 for 'paper').
    margin: How many standard errors of the difference the difference of
      means must exceed.
    min_difference: The smallest difference, in the measure's unit, that
      counts, however tight the seeds (0: any separable difference).
  """

  seeds: int = 3
  margin: float = 2.0
  min_difference: float = 0.0

  def __post_init__(self):
    if self.seeds < 2:
      raise ValueError(
        f'Rule.seeds must be at least 2 (a spread needs two), got {self.seeds}.'
      )
    if not self.margin >= 0 or not self.min_difference >= 0:
      raise ValueError(
        'Rule.margin and Rule.min_difference must be >= 0, got '
        f'{self.margin!r} and {self.min_difference!r}.'
      )

  def describe(self) -> str:
    floor = (
      f" and {self.min_difference:g} in the measure's unit"
      if self.min_difference
      else ''
    )
    return (
      'confirmed (refuted) when the difference of the means over seeds in '
      f"(against) the claim's favour exceeds {self.margin:g} standard "
      'errors of the difference (sample std over seeds)'
      f'{floor}; not separable otherwise; pending until each side has '
      f'{self.seeds} finished seeds'
    )


def spread(values: Sequence[float]) -> dict[str, Any]:
  """n, mean, sample std (ddof 1; None below 2 values), min and max."""
  n = len(values)
  if not n:
    return {'n': 0, 'mean': None, 'std': None, 'min': None, 'max': None}
  mean = math.fsum(values) / n
  std = (
    math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    if n > 1
    else None
  )
  return {
    'n': n,
    'mean': mean,
    'std': std,
    'min': min(values),
    'max': max(values),
  }


def ahead(
  ours: Sequence[float],
  theirs: Sequence[float],
  higher_is_better: bool = True,
  rule: Rule = Rule(),
) -> dict[str, Any]:
  """Whether `ours` is ahead of `theirs`, by `rule`, from per-seed values.

  Args:
    ours: The claim's side, one value per finished seed.
    theirs: The other side, one value per finished seed.
    higher_is_better: False for measures where less is better (lateral
      offset, accelerometer std).
    rule: The thresholds.

  Returns:
    verdict (CONFIRMED, REFUTED, NOT_SEPARABLE or PENDING), text (the
    verdict as the tables print it, e.g. 'pending (1 of 3 seeds)' or 'not
    separable by 3 seeds'), ours and theirs (`spread`), difference (d of
    the module docstring, in the claim's favour; None while either side has
    no value) and standard_error (None below 2 seeds a side).
  """
  a, b = spread(ours), spread(theirs)
  sign = 1.0 if higher_is_better else -1.0
  difference = sign * (a['mean'] - b['mean']) if a['n'] and b['n'] else None
  error = (
    math.sqrt(a['std'] ** 2 / a['n'] + b['std'] ** 2 / b['n'])
    if a['std'] is not None and b['std'] is not None
    else None
  )
  out = {
    'ours': a,
    'theirs': b,
    'difference': difference,
    'standard_error': error,
  }
  return _decide(out, min(a['n'], b['n']), rule)


def ahead_of_reference(
  ours: Sequence[float],
  reference: float,
  higher_is_better: bool = True,
  rule: Rule = Rule(),
) -> dict[str, Any]:
  """Whether `ours` is ahead of a fixed `reference`, by `rule`.

  For a side with nothing to train (the pure Bezier gait): its mean over
  the test episodes is one number, the same for every rerun, so the
  standard error of the difference is the seeds' alone,
  se = s_ours / sqrt(n_ours), and only `ours` needs `rule.seeds` seeds.

  Returns:
    As `ahead`, with `theirs` the spread of the one reference value.
  """
  a, b = spread(ours), spread([reference])
  sign = 1.0 if higher_is_better else -1.0
  difference = sign * (a['mean'] - reference) if a['n'] else None
  error = a['std'] / math.sqrt(a['n']) if a['std'] is not None else None
  out = {
    'ours': a,
    'theirs': b,
    'difference': difference,
    'standard_error': error,
  }
  return _decide(out, a['n'], rule)


def _decide(out: dict[str, Any], have: int, rule: Rule) -> dict[str, Any]:
  """`out` with the verdict of its difference and standard error, given
  `have` seeds on the side with fewer."""
  if have < rule.seeds:
    return {
      **out,
      'verdict': PENDING,
      'text': f'{PENDING} ({have} of {rule.seeds} seeds)',
    }
  difference, error = out['difference'], out['standard_error']
  assert difference is not None and error is not None  # Both have seeds.
  threshold = rule.margin * error
  if difference > threshold and difference > rule.min_difference:
    verdict = CONFIRMED
  elif -difference > threshold and -difference > rule.min_difference:
    verdict = REFUTED
  else:
    verdict = NOT_SEPARABLE
  text = (
    f'{NOT_SEPARABLE} by {have} seeds' if verdict == NOT_SEPARABLE else verdict
  )
  return {**out, 'verdict': verdict, 'text': text}
