"""The rat_suite task factories, one per scene, registered by name.

Each factory builds a fresh rat, arena and `Locomotion` task. Keyword
arguments go to the task (`rat_suite.tasks.locomotion.Locomotion`), except
`controller`/`controller_config` (the action interface), `walker_kwargs` (the
`Rat`) and `arena_kwargs` (the scene).
"""

from collections.abc import Mapping
from collections.abc import Sequence
import inspect
from typing import Any

import ml_collections

from rat_suite import _registry
from rat_suite import tags
from rat_suite.arenas import floors
from rat_suite.arenas import random_prisms
from rat_suite.arenas import scenes
from rat_suite.control import interfaces
from rat_suite.tasks import locomotion
from rat_suite.walkers import rat as rat_walker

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
) -> dict[str, Any]:
  """`given` as a dict; ValueError naming unknown keys and the allowed ones."""
  given = dict(given or {})
  allowed = _accepted_settings(cls, method) - set(exclude)
  unknown = sorted(set(given) - allowed)
  if unknown:
    raise ValueError(
      f'Unknown {what} {unknown}; allowed: {", ".join(sorted(allowed))}.'
    )
  return given


def _task(
  arena_class: type,
  controller: str | interfaces.ActionInterface,
  controller_config: ml_collections.ConfigDict | Mapping[str, Any] | None,
  walker_kwargs: Mapping[str, Any] | None,
  arena_kwargs: Mapping[str, Any] | None,
  task_kwargs: Mapping[str, Any],
) -> locomotion.Locomotion:
  """The rat, `arena_class` and the locomotion task, every setting checked."""
  task_kwargs = _check_settings(
    task_kwargs,
    locomotion.Locomotion,
    '__init__',
    'task setting(s)',
    exclude=('walker', 'arena', 'controller'),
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
    action_interface = interfaces.make_interface(controller, controller_config)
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
