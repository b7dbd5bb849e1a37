"""PPO-pos: SB3's PPO on each foot's (x, y) target, through IK (the paper's PPO-pos).

Same task, state, reward, episodes and terrain schedule as
configs/ars_foot_position.py; the authors' PPO settings, and every change from
them: rat_suite/ppo/config.py.

    python -m rat_suite.scripts.train_ppo --config=configs/ppo_foot_position.py \
        --workdir=runs/ppo_foot_position_random
"""

from rat_suite.ppo import rat_env


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ppo_foot_position.py:flat."""
  return rat_env.default_config('foot_position', task)
