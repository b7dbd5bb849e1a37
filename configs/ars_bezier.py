"""The paper's method: ARS v2-top driving the 12-D Bezier generator.

    python -m rat_suite.scripts.train --config=configs/ars_bezier.py \
        --config.task=random --workdir=runs/ars_bezier_random
"""

from rat_suite.ars import config as ars_config


def get_config():
  return ars_config.default_config('bezier')
