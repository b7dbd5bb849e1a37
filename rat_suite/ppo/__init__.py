"""PPO baselines (the paper's PPO-end and PPO-pos) on Stable-Baselines3.

Needs the optional extra: `pip install -e '.[ppo]'` (PyTorch,
Stable-Baselines3, gymnasium). Importing this package itself needs none of
them: `checkpoint` is plain Python, so that evaluation can recognise a PPO
checkpoint without PyTorch installed.

  vec_env     an SB3 `VecEnv` over any batched dm_env of EnvPool's API
  policy      SB3's actor-critic with a tanh on the mean and a fixed std, and
              the deterministic policy that evaluation runs
  config      the PPO settings (the authors', with every change documented)
  checkpoint  one atomic file: the SB3 model, VecNormalize's statistics, the run
  trainer     the resumable update loop, progress lines and progress.csv
  rat_env     the rat's wiring: its config sections and its batched VecEnv

Everything but `rat_env` knows no rat.
"""
