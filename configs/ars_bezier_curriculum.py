"""The paper's method with a terrain curriculum (docs/training.md): the
scene's tallest obstacles start at 1 cm and rise by 0.5 cm a level to 4 cm,
and a level is passed at 1.33 m (`training.CURRICULUM_LEVELS`,
`CURRICULUM_PASS_DISTANCE`).

    python -m rat_suite.scripts.train --config=configs/ars_bezier_curriculum.py:logs \
        --workdir=runs/ars_bezier_curriculum_logs

On 'logs' the level is the four tall logs' proud height (the paper's: 3 cm,
level 4); on 'random' the prisms' h_max (the paper's: 1 cm, level 0).
Validation and test episodes run on the scene as designed.
"""

from rat_suite import training


def get_config(task: str = 'logs'):
  """The task may follow the file name: --config=...curriculum.py:random."""
  config = training.default_config('bezier', task)
  for path, value in training.curriculum_settings():
    section, field = path.split('.')
    config[section][field] = value
  return config
