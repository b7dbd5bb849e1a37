"""The twin fingerprint: one string for everything that makes the physics.

A training run's results hold only for the twin it ran on. The fingerprint
is a SHA-256 over what decides the dynamics of a rat_suite task:

- the MuJoCo and dm_control versions (another release changes the physics in
  its last bits);
- the rat's MJCF as the walker built it (bodies, masses, joints, servos,
  gear trains, sensors: every walker setting lands here);
- the model's options (timestep, integrator, solver) and the physics and
  control timesteps;
- the task's dynamics settings: servo timing (command period, latency), the
  fall rule, the randomisation, the action filter;
- `TWIN_REVISION`, raised by hand when code changes what a step computes
  without changing any of the above (the golden-run test,
  `tests/test_golden_run.py`, fails until it is raised or the change undone).

Not in it: the terrain, the controller and the training settings, which a run's
own config pins (a resume under another config is refused on its own).
Every checkpoint and result file stores the fingerprint; a resume under
another one is refused with both named (`common.run_files.check_same_twin`).
"""

from collections.abc import Mapping
import hashlib
import importlib.metadata
import json
import re
from typing import Any

import mujoco

TWIN_REVISION = 2
"""1: the twin of the short-protocol results (no gear train); 2: the servo's
gear train resists back-driving (docs/twin.md)."""

_ADDRESS = re.compile(r' at 0x[0-9a-fA-F]+')


def _stable_repr(value: Any) -> str:
  """repr without object addresses, which differ from process to process."""
  return _ADDRESS.sub('', repr(value))


def twin_description(task) -> dict[str, Any]:
  """What the fingerprint hashes, as a JSON-able dict (for messages and
  debugging): see the module doc. `task` is a `Locomotion` task."""
  root = task.root_entity.mjcf_model
  return {
    'twin_revision': TWIN_REVISION,
    'mujoco': mujoco.__version__,
    'dm_control': importlib.metadata.version('dm-control'),
    'walker_mjcf': task.walker.mjcf_model.to_xml_string(precision=17),
    'option': root.option.to_xml_string(precision=17),
    'physics_timestep': float(task.physics_timestep),
    'control_timestep': float(task.control_timestep),
    'dynamics': {
      name: _stable_repr(value)
      for name, value in sorted(task.dynamics_settings().items())
    },
  }


def fingerprint_of_description(description: Mapping[str, Any]) -> str:
  """'twin-' and the first 16 hex digits of the SHA-256 of `description`."""
  text = json.dumps(description, sort_keys=True, separators=(',', ':'))
  return 'twin-' + hashlib.sha256(text.encode()).hexdigest()[:16]


def fingerprint(task) -> str:
  """The twin fingerprint of a `Locomotion` task (see the module doc)."""
  return fingerprint_of_description(twin_description(task))


def fingerprint_of_env(env) -> str:
  """The fingerprint of a rat_suite environment: `rat_suite.load`'s composer
  environment or a `BatchedLocomotion` (anything with a `.task`)."""
  return fingerprint(env.task)
