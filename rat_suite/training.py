"""The rat's ARS training: its config, and the hooks that hand it to ARS.

`rat_suite.ars` knows no rat; this module says what the rat is to it: a
batched environment (`rat_suite.batched`) built in each worker from a
picklable factory, the flat Eq. 6 state, reset on given terrain seeds, and
the advance distance that ranks the best policy.

Config (ml_collections), as the files in configs/ build it:

  task, controller, controller_config   the scene and the action interface
  env.*      the task's settings (episode_steps, control_timestep, ...) and
             env.batch_size (rats per worker batch; 0: a worker's whole share
             of an epoch in one batch)
  arena.*    the scene's settings, e.g. --config.arena.max_height=0.02
  walker.*   the rat's settings, e.g. --config.walker.servo_max_speed=6.5
  reward.*   Eq. 7's weights
  ars.*, seed, terrain_schedule, backend, num_workers, ray_address: ARS's
             own (`rat_suite.ars.config`).
"""

from collections.abc import Callable
import dataclasses
import inspect
import math
from typing import Any

import ml_collections
from ml_collections import config_dict
import numpy as np

from rat_suite import twin
from rat_suite.ars import config as ars_config_lib
from rat_suite.ars import rollouts
from rat_suite.ars import trainer
from rat_suite.common import run_files
from rat_suite.control import interfaces
from rat_suite.tasks import layout
from rat_suite.tasks import rewards


def _arena_classes() -> dict[str, Any]:
  from rat_suite import suite  # pylint: disable=g-import-not-at-top

  return dict(suite.ARENA_CLASSES)


def _settings_of(cls: type, method: str = '_build') -> dict[str, Any]:
  """Keyword settings and defaults of `cls.method`, following **kwargs up."""
  settings = {}
  for klass in cls.__mro__:
    if method not in vars(klass):
      continue
    parameters = inspect.signature(vars(klass)[method]).parameters.values()
    for p in parameters:
      if (
        p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        and p.name not in ('self', 'name')
        and p.name not in settings
      ):
        settings[p.name] = p.default
    if not any(p.kind == p.VAR_KEYWORD for p in parameters):
      break
  return settings


def _as_config_value(value):
  # ConfigDict types each field by its default; an optional number defaults
  # to a typed placeholder so that --config.x=1.5 still parses.
  if value is None:
    return config_dict.placeholder(float)
  if isinstance(value, tuple):
    return list(value)
  return value


def arena_defaults(task: str) -> ml_collections.ConfigDict:
  """The settings of `task`'s arena at their defaults."""
  classes = _arena_classes()
  if task not in classes:
    raise ValueError(f'Unknown task {task!r}; valid: {", ".join(classes)}.')
  return ml_collections.ConfigDict(
    {k: _as_config_value(v) for k, v in _settings_of(classes[task]).items()}
  )


def walker_defaults() -> ml_collections.ConfigDict:
  """The rat's settings at their defaults."""
  from rat_suite.walkers import rat  # pylint: disable=g-import-not-at-top

  return ml_collections.ConfigDict(
    {k: _as_config_value(v) for k, v in _settings_of(rat.Rat).items()}
  )


# Runs trained before these settings existed computed with these values.
run_files.register_added_setting('env.action_filter', 0.0)
run_files.register_added_setting('arena.max_proud_height', None)
run_files.register_added_setting('controller_config.stance_depth_scale', 1.0)


CURRICULUM_LEVELS = (0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04)
"""The terrain curriculum's obstacle heights, metres, easiest first: on
'logs' the four tall logs' proud height (the paper's 3 cm is level 4), on
'random' the prisms' h_max (the paper's 1 cm is level 0)."""

CURRICULUM_FINE_LEVELS = tuple(round(0.01 + 0.0025 * i, 4) for i in range(13))
"""The same heights in steps of 0.25 cm (a lever of issue 33)."""

CURRICULUM_PASS_DISTANCE = 1.33
"""A training rollout passes its level when it advances this far in its
episode: on 'logs', all four feet past the last 3 cm log (docs/results.md);
on 'random', as far."""


def curriculum_settings() -> tuple[tuple[str, Any], ...]:
  """The curriculum of `configs/ars_bezier_curriculum.py` and the
  campaign's 'ours_curriculum', as ('a.b', value) settings."""
  return (
    ('curriculum.enabled', True),
    ('curriculum.levels', CURRICULUM_LEVELS),
    ('curriculum.pass_metric', CURRICULUM_PASS_DISTANCE),
  )


def default_config(
  controller: str, task: str = 'random'
) -> ml_collections.ConfigDict:
  """The paper's setting (Table III, Algorithm 1) for `controller` on `task`."""
  config = ars_config_lib.ars_config()
  config.task = task
  config.controller = controller
  config.controller_config = interfaces.default_config(controller)
  # The paper's code acted every 2 ms for 5000 steps (10 s).
  config.env = ml_collections.ConfigDict(
    dict(
      episode_steps=5000,
      control_timestep=0.002,
      include_phases=False,
      # Algorithm 1 runs all M steps: a fall does not end a training episode
      # (evaluation still reports it, by the same rule).
      terminate_on_fall=False,
      settle_steps=50,
      # 'tipped_or_stuck' (tipped past 60 deg, or the torso below 3 cm for
      # 1 s) or 'body_contact' (any trunk or head contact, for comparison).
      fall_rule='tipped_or_stuck',
      # 'off' or 'sim2real' (masses, friction, servos, sensor noise).
      randomisation='off',
      # Servo command pulses every this many steps, acted on this late.
      command_period_steps=1,
      latency_steps=0,
      # Rahme et al.'s action filter: the previous command's weight (theirs
      # 0.7); 0 passes the action through.
      action_filter=0.0,
      batch_size=0,
    )
  )
  config.arena = arena_defaults(task)
  config.walker = walker_defaults()
  config.reward = ml_collections.ConfigDict(
    dict(velocity_weight=4.0, velocity_threshold=0.35, overspeed_penalty=0.1)
  )
  return config


def _changed(
  settings: ml_collections.ConfigDict, defaults: ml_collections.ConfigDict
) -> dict[str, Any]:
  out = {}
  for key, value in settings.items():
    if key not in defaults or value != defaults[key]:
      out[key] = tuple(value) if isinstance(value, list) else value
  return out


def arena_settings(config: ml_collections.ConfigDict) -> dict[str, Any]:
  """The arena settings that differ from `config.task`'s defaults.

  A config made for one scene may be pointed at another with
  --config.task: settings it left at another scene's defaults are dropped;
  a changed setting the scene does not take is an error.
  """
  classes = _arena_classes()
  own = arena_defaults(config.task)
  changed = _changed(config.arena, own)
  foreign = {}
  for key, value in changed.items():
    if key in own:
      continue
    other_defaults = [
      _settings_of(cls).get(key, object()) for cls in classes.values()
    ]
    if not any(
      value == (tuple(d) if isinstance(d, list) else d) for d in other_defaults
    ):
      foreign[key] = value
  if foreign:
    raise ValueError(
      f'config.arena sets {foreign}, which the {config.task!r} arena does '
      f'not take; its settings: {", ".join(sorted(own))}.'
    )
  return {k: v for k, v in changed.items() if k in own}


def walker_settings(config: ml_collections.ConfigDict) -> dict[str, Any]:
  """The rat's settings that differ from its defaults."""
  defaults = walker_defaults()
  unknown = sorted(set(config.walker.keys()) - set(defaults.keys()))
  if unknown:
    raise ValueError(
      f'config.walker has unknown settings {unknown}; '
      f'allowed: {", ".join(sorted(defaults))}.'
    )
  return {
    k: v for k, v in _changed(config.walker, defaults).items() if v is not None
  }


def rat_task_kwargs(config) -> dict[str, Any]:
  """The task, reward and rat settings of a config (a ConfigDict or the
  dict a checkpoint saved), without the arena's: what evaluation carries
  from a training run to every scene, each at its own arena defaults."""
  config = ml_collections.ConfigDict(dict(config))
  kwargs = {k: v for k, v in config.env.to_dict().items() if k != 'batch_size'}
  kwargs['reward_config'] = rewards.RewardConfig(**config.reward.to_dict())
  kwargs['walker_kwargs'] = walker_settings(config)
  return kwargs


def controller_settings(config) -> tuple[str, dict[str, Any]]:
  """(controller, controller_config) of a run's config (ARS's or PPO's, a
  ConfigDict or the dict a checkpoint saved): the interface a trained
  policy drives."""
  return str(config['controller']), dict(config['controller_config'])


def normalizer_std_floor(config) -> float:
  """The std floor an ARS run's policy normalises its states with."""
  return float(config['ars']['std_floor'])


def training_arena_settings(
  config: ml_collections.ConfigDict,
) -> dict[str, Any]:
  """The arena settings training builds with: `arena_settings`, and with a
  curriculum the arena's obstacle-height limit raised to its top level
  where the config leaves it lower (`RatArena.OBSTACLE_HEIGHT_LIMIT_SETTING`),
  so that every level fits. Evaluation builds each scene at its defaults."""
  from rat_suite.ars import curriculum as curriculum_lib  # pylint: disable=g-import-not-at-top

  settings = arena_settings(config)
  curriculum = curriculum_lib.Curriculum.from_config(config)
  if curriculum is None:
    return settings
  arena_class = _arena_classes()[config.task]
  name = arena_class.OBSTACLE_HEIGHT_LIMIT_SETTING
  if name is None:
    raise ValueError(
      f'config.curriculum is on, but the {config.task!r} arena has no '
      "obstacle height to raise (scenes that take one: 'logs', 'random')."
    )
  # The arena's own limit (its built obstacles) unless the top level is
  # higher: a cheap MJCF build, nothing compiled.
  if arena_class(**settings).obstacle_height_limit < max(curriculum.levels):
    settings[name] = max(curriculum.levels)
  return settings


def task_kwargs(config: ml_collections.ConfigDict) -> dict[str, Any]:
  """Keyword arguments of `rat_suite.load` for the config's task."""
  return dict(
    rat_task_kwargs(config), arena_kwargs=training_arena_settings(config)
  )


@dataclasses.dataclass(frozen=True)
class RatEnvFactory:
  """A picklable recipe for a batched rat environment (one per worker)."""

  task: str
  controller: str
  controller_config: dict[str, Any]
  task_kwargs: dict[str, Any]
  batch_size: int
  record_gait: bool = False

  def make_single(self):
    import rat_suite  # pylint: disable=g-import-not-at-top

    return rat_suite.load(
      self.task,
      controller=self.controller,
      controller_config=self.controller_config or None,
      **self.task_kwargs,
    )

  def __call__(self):
    from rat_suite import batched  # pylint: disable=g-import-not-at-top

    return batched.BatchedLocomotion(
      self.make_single, self.batch_size, record_gait=self.record_gait
    )


def reset_rats(env, env_ids: np.ndarray, seeds) -> Any:
  """The seeding hook: rats `env_ids` start episodes on `seeds`' terrains."""
  return env.reset(env_id=env_ids, seeds=list(seeds))


def reset_rats_at_levels(env, env_ids: np.ndarray, seeds, levels) -> Any:
  """The curriculum hook: as `reset_rats`, each rat's episode with the
  scene's tallest obstacles at its level's height (metres; None: as
  designed; `Locomotion.obstacle_height`)."""
  return env.reset(
    env_id=env_ids, seeds=list(seeds), obstacle_heights=list(levels)
  )


def advance_distance(env, env_id: int) -> float:
  """The ranking metric: the rat's advance along the goal (metres)."""
  return env.episode_metrics(env_id).advance_distance


def hooks_for(
  factory: RatEnvFactory, include_phases: bool
) -> rollouts.EnvironmentHooks:
  import functools  # pylint: disable=g-import-not-at-top

  return rollouts.EnvironmentHooks(
    make_env=factory,
    flatten=functools.partial(layout.flat_state, include_phases=include_phases),
    reset_with_seeds=reset_rats,
    episode_metric=advance_distance,
    fingerprint=twin.fingerprint_of_env,
    reset_with_levels=reset_rats_at_levels,
  )


def batch_size_for(config: ml_collections.ConfigDict) -> int:
  """Rats per batch: config.env.batch_size, or one worker's epoch share."""
  if config.env.batch_size:
    return int(config.env.batch_size)
  from rat_suite.ars import backends  # pylint: disable=g-import-not-at-top

  workers = (
    1
    if config.backend == 'serial'
    else config.num_workers or backends.default_num_workers()
  )
  rollouts_per_epoch = 2 * config.ars.num_directions + 1
  return math.ceil(rollouts_per_epoch / workers)


def validate_config(config: ml_collections.ConfigDict) -> None:
  """Raises ValueError naming the first broken field and what is allowed."""
  import rat_suite  # pylint: disable=g-import-not-at-top

  ars_config_lib.validate_config(config)
  for name in (
    'task',
    'controller',
    'controller_config',
    'env',
    'arena',
    'walker',
    'reward',
  ):
    if name not in config:
      raise ValueError(
        f'config lacks {name!r}; start from '
        'rat_suite.training.default_config(controller).'
      )
  if config.task not in rat_suite.ALL:
    raise ValueError(
      f'config.task must be one of {", ".join(rat_suite.ALL)}, '
      f'got {config.task!r}.'
    )
  if config.controller not in interfaces.INTERFACE_NAMES:
    raise ValueError(
      'config.controller must be one of '
      f'{", ".join(interfaces.INTERFACE_NAMES)}, got '
      f'{config.controller!r}.'
    )
  foreign = sorted(
    set(config.controller_config.keys())
    - set(interfaces.default_config(config.controller).keys())
  )
  if foreign:
    raise ValueError(
      f'config.controller_config holds {foreign}, which the '
      f'{config.controller!r} controller does not take: it is the config of '
      f'another controller. Start from configs/ars_{config.controller}.py.'
    )
  batch = config.env.batch_size
  if isinstance(batch, bool) or not isinstance(batch, int) or batch < 0:
    raise ValueError(
      'config.env.batch_size must be an integer >= 0 (0: a '
      f"worker's share of an epoch), got {batch!r}."
    )
  arena_settings(config)
  walker_settings(config)
  _check_curriculum(config)


def _check_curriculum(config: ml_collections.ConfigDict) -> None:
  """A curriculum's levels are obstacle heights the task's arena takes."""
  from rat_suite.ars import curriculum as curriculum_lib  # pylint: disable=g-import-not-at-top

  curriculum = curriculum_lib.Curriculum.from_config(config)
  if curriculum is None:
    return
  arena = _arena_classes()[config.task](**training_arena_settings(config))
  limit = arena.obstacle_height_limit
  if min(curriculum.levels) < 0 or max(curriculum.levels) > limit + 1e-12:
    raise ValueError(
      f'config.curriculum.levels must be obstacle heights in [0, {limit:g}] '
      f'm, what the {config.task!r} arena can build, got '
      f'{curriculum.levels!r}.'
    )


def make_hooks(
  config: ml_collections.ConfigDict, batch_size: int | None = None
) -> rollouts.EnvironmentHooks:
  """The ARS hooks of the config's environment."""
  factory = RatEnvFactory(
    task=config.task,
    controller=config.controller,
    controller_config=config.controller_config.to_dict(),
    task_kwargs=task_kwargs(config),
    batch_size=batch_size or batch_size_for(config),
  )
  return hooks_for(factory, config.env.include_phases)


def train(
  config: ml_collections.ConfigDict,
  workdir: str,
  *,
  log: Callable[[str], None] = print,
  **kwargs,
):
  """Validates the rat config and trains it with `rat_suite.ars.trainer`."""
  validate_config(config)
  return trainer.train(config, workdir, make_hooks(config), log=log, **kwargs)
