"""The ARS training configuration: defaults and validation.

The files in configs/ start from `default_config` and change a few values.

Every value can be overridden from the command line, for example
`--config.task=flat --config.ars.num_epochs=100 --config.num_workers=2`.
"""

import json

import ml_collections

from rat_suite.control import interfaces


def default_config(controller: str) -> ml_collections.ConfigDict:
  """The paper's ARS setting (Table III, Algorithm 1) for `controller`."""
  config = ml_collections.ConfigDict()
  # Where to train. 'random' is the paper's environment randomisation.
  config.task = 'random'
  config.controller = controller
  config.controller_config = interfaces.default_config(controller)
  # The environment: the paper's code acted every 2 ms for 5000 steps (10 s).
  config.env = ml_collections.ConfigDict(dict(
      episode_steps=5000,
      control_timestep=0.002,
      include_phases=False,
      terminate_on_fall=True,
      settle_steps=50,
  ))
  # Settings of the task's arena as a JSON object, for example
  # --config.arena_json='{"max_height": 0.02}' on 'random' (see
  # rat_suite.arenas for each scene's settings). '{}' keeps the defaults.
  config.arena_json = '{}'
  # Settings of the rat (rat_suite.walkers.Rat) as a JSON object, for example
  # --config.walker_json='{"servo_max_speed": 6.5}'. Evaluation reuses them.
  config.walker_json = '{}'
  # Eq. 7, Table III.
  config.reward = ml_collections.ConfigDict(dict(
      velocity_weight=4.0, velocity_threshold=0.35, overspeed_penalty=0.1))
  # ARS v2-top, Table III and the paper's code.
  config.ars = ml_collections.ConfigDict(dict(
      num_epochs=500,
      num_directions=16,      # N
      top_directions=10,      # b
      step_size=0.03,         # alpha
      noise=0.05,             # sigma of the exploration noise
      step_along='unit',      # 'unit' (Mania et al.) or 'perturbation' (Eq. 4)
      std_floor=1e-7,         # normaliser: smaller stds are treated as 1
  ))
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
  return config


_TOP_LEVEL = ('task', 'controller', 'controller_config', 'env', 'arena_json',
              'walker_json', 'reward', 'ars', 'terrain_schedule', 'seed',
              'backend', 'num_workers', 'ray_address')

# Settings a resumed run may change without changing what it computes.
RESUMABLE_CHANGES = ('ars.num_epochs', 'backend', 'num_workers',
                     'ray_address')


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
  ok = (not isinstance(value, bool) and isinstance(value, (int, float)) and
        value == value and abs(value) != float('inf') and
        (value >= 0 if allow_zero else value > 0))
  if not ok:
    _fail(field, 'a non-negative number' if allow_zero else
          'a positive number', value)


def validate_config(config: ml_collections.ConfigDict) -> None:
  """Raises ValueError naming the first broken field and what is allowed.

  The task and controller names and the controller's own settings are
  checked when the environment is built (`rat_suite.load`).
  """
  # Imported here: rat_suite imports this package's modules.
  import rat_suite  # pylint: disable=g-import-not-at-top
  from rat_suite.ars import backends  # pylint: disable=g-import-not-at-top
  from rat_suite.ars import seeding  # pylint: disable=g-import-not-at-top
  from rat_suite.ars import update  # pylint: disable=g-import-not-at-top

  missing = [name for name in _TOP_LEVEL if name not in config]
  if missing:
    raise ValueError(f'config lacks {missing}; start from '
                     'rat_suite.ars.config.default_config(controller).')
  if config.task not in rat_suite.ALL:
    _fail('task', f'one of {", ".join(rat_suite.ALL)}', config.task)
  if config.controller not in interfaces.INTERFACE_NAMES:
    _fail('controller', f'one of {", ".join(interfaces.INTERFACE_NAMES)}',
          config.controller)
  json_settings(config.arena_json, 'arena_json')
  json_settings(config.walker_json, 'walker_json')
  foreign = sorted(set(config.controller_config.keys()) -
                   set(interfaces.default_config(config.controller).keys()))
  if foreign:
    raise ValueError(
        f'config.controller_config holds {foreign}, which the '
        f'{config.controller!r} controller does not take: it is the config of '
        f'another controller. Start from configs/ars_{config.controller}.py '
        f"(or rat_suite.ars.config.default_config('{config.controller}')).")
  for field in ('ars.num_epochs', 'ars.num_directions', 'ars.top_directions',
                'env.episode_steps'):
    _positive_int(config, field)
  if config.ars.top_directions > config.ars.num_directions:
    _fail('ars.top_directions',
          f'at most ars.num_directions ({config.ars.num_directions})',
          config.ars.top_directions)
  for field in ('ars.step_size', 'ars.noise', 'env.control_timestep'):
    _positive_number(config, field)
  _positive_number(config, 'ars.std_floor', allow_zero=True)
  if config.ars.step_along not in update.STEP_ALONG_CHOICES:
    _fail('ars.step_along', f'one of {", ".join(update.STEP_ALONG_CHOICES)}',
          config.ars.step_along)
  if config.terrain_schedule not in seeding.TERRAIN_SCHEDULES:
    _fail('terrain_schedule', f'one of {", ".join(seeding.TERRAIN_SCHEDULES)}',
          config.terrain_schedule)
  if config.backend not in backends.BACKENDS:
    _fail('backend', f'one of {", ".join(backends.BACKENDS)}', config.backend)
  if (isinstance(config.num_workers, bool) or
      not isinstance(config.num_workers, int) or config.num_workers < 0):
    _fail('num_workers', 'an integer >= 0 (0: every core)', config.num_workers)
  if (isinstance(config.seed, bool) or not isinstance(config.seed, int) or
      config.seed < 0):
    _fail('seed', 'a non-negative integer', config.seed)


def json_settings(text: str, field: str) -> dict:
  """A JSON-object setting as a dict; ValueError naming `field` otherwise."""
  try:
    settings = json.loads(text)
  except (TypeError, json.JSONDecodeError) as error:
    raise ValueError(f'config.{field} must be a JSON object, got {text!r} '
                     f'({error}).') from None
  if not isinstance(settings, dict):
    _fail(field, 'a JSON object such as {"name": 0.02}', text)
  return settings


def env_config(config: ml_collections.ConfigDict):
  """The `backends.EnvConfig` that workers build their environment from."""
  from rat_suite.ars import backends  # pylint: disable=g-import-not-at-top
  from rat_suite.tasks import rewards  # pylint: disable=g-import-not-at-top

  task_kwargs = dict(config.env.to_dict())
  task_kwargs['reward_config'] = rewards.RewardConfig(**config.reward.to_dict())
  task_kwargs['arena_kwargs'] = json_settings(config.arena_json, 'arena_json')
  task_kwargs['walker_kwargs'] = json_settings(config.walker_json,
                                               'walker_json')
  return backends.EnvConfig(
      task=config.task, controller=config.controller,
      controller_config=config.controller_config.to_dict(),
      task_kwargs=task_kwargs)
