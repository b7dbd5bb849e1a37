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
(ddof 1) over seeds (`statistics.seed_std`):

  pending         either side has fewer than `Rule.seeds` finished seeds:
                  no verdict yet, whatever the values so far;
  confirmed       d > m x se and d > `Rule.min_difference`;
  refuted         -d > m x se and -d > `Rule.min_difference`
                  (the other side is ahead, by as much);
  not separable   otherwise: with this many seeds the difference is within
                  the seeds' spread.

m is Student's t quantile at `Rule.confidence` (0.95) for the Welch-
Satterthwaite degrees of freedom of the two sides (`welch_dof`): a
one-sided Welch test at 95 %, each way. With 3 seeds a side the degrees of
freedom lie between 2 (one side's spread dominates: m = 2.92) and 4 (equal
spreads: m = 2.13). A fixed `Rule.margin` (say 2) replaces m by that many
standard errors whatever the degrees of freedom: at 2 of them, 2 se is a
one-sided test at about 91 %, not 95 %.
"""

from collections.abc import Sequence
import dataclasses
import math
from typing import Any

from scipy import stats as scipy_stats

from rat_suite.experiments import statistics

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
    confidence: The one-sided confidence of the Welch test, in (0.5, 1):
      the difference must exceed Student's t quantile at it (for the
      Welch-Satterthwaite degrees of freedom) times its standard error.
    margin: None for the Welch test; a number instead makes the threshold
      that many standard errors, whatever the degrees of freedom.
    min_difference: The smallest difference, in the measure's unit, that
      counts, however tight the seeds (0: any separable difference).
  """

  seeds: int = 3
  confidence: float = 0.95
  margin: float | None = None
  min_difference: float = 0.0

  def __post_init__(self):
    if self.seeds < 2:
      raise ValueError(
        f'Rule.seeds must be at least 2 (a spread needs two), got {self.seeds}.'
      )
    if not 0.5 < self.confidence < 1:
      raise ValueError(
        'Rule.confidence must lie strictly between 0.5 and 1, got '
        f'{self.confidence!r}.'
      )
    if self.margin is not None and not self.margin >= 0:
      raise ValueError(
        f'Rule.margin must be None (the Welch test) or >= 0, got {self.margin!r}.'
      )
    if not self.min_difference >= 0:
      raise ValueError(
        f'Rule.min_difference must be >= 0, got {self.min_difference!r}.'
      )

  def multiple(self, dof: float) -> float:
    """How many standard errors the difference must exceed, at `dof`
    degrees of freedom."""
    if self.margin is not None:
      return self.margin
    return float(scipy_stats.t.ppf(self.confidence, dof))

  def describe(self) -> str:
    floor = (
      f" and {self.min_difference:g} in the measure's unit"
      if self.min_difference
      else ''
    )
    threshold = (
      f'{self.margin:g} standard errors of the difference'
      if self.margin is not None
      else (
        f"Student's t quantile at {self.confidence:g} (Welch-Satterthwaite "
        'degrees of freedom) times the standard error of the difference: '
        f'a one-sided Welch test at {100 * self.confidence:g} %'
      )
    )
    return (
      'confirmed (refuted) when the difference of the means over seeds in '
      f"(against) the claim's favour exceeds {threshold} (sample std over "
      f'seeds){floor}; not separable otherwise; pending until each side has '
      f'{self.seeds} finished seeds'
    )


def welch_dof(
  std_a: float, n_a: int, std_b: float | None = None, n_b: int = 0
) -> float:
  """Welch-Satterthwaite degrees of freedom of a difference of two means,
  from each side's sample std and count; with no second side (`std_b`
  None: a fixed reference), n_a - 1.

  Both spreads zero leave the degrees undefined; the smaller side's n - 1
  then stands for them (the threshold is 0 x anything).
  """
  if std_b is None:
    return float(n_a - 1)
  va, vb = std_a**2 / n_a, std_b**2 / n_b
  if va + vb == 0:
    return float(min(n_a, n_b) - 1)
  return (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))


def spread(values: Sequence[float]) -> dict[str, Any]:
  """n, mean, sample std (`statistics.seed_std`; None below 2 values), min
  and max."""
  n = len(values)
  if not n:
    return {'n': 0, 'mean': None, 'std': None, 'min': None, 'max': None}
  return {
    'n': n,
    'mean': math.fsum(values) / n,
    'std': statistics.seed_std(values),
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
    no value), standard_error and degrees_of_freedom (`welch_dof`; both
    None below 2 seeds a side) and, with a verdict, threshold (what the
    difference had to exceed: `Rule.multiple` x standard_error).
  """
  a, b = spread(ours), spread(theirs)
  sign = 1.0 if higher_is_better else -1.0
  difference = sign * (a['mean'] - b['mean']) if a['n'] and b['n'] else None
  error = (
    math.sqrt(a['std'] ** 2 / a['n'] + b['std'] ** 2 / b['n'])
    if a['std'] is not None and b['std'] is not None
    else None
  )
  dof = (
    welch_dof(a['std'], a['n'], b['std'], b['n']) if error is not None else None
  )
  out = {
    'ours': a,
    'theirs': b,
    'difference': difference,
    'standard_error': error,
    'degrees_of_freedom': dof,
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
    'degrees_of_freedom': welch_dof(a['std'], a['n']) if a['n'] else None,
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
  dof = out['degrees_of_freedom']
  assert difference is not None and error is not None  # Both have seeds.
  threshold = rule.multiple(dof) * error
  if difference > threshold and difference > rule.min_difference:
    verdict = CONFIRMED
  elif -difference > threshold and -difference > rule.min_difference:
    verdict = REFUTED
  else:
    verdict = NOT_SEPARABLE
  text = (
    f'{NOT_SEPARABLE} by {have} seeds' if verdict == NOT_SEPARABLE else verdict
  )
  return {**out, 'threshold': threshold, 'verdict': verdict, 'text': text}
