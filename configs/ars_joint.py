"""ARS-end: the 8 servo targets as the action (the paper's end-to-end baseline).

    python -m rat_suite.scripts.train --config=configs/ars_joint.py \
        --workdir=runs/ars_joint_random
"""

from rat_suite import training


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ars_joint.py:flat."""
  return training.default_config('joint', task)
