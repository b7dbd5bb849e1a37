"""PPO-end: SB3's PPO on the 8 servo targets (the paper's end-to-end PPO baseline).

Same task, state, reward, episodes and terrain schedule as configs/ars_joint.py;
the authors' PPO settings, and every change from them: rat_suite/ppo/config.py.

    python -m rat_suite.scripts.train_ppo --config=configs/ppo_joint.py \
        --workdir=runs/ppo_joint_random
"""

from rat_suite.ppo import rat_env


def get_config(task: str = 'random'):
  """The task may follow the file name: --config=configs/ppo_joint.py:flat."""
  return rat_env.default_config('joint', task)
