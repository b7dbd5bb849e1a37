"""ARS-end: the 8 servo targets as the action (the paper's end-to-end baseline).

    python -m rat_suite.scripts.train --config=configs/ars_joint.py \
        --workdir=runs/ars_joint_random
"""

from rat_suite.ars import config as ars_config


def get_config():
  return ars_config.default_config('joint')
