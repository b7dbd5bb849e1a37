"""The rat as PPO sees it: its config and its batched VecEnv.

Like for like with the ARS runs: the config's task, controller, env, arena,
walker and reward sections are `rat_suite.training.default_config`'s, so the
scene, the action interface, the Eq. 6 state, the Eq. 7 reward, the 5000
steps of 2 ms and the fall rule are the same; the environment is the same
`rat_suite.batched.BatchedLocomotion`. Terrain: every episode of every rat
gets a new random terrain from that rat's own stream; rat i's stream starts
from `common.seeding.terrain_seed(seed, k, i, 'per_direction')` when a run
starts (k = 0) or resumes after k updates, so training terrains come from
ARS's training streams and never from the evaluation terrains' stream.

Config (ml_collections), as configs/ppo_*.py build it:

  algorithm                       'ppo'
  task, controller, controller_config, env.*, arena.*, walker.*, reward.*
                                  as ARS's (`rat_suite.training`), except
                                  env.batch_size: the rats stepped together,
                                  SB3's number of environments
  seed                            seeds the terrains and PyTorch
  ppo.*                           `rat_suite.ppo.config.ppo_config()`
"""

from collections.abc import Callable
import functools
from typing import Any

import ml_collections

from rat_suite import training
from rat_suite.common import seeding
from rat_suite.ppo import config as config_lib
from rat_suite.tasks import layout

ENV_SECTIONS = (
  'task',
  'controller',
  'controller_config',
  'env',
  'arena',
  'walker',
  'reward',
)


def default_config(
  controller: str, task: str = 'random'
) -> ml_collections.ConfigDict:
  """The authors' PPO on ARS's environment for `controller` on `task`."""
  ars = training.default_config(controller, task)
  config = ml_collections.ConfigDict()
  config.algorithm = 'ppo'
  for name in ENV_SECTIONS:
    config[name] = ars[name]
  # 10 rats x config.ppo.n_steps (1000): the authors' update every 10,000
  # steps (see rat_suite/ppo/config.py).
  config.env.batch_size = 10
  config.seed = 0
  config.ppo = config_lib.ppo_config()
  return config


def validate_config(config: ml_collections.ConfigDict) -> None:
  """Raises ValueError naming the first broken field and what is allowed."""
  if config.get('algorithm') != 'ppo':
    raise ValueError(
      "config.algorithm must be 'ppo'; start from "
      'configs/ppo_joint.py or configs/ppo_foot_position.py.'
    )
  for name in ENV_SECTIONS + ('seed', 'ppo'):
    if name not in config:
      raise ValueError(
        f'config lacks {name!r}; start from '
        'rat_suite.ppo.rat_env.default_config(controller).'
      )
  # The environment sections are checked by ARS's own rules, on an ARS
  # config holding them: one rule for both algorithms.
  probe = training.default_config(config.controller, config.task)
  for name in ENV_SECTIONS:
    probe[name] = config[name]
  probe.seed = config.seed
  training.validate_config(probe)
  batch = config.env.batch_size
  if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
    raise ValueError(
      'config.env.batch_size must be a positive integer (the '
      f'rats stepped together), got {batch!r}.'
    )
  config_lib.validate_ppo(config, batch)


def _episode_info(env, i: int) -> dict[str, Any]:
  metrics = env.episode_metrics(i)
  return {
    'advance_distance': float(metrics.advance_distance),
    'fell': bool(metrics.fell),
  }


def env_factory(config: ml_collections.ConfigDict) -> training.RatEnvFactory:
  """The config's batched environment, as ARS builds it."""
  return training.RatEnvFactory(
    task=config.task,
    controller=config.controller,
    controller_config=config.controller_config.to_dict(),
    task_kwargs=training.task_kwargs(config),
    batch_size=int(config.env.batch_size),
  )


def make_vec_env(config: ml_collections.ConfigDict, updates_done: int = 0):
  """The rats as an SB3 VecEnv (without normalisation), terrains seeded."""
  from rat_suite.ppo import vec_env  # pylint: disable=g-import-not-at-top

  env = env_factory(config)()
  venv = vec_env.BatchedVecEnv(
    env,
    functools.partial(
      layout.flat_state, include_phases=config.env.include_phases
    ),
    episode_info=_episode_info,
  )
  venv.set_reset_seeds(
    [
      seeding.terrain_seed(config.seed, updates_done, i, 'per_direction')
      for i in range(venv.num_envs)
    ]
  )
  return venv


def train(
  config: ml_collections.ConfigDict,
  workdir: str,
  *,
  log: Callable[[str], None] = print,
  max_updates_this_call: int | None = None,
):
  """Validates the rat's PPO config and trains it (`rat_suite.ppo.trainer`)."""
  validate_config(config)
  from rat_suite.ppo import trainer  # pylint: disable=g-import-not-at-top

  return trainer.train(
    config,
    workdir,
    functools.partial(make_vec_env, config),
    log=log,
    max_updates_this_call=max_updates_this_call,
  )
