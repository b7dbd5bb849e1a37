"""The paper's method with a terrain curriculum (docs/training.md): the
scene's tallest obstacles start at 1 cm and rise by 0.5 cm a level to 4 cm.

    python -m rat_suite.scripts.train --config=configs/ars_bezier_curriculum.py:logs \
        --workdir=runs/ars_bezier_curriculum_logs

On 'logs' the level is the four tall logs' proud height (the paper's: 3 cm,
level 4); on 'random' the prisms' h_max (the paper's: 1 cm, level 0).
Validation and test episodes run on the scene as designed.
"""

from rat_suite import training

LEVELS = (0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04)
"""Obstacle heights in metres, easiest first."""

PASS_DISTANCE = 1.33
"""A training rollout passes when it advances this far in its episode: on
'logs', all four feet past the last 3 cm log (docs/results.md)."""


def get_config(task: str = 'logs'):
  """The task may follow the file name: --config=...curriculum.py:random."""
  config = training.default_config('bezier', task)
  config.curriculum.enabled = True
  config.curriculum.levels = LEVELS
  config.curriculum.pass_metric = PASS_DISTANCE
  return config
