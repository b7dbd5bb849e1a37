"""The ARS settings: defaults and validation, for any environment.

`rat_suite.training.default_config` adds the rat's settings; the files in
configs/ start from it and change a few values.

Every value can be overridden from the command line, for example
`--config.task=flat --config.ars.num_epochs=100 --config.num_workers=2`.
"""

import math

import ml_collections

from rat_suite.ars import curriculum as curriculum_lib
from rat_suite.common import run_files

run_files.register_added_setting('ars.reward_std', 'kept_rewards')


def ars_config() -> ml_collections.ConfigDict:
  """The paper's ARS setting (Table III, Algorithm 1), for any environment.

  The rat's training config (`rat_suite.training.default_config`) adds the
  environment's settings beside these.
  """
  config = ml_collections.ConfigDict()
  # ARS v2-top, Table III and the paper's code.
  config.ars = ml_collections.ConfigDict(
    dict(
      num_epochs=500,
      num_directions=16,  # N
      top_directions=10,  # b
      step_size=0.03,  # alpha
      noise=0.05,  # sigma of the exploration noise
      step_along='unit',  # 'unit' (Mania et al.) or 'perturbation' (Eq. 4)
      # sigma_R: std of the 2b kept rewards (Mania et al.); 'differences'
      # (the paper's text) and 'sums' (the authors' code) for the ablation.
      reward_std='kept_rewards',
      std_floor=1e-7,  # normaliser: smaller stds are treated as 1
      # Evaluation rollouts of theta per epoch, on validation episodes
      # (`seeding.validation_seed`): the "best" policy is the one with the
      # best mean advance over them. 1 keeps an epoch at 2N + 1 rollouts.
      validation_episodes=1,
    )
  )
  # 'per_epoch': all rollouts of an epoch share one terrain (the paper's
  # reading); 'per_direction': the + and - rollouts of a direction share one.
  config.terrain_schedule = 'per_epoch'
  config.seed = 0
  # 'process' (local worker processes), 'ray' or 'serial'; 0 workers: every core.
  config.backend = 'process'
  config.num_workers = 0
  # With backend 'ray': '' starts a local Ray instance; an address such as
  # 'auto' or 'ray://host:10001' joins a running cluster.
  config.ray_address = ''
  # A terrain curriculum (`curriculum`), off: the paper trains without one.
  config.curriculum = curriculum_lib.default_config()
  return config


_TOP_LEVEL = (
  'ars',
  'terrain_schedule',
  'seed',
  'backend',
  'num_workers',
  'ray_address',
)

# Settings a resumed run may change without changing what it computes.
RESUMABLE_CHANGES = (
  'ars.num_epochs',
  'backend',
  'num_workers',
  'ray_address',
  'env.batch_size',
)


def _fail(field: str, requirement: str, value) -> None:
  raise ValueError(f'config.{field} must be {requirement}, got {value!r}.')


def _positive_int(config, field: str) -> None:
  value = config
  for part in field.split('.'):
    value = value[part]
  if isinstance(value, bool) or not isinstance(value, int) or value < 1:
    _fail(field, 'a positive integer', value)


def _positive_number(config, field: str, allow_zero: bool = False) -> None:
  value = config
  for part in field.split('.'):
    value = value[part]
  ok = (
    not isinstance(value, bool)
    and isinstance(value, (int, float))
    and math.isfinite(value)
    and (value >= 0 if allow_zero else value > 0)
  )
  if not ok:
    _fail(
      field,
      'a non-negative number' if allow_zero else 'a positive number',
      value,
    )


def validate_config(config: ml_collections.ConfigDict) -> None:
  """Raises ValueError naming the first broken ARS field and what is allowed.

  The environment's own settings are checked by whoever builds it.
  """
  from rat_suite.ars import backends  # pylint: disable=g-import-not-at-top
  from rat_suite.ars import update  # pylint: disable=g-import-not-at-top
  from rat_suite.common import seeding  # pylint: disable=g-import-not-at-top

  missing = [name for name in _TOP_LEVEL if name not in config]
  if missing:
    raise ValueError(
      f'config lacks {missing}; start from rat_suite.ars.config.ars_config().'
    )
  for field in (
    'ars.num_epochs',
    'ars.num_directions',
    'ars.top_directions',
    'ars.validation_episodes',
  ):
    _positive_int(config, field)
  if config.ars.top_directions > config.ars.num_directions:
    _fail(
      'ars.top_directions',
      f'at most ars.num_directions ({config.ars.num_directions})',
      config.ars.top_directions,
    )
  for field in ('ars.step_size', 'ars.noise'):
    _positive_number(config, field)
  _positive_number(config, 'ars.std_floor', allow_zero=True)
  if config.ars.step_along not in update.STEP_ALONG_CHOICES:
    _fail(
      'ars.step_along',
      f'one of {", ".join(update.STEP_ALONG_CHOICES)}',
      config.ars.step_along,
    )
  if config.ars.get('reward_std') not in update.REWARD_STD_CHOICES:
    _fail(
      'ars.reward_std',
      f'one of {", ".join(update.REWARD_STD_CHOICES)}',
      config.ars.get('reward_std'),
    )
  if config.terrain_schedule not in seeding.TERRAIN_SCHEDULES:
    _fail(
      'terrain_schedule',
      f'one of {", ".join(seeding.TERRAIN_SCHEDULES)}',
      config.terrain_schedule,
    )
  if config.backend not in backends.BACKENDS:
    _fail('backend', f'one of {", ".join(backends.BACKENDS)}', config.backend)
  if (
    isinstance(config.num_workers, bool)
    or not isinstance(config.num_workers, int)
    or config.num_workers < 0
  ):
    _fail('num_workers', 'an integer >= 0 (0: every core)', config.num_workers)
  if (
    isinstance(config.seed, bool)
    or not isinstance(config.seed, int)
    or config.seed < 0
  ):
    _fail('seed', 'a non-negative integer', config.seed)
  curriculum_lib.Curriculum.from_config(config)  # Raises, naming the field.
