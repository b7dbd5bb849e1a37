"""The rat_suite task factories, one per scene, registered by name.

Each factory builds a fresh rat, arena and `Locomotion` task. Keyword
arguments go to the task (`rat_suite.tasks.locomotion.Locomotion`), except
`controller`/`controller_config` (the action interface), `walker_kwargs` (the
`Rat`) and `arena_kwargs` (the scene).
"""

from typing import Any, Mapping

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


def _task(arena: floors.RatArena,
          controller: str | interfaces.ActionInterface,
          controller_config: ml_collections.ConfigDict | Mapping[str, Any] | None,
          walker_kwargs: Mapping[str, Any] | None,
          task_kwargs: Mapping[str, Any]) -> locomotion.Locomotion:
  if isinstance(controller, interfaces.ActionInterface):
    if controller_config is not None:
      raise ValueError('controller_config applies to a controller given by '
                       'name; got an ActionInterface instance as well.')
    action_interface = controller
  else:
    action_interface = interfaces.make_interface(controller, controller_config)
  walker = rat_walker.Rat(**dict(walker_kwargs or {}))
  return locomotion.Locomotion(walker, arena, action_interface, **task_kwargs)


@_registry.add(tags.PAPER_SCENE)
def flat(controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
         controller_config=None, walker_kwargs=None, arena_kwargs=None,
         **task_kwargs) -> locomotion.Locomotion:
  """Scene 1: walk on flat ground."""
  arena = floors.Flat(**dict(arena_kwargs or {}))
  return _task(arena, controller, controller_config, walker_kwargs,
               task_kwargs)


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def planks(controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
           controller_config=None, walker_kwargs=None, arena_kwargs=None,
           **task_kwargs) -> locomotion.Locomotion:
  """Scene 2: three boards 1 cm proud across the path."""
  arena = scenes.Planks(**dict(arena_kwargs or {}))
  return _task(arena, controller, controller_config, walker_kwargs,
               task_kwargs)


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def hills(controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
          controller_config=None, walker_kwargs=None, arena_kwargs=None,
          **task_kwargs) -> locomotion.Locomotion:
  """Scene 3: two 10 degree ridges with crests 7 cm high."""
  arena = scenes.Hills(**dict(arena_kwargs or {}))
  return _task(arena, controller, controller_config, walker_kwargs,
               task_kwargs)


@_registry.add(tags.PAPER_SCENE, tags.OBSTACLES)
def logs(controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
         controller_config=None, walker_kwargs=None, arena_kwargs=None,
         **task_kwargs) -> locomotion.Locomotion:
  """Scene 4: buried logs across the path, 1 cm then 3 cm proud."""
  arena = scenes.Logs(**dict(arena_kwargs or {}))
  return _task(arena, controller, controller_config, walker_kwargs,
               task_kwargs)


@_registry.add(tags.RANDOMISED, tags.OBSTACLES)
def random(controller: str | interfaces.ActionInterface = DEFAULT_CONTROLLER,
           controller_config=None, walker_kwargs=None, arena_kwargs=None,
           **task_kwargs) -> locomotion.Locomotion:
  """The paper's training terrain: 10 x 45 tiles of height U(0, 1 cm),
  drawn anew at every episode from the environment's random state."""
  arena = random_prisms.RandomPrisms(**dict(arena_kwargs or {}))
  return _task(arena, controller, controller_config, walker_kwargs,
               task_kwargs)
