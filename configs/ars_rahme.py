"""Rahme et al.: Hyun's curve from 2 parameters plus 8 foot residuals (10-D).

    python -m rat_suite.scripts.train --config=configs/ars_rahme.py \
        --workdir=runs/ars_rahme_random
"""

from rat_suite.ars import config as ars_config


def get_config():
  return ars_config.default_config('rahme')
