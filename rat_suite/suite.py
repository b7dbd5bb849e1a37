"""The rat_suite task factories, one per scene, registered by name.

Each factory builds a fresh rat, arena and `Locomotion` task. Keyword
arguments go to the task (`rat_suite.tasks.locomotion.Locomotion`), except
`controller`/`controller_config` (the action interface), `walker_kwargs` (the
`Rat`) and `arena_kwargs` (the scene). Names and mappings become the objects
the task takes here (`task_objects`), as dm_control's factories build what
`RunThroughCorridor` takes: `fall_rule` a name of `falls.RULES` (with
`max_tilt_deg` and `body_contact_is_fall` overriding its fields),
`randomisation` a preset name, `reward_config` a mapping of its fields.
"""

from collections.abc import Mapping
from collections.abc import Sequence
import dataclasses
import inspect
from typing import Any

import ml_collections
import numpy as np

from rat_suite import _registry
from rat_suite import environment
from rat_suite import tags
from rat_suite.arenas import floors
from rat_suite.arenas import random_prisms
from rat_suite.arenas import scenes
from rat_suite.control import interfaces
from rat_suite.tasks import falls
from rat_suite.tasks import locomotion
from rat_suite.tasks import randomisation as randomisation_lib
from rat_suite.tasks import rewards
from rat_suite.walkers import rat as rat_walker
from rat_suite.walkers import rat_constants

DEFAULT_CONTROLLER = 'bezier'

ARENA_CLASSES = {
  'flat': floors.Flat,
  'planks': scenes.Planks,
  'hills': scenes.Hills,
  'logs': scenes.Logs,
  'random': random_prisms.RandomPrisms,
}
"""The arena of each task, e.g. for its settings (`rat_suite.training`)."""


def _accepted_settings(cls: type, method: str) -> set[str]:
  """Keyword names that `cls.method` takes, following **kwargs up the MRO."""
  names = set()
  for klass in cls.__mro__:
    if method not in vars(klass):
      continue
    parameters = inspect.signature(vars(klass)[method]).parameters.values()
    names |= {
      p.name
      for p in parameters
      if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }
    if not any(p.kind == p.VAR_KEYWORD for p in parameters):
      break
  return names - {'self'}


def _check_settings(
  given: Mapping[str, Any] | None,
  cls: type,
  method: str,
  what: str,
  exclude: Sequence[str] = (),
  extra: Sequence[str] = (),
) -> dict[str, Any]:
  """`given` as a dict; ValueError naming unknown keys and the allowed ones
  (`cls.method`'s keywords, less `exclude`, plus `extra`)."""
  given = dict(given or {})
  allowed = (_accepted_settings(cls, method) - set(exclude)) | set(extra)
  unknown = sorted(set(given) - allowed)
  if unknown:
    raise ValueError(
      f'Unknown {what} {unknown}; allowed: {", ".join(sorted(allowed))}.'
    )
  return given


PARSED_SETTINGS = ('max_tilt_deg', 'body_contact_is_fall')
"""Task settings that only modify another (the fall rule) on their way in."""


def reward_config_of(
  value: rewards.RewardConfig | Mapping[str, float],
) -> rewards.RewardConfig:
  """A `RewardConfig`, or one from a mapping of its fields."""
  if isinstance(value, Mapping):
    try:
      return rewards.RewardConfig(**value)
    except TypeError:
      raise ValueError(
        f'reward_config has unknown fields {sorted(value)}; allowed: '
        + ', '.join(f.name for f in dataclasses.fields(rewards.RewardConfig))
        + '.'
      ) from None
  if not isinstance(value, rewards.RewardConfig):
    raise ValueError(
      'reward_config must be a RewardConfig or a mapping of '
      f'its fields, got {type(value).__name__}.'
    )
  return value


def fall_rule_of(
  value: str | falls.FallRule,
  max_tilt_deg: float | None = None,
  body_contact_is_fall: bool | None = None,
) -> falls.FallRule:
  """A `FallRule` by name of `falls.RULES` or as given, with the overrides."""
  if isinstance(value, str):
    if value not in falls.RULES:
      raise ValueError(
        f'Unknown fall_rule {value!r}; allowed: '
        f'{", ".join(falls.RULES)} or a falls.FallRule.'
      )
    value = falls.RULES[value]
  if not isinstance(value, falls.FallRule):
    raise ValueError(
      'fall_rule must be a name or a falls.FallRule, got '
      f'{type(value).__name__}.'
    )
  if max_tilt_deg is not None:
    value = dataclasses.replace(value, max_tilt_deg=max_tilt_deg)
  if body_contact_is_fall is not None:
    value = dataclasses.replace(value, body_contact=bool(body_contact_is_fall))
  return value


def randomisation_of(
  value: str | randomisation_lib.Randomisation,
) -> randomisation_lib.Randomisation:
  """A `Randomisation`, or the preset of that name ('off', 'sim2real')."""
  if isinstance(value, str):
    return randomisation_lib.preset(value)
  if not isinstance(value, randomisation_lib.Randomisation):
    raise ValueError(
      'randomisation must be a preset name or a Randomisation, got '
      f'{type(value).__name__}.'
    )
  return value


def task_objects(task_kwargs: Mapping[str, Any]) -> dict[str, Any]:
  """`task_kwargs` with names and mappings turned into what `Locomotion`
  takes (see the module doc); the other settings as given."""
  kwargs = dict(task_kwargs)
  overrides = {k: kwargs.pop(k) for k in PARSED_SETTINGS if k in kwargs}
  if 'fall_rule' in kwargs or overrides:
    kwargs['fall_rule'] = fall_rule_of(
      kwargs.get('fall_rule', falls.DEFAULT_RULE), **overrides
    )
  if 'randomisation' in kwargs:
    kwargs['randomisation'] = randomisation_of(kwargs['randomisation'])
  if 'reward_config' in kwargs:
    kwargs['reward_config'] = reward_config_of(kwargs['reward_config'])
  return kwargs


def _task(
  arena_class: type,
  controller: str | interfaces.ActionInterface,
  controller_config: ml_collections.ConfigDict | Mapping[str, Any] | None,
  walker_kwargs: Mapping[str, Any] | None,
  arena_kwargs: Mapping[str, Any] | None,
  task_kwargs: Mapping[str, Any],
) -> locomotion.Locomotion:
  """The rat, `arena_class` and the locomotion task, every setting checked."""
  task_kwargs = task_objects(
    _check_settings(
      task_kwargs,
      locomotion.Locomotion,
      '__init__',
      'task setting(s)',
      exclude=('walker', 'arena', 'controller'),
      extra=PARSED_SETTINGS,
    )
  )
  arena = arena_class(
    **_check_settings(
      arena_kwargs, arena_class, '_build', f'{arena_class.__name__} setting(s)'
    )
  )
  if isinstance(controller, interfaces.ActionInterface):
    if controller_config is not None:
      raise ValueError(
        'controller_config applies to a controller given by '
        'name; got an ActionInterface instance as well.'
      )
    action_interface = controller
  else:
    action_interface = interfaces.make_interface(
      controller, controller_config, geometry=rat_constants.LEG_GEOMETRY
    )
  walker = rat_walker.Rat(
    **_check_settings(
      walker_kwargs, rat_walker.Rat, '_build', 'walker setting(s)'
    )
  )
  return locomotion.Locomotion(walker, arena, action_interface, **task_kwargs)


@_registry.add(tags.PAPER_SCENE)
def flat(
  controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
  controller_config=None,
  walker_kwargs=None,
  arena_kwargs=None,
  **task_kwargs,
) -> locomotion.Locomotion:
  """Scene 1: walk on flat ground."""
  return _task(
    floors.Flat,
    controller,
    controller_config,
    walker_kwargs,
    arena_kwargs,
    task_kwargs,
  )


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def planks(
  controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
  controller_config=None,
  walker_kwargs=None,
  arena_kwargs=None,
  **task_kwargs,
) -> locomotion.Locomotion:
  """Scene 2: three boards 1 cm proud across the path."""
  return _task(
    scenes.Planks,
    controller,
    controller_config,
    walker_kwargs,
    arena_kwargs,
    task_kwargs,
  )


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def hills(
  controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
  controller_config=None,
  walker_kwargs=None,
  arena_kwargs=None,
  **task_kwargs,
) -> locomotion.Locomotion:
  """Scene 3: two 10 degree ridges with crests 7 cm high."""
  return _task(
    scenes.Hills,
    controller,
    controller_config,
    walker_kwargs,
    arena_kwargs,
    task_kwargs,
  )


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def logs(
  controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
  controller_config=None,
  walker_kwargs=None,
  arena_kwargs=None,
  **task_kwargs,
) -> locomotion.Locomotion:
  """Scene 4: buried logs across the path, 1 cm then 3 cm proud."""
  return _task(
    scenes.Logs,
    controller,
    controller_config,
    walker_kwargs,
    arena_kwargs,
    task_kwargs,
  )


@_registry.add(tags.RANDOMISED, tags.OBSTACLES)
def random(
  controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
  controller_config=None,
  walker_kwargs=None,
  arena_kwargs=None,
  **task_kwargs,
) -> locomotion.Locomotion:
  """The paper's training terrain: 10 x 45 tiles of height U(0, 1 cm),
  drawn anew at every episode from the environment's random state."""
  return _task(
    random_prisms.RandomPrisms,
    controller,
    controller_config,
    walker_kwargs,
    arena_kwargs,
    task_kwargs,
  )


# What `rat_suite` offers at its top level, once every factory is registered.
ALL = tuple(_registry.get_all_names())
"""Every task name, for `load`."""

TAGS = tuple(_registry.get_tags())
"""Every tag; `names_by_tag(tag)` lists the tasks that carry it."""


def names_by_tag(tag: str) -> tuple[str, ...]:
  """The task names carrying `tag`; ValueError for an unknown tag."""
  if tag not in TAGS:
    raise ValueError(f'Unknown tag {tag!r}; valid tags: {", ".join(TAGS)}.')
  return tuple(_registry.get_names_by_tag(tag))


def load(
  name: str,
  *,
  controller: Any = 'bezier',
  seed: int | np.random.RandomState | None = None,
  **task_kwargs: Any,
) -> environment.Environment:
  """Builds a rat_suite environment, like `dm_control.suite.load`.

  Args:
    name: A task name from `ALL`, for example 'flat' or 'random'.
    controller: The action interface: 'bezier' (the paper's 12-D Bezier
      parameters), 'rahme' (10-D), 'foot_position' (8-D) or 'joint' (8-D),
      or an `ActionInterface` instance.
    seed: Seed (or `np.random.RandomState`) of the environment's random state,
      which draws the terrain and any initial-state noise. None draws one.
    **task_kwargs: Settings of the task (the factories above), for example
      `control_timestep=0.01`, `episode_steps=1000`, `controller_config=...`,
      `arena_kwargs={'max_height': 0.02}`.

  Returns:
    A `composer.Environment` (a `dm_env.Environment`; `environment`
    says what its subclass changes: the observation updater only).

  Raises:
    ValueError: for an unknown task name or a bad setting.
  """
  if name not in ALL:
    raise ValueError(
      f'Unknown rat_suite task {name!r}; valid names: {", ".join(ALL)}.'
    )
  task = _registry.get_constructor(name)(controller=controller, **task_kwargs)
  return environment.Environment(
    task,
    random_state=seed,
    strip_singleton_obs_buffer_dim=True,
    # The task counts steps itself: the settling steps of a reset advance
    # physics time, and floating-point time would make the last step flaky.
    time_limit=float('inf'),
    # MuJoCo's own mj_step, which the fast training rollout also calls, so
    # both paths produce the same trajectory.
    legacy_step=False,
    # Terrain varies by moving geoms in the compiled model, never by
    # rewriting the MJCF: reset needs no recompile.
    recompile_mjcf_every_episode=False,
  )
