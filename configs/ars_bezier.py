"""The paper's method: ARS v2-top driving the 12-D Bezier generator.

    python -m rat_suite.scripts.train --config=configs/ars_bezier.py \
        --config.task=random --workdir=runs/ars_bezier_random
"""

from rat_suite import training


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ars_bezier.py:flat."""
  return training.default_config('bezier', task)
