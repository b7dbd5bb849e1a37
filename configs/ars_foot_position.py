"""ARS-pos: each foot's (x, y) target as the action, through IK (the paper's -pos baseline).

    python -m rat_suite.scripts.train --config=configs/ars_foot_position.py \
        --workdir=runs/ars_foot_position_random
"""

from rat_suite import training


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ars_foot_position.py:flat."""
  return training.default_config('foot_position', task)
