"""A first try that finishes in about a minute on 2 cores.

The paper's Bezier policy on flat ground, with 5 s episodes and 8 directions:

    python -m rat_suite.scripts.train --config=configs/quick.py --workdir=runs/quick
"""

from rat_suite import training


def get_config():
  config = training.default_config('bezier', 'flat')
  config.env.episode_steps = 2500
  config.ars.num_epochs = 50
  config.ars.num_directions = 8
  config.ars.top_directions = 4
  return config
