"""A terrain curriculum for ARS: one level per epoch, moved by a written rule.

The legged-robotics practice (legged_gym's terrain curriculum) moves a
robot up a level when it gets across the terrain and down when it fails.
ARS compares each direction's + and - rollouts, so here the level is the
epoch's, shared by every training rollout of the epoch (each +/- pair meets
the same terrain), and the rule reads the epoch's outcome:

  passed = the share of the epoch's 2N training rollouts whose episode
           metric (for the rat: the advance, metres) reaches `pass_metric`;
  level + 1 (at most the last)   if passed >= promote_share,
  level - 1 (at least the first) if passed <  demote_share,
  the same level                 otherwise.

The levels are the environment's values, easiest first (for the rat, the
height of the scene's tallest obstacles: `Locomotion.obstacle_height`); ARS
hands the current one to the environment's `reset_with_levels` hook and
knows nothing else of it. The validation rollouts, which choose the best
policy, run at no level: on the scene as designed. The level of the next
epoch is part of the checkpoint, so a resumed run continues exactly.

Off by default (`enabled=False`): the paper's protocol has no curriculum.
"""

from collections.abc import Sequence
import dataclasses
import math

import ml_collections
import numpy as np

from rat_suite.common import run_files

_DEFAULTS = dict(
  enabled=False,
  levels=(),
  start_level=0,
  pass_metric=0.0,
  promote_share=0.5,
  demote_share=0.1,
)
for _name, _value in _DEFAULTS.items():
  # Runs from before the curriculum trained without one (as JSON keeps
  # them: a tuple is a list there).
  run_files.register_added_setting(
    f'curriculum.{_name}', list(_value) if isinstance(_value, tuple) else _value
  )


def default_config() -> ml_collections.ConfigDict:
  """The curriculum's settings, off."""
  return ml_collections.ConfigDict(dict(_DEFAULTS))


@dataclasses.dataclass(frozen=True)
class Curriculum:
  """The curriculum of a run's config (`from_config`); see the module doc.

  Attributes:
    levels: The environment's value of each level, easiest first.
    start_level: The level of the first epoch.
    pass_metric: A training rollout passes when its metric reaches this.
    promote_share: Up a level when at least this share passes, in (0, 1].
    demote_share: Down a level when less than this share passes, in
      [0, promote_share].
  """

  levels: tuple[float, ...]
  start_level: int = 0
  pass_metric: float = 0.0
  promote_share: float = 0.5
  demote_share: float = 0.1

  def __post_init__(self):
    levels = tuple(self.levels)
    if not levels or not all(
      isinstance(v, (int, float))
      and not isinstance(v, bool)
      and math.isfinite(v)
      for v in levels
    ):
      raise ValueError(
        'config.curriculum.levels must be a non-empty tuple of finite '
        f'numbers (the environment values, easiest first), got {levels!r}.'
      )
    object.__setattr__(self, 'levels', tuple(float(v) for v in levels))
    start = self.start_level
    if (
      isinstance(start, bool)
      or not isinstance(start, int)
      or not 0 <= start < len(levels)
    ):
      raise ValueError(
        f'config.curriculum.start_level must be an integer in [0, '
        f'{len(levels) - 1}] (an index of levels), got {start!r}.'
      )
    if not math.isfinite(self.pass_metric):
      raise ValueError(
        'config.curriculum.pass_metric must be a finite number, got '
        f'{self.pass_metric!r}.'
      )
    if not 0.0 < self.promote_share <= 1.0:
      raise ValueError(
        'config.curriculum.promote_share must be in (0, 1], got '
        f'{self.promote_share!r}.'
      )
    if not 0.0 <= self.demote_share <= self.promote_share:
      raise ValueError(
        'config.curriculum.demote_share must be in [0, promote_share = '
        f'{self.promote_share}], got {self.demote_share!r}.'
      )

  @classmethod
  def from_config(
    cls, config: ml_collections.ConfigDict
  ) -> 'Curriculum | None':
    """The run's curriculum; None when the config has none or it is off."""
    settings = config.get('curriculum')
    if settings is None or not settings.get('enabled', False):
      return None
    return cls(
      levels=tuple(settings.levels),
      start_level=settings.start_level,
      pass_metric=float(settings.pass_metric),
      promote_share=float(settings.promote_share),
      demote_share=float(settings.demote_share),
    )

  def value(self, level: int) -> float:
    """The environment's value of `level`."""
    return self.levels[level]


def passed_share(metrics: Sequence[float], pass_metric: float) -> float:
  """The share of `metrics` at or above `pass_metric` (0 for none)."""
  values = np.asarray(metrics, dtype=np.float64)
  if not len(values):
    return 0.0
  return float(np.count_nonzero(values >= pass_metric)) / len(values)


def next_level(level: int, passed: float, curriculum: Curriculum) -> int:
  """The rule of the module doc: the next epoch's level."""
  if passed >= curriculum.promote_share:
    return min(level + 1, len(curriculum.levels) - 1)
  if passed < curriculum.demote_share:
    return max(level - 1, 0)
  return level
