"""ARS-pos: each foot's (x, y) target as the action, through IK (the paper's -pos baseline).

    python -m rat_suite.scripts.train --config=configs/ars_foot_position.py \
        --workdir=runs/ars_foot_position_random
"""

from rat_suite.ars import config as ars_config


def get_config():
  return ars_config.default_config('foot_position')
