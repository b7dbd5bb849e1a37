"""rat_suite: a dm_control task suite that teaches a small rat robot to walk.

    import rat_suite
    env = rat_suite.load('random', seed=0)   # a dm_env.Environment
    time_step = env.reset()

`ALL` lists the task names; `TAGS` and `names_by_tag` group them.

The names below are resolved on first use (PEP 562): `import rat_suite`
alone imports neither dm_control nor MuJoCo, so a script (`python -m
rat_suite.scripts.train`) can set its signal handlers before those slow
imports run, and a Ctrl-C while it starts stops it in one line.
"""

import importlib
import importlib.util
import os
from typing import TYPE_CHECKING, Any

# With no display and no MUJOCO_GL, dm_control tries GLFW first and prints a
# GLFWError at import; headless rendering is EGL's job, so choose it here,
# before anything can import dm_control.
if 'MUJOCO_GL' not in os.environ and not os.environ.get('DISPLAY'):
  os.environ['MUJOCO_GL'] = 'egl'

if TYPE_CHECKING:
  from rat_suite import environment
  from rat_suite.suite import ALL
  from rat_suite.suite import TAGS
  from rat_suite.suite import load
  from rat_suite.suite import names_by_tag
  from rat_suite.tasks.layout import STATE_OBSERVABLES
  from rat_suite.tasks.layout import flat_state
  from rat_suite.tasks.layout import state_size

# Public name -> the module that defines it.
_LAZY = {
  'ALL': 'rat_suite.suite',
  'TAGS': 'rat_suite.suite',
  'load': 'rat_suite.suite',
  'names_by_tag': 'rat_suite.suite',
  'STATE_OBSERVABLES': 'rat_suite.tasks.layout',
  'flat_state': 'rat_suite.tasks.layout',
  'state_size': 'rat_suite.tasks.layout',
}

__all__ = [  # noqa: RUF022  (as listed above)
  'ALL',
  'TAGS',
  'load',
  'names_by_tag',
  'STATE_OBSERVABLES',
  'flat_state',
  'state_size',
  'environment',
]


def __getattr__(name: str) -> Any:
  if name in _LAZY:
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value  # Later uses skip this function.
    return value
  # A subpackage or module (`rat_suite.environment`, `rat_suite.assets`),
  # as if the package had imported it: importing it binds it here.
  if not name.startswith('_') and importlib.util.find_spec(
    f'{__name__}.{name}'
  ):
    return importlib.import_module(f'{__name__}.{name}')
  raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def __dir__() -> list[str]:
  return sorted({*globals(), *__all__})
