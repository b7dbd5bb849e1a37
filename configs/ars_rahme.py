"""Rahme et al.: Hyun's curve from 2 parameters plus 8 foot residuals (10-D).

    python -m rat_suite.scripts.train --config=configs/ars_rahme.py \
        --workdir=runs/ars_rahme_random
"""

from rat_suite import training


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ars_rahme.py:flat."""
  return training.default_config('rahme', task)
