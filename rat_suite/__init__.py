"""rat_suite: a dm_control task suite that teaches a small rat robot to walk.

    import rat_suite
    env = rat_suite.load('random', seed=0)   # a dm_env.Environment
    time_step = env.reset()

`ALL` lists the task names; `TAGS` and `names_by_tag` group them.
"""

import os
from typing import Any

# With no display and no MUJOCO_GL, dm_control tries GLFW first and prints a
# GLFWError at import; headless rendering is EGL's job, so choose it here.
if 'MUJOCO_GL' not in os.environ and not os.environ.get('DISPLAY'):
  os.environ['MUJOCO_GL'] = 'egl'

# pylint: disable=g-import-not-at-top,wrong-import-position
from dm_control import composer
import numpy as np

from rat_suite import _registry
from rat_suite import environment
from rat_suite import suite as _suite  # Registers the factories.
from rat_suite import tags
from rat_suite.tasks.locomotion import STATE_OBSERVABLES
from rat_suite.tasks.locomotion import flat_state
from rat_suite.tasks.locomotion import state_size

del _suite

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
    **task_kwargs: Settings of the task (see `rat_suite.suite`), for example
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
