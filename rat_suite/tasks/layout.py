"""The layouts of the locomotion task's numbers: the state and the reading.

One table each, read by every path: the composer task's observables, the
step rule's flat state and the batched environment's observations follow
`STATE_LAYOUT`; the step rule's sensor gather follows `READING_LAYOUT`.
"""

from collections.abc import Mapping
from collections.abc import Sequence
import dataclasses

import numpy as np

STATE_LAYOUT: tuple[tuple[str, int | None], ...] = (
  ('prev_action', None),  # The action's size.
  ('prev_reward', 1),
  ('rat/sensors_world_linvel', 3),
  ('rat/sensors_gyro', 3),
  ('rat/sensors_framequat', 4),
  ('rat/sensors_foot_touch', 4),
)
"""The paper's state (Eq. 6), in order: observable name and size. 12 + 1 + 3 +
3 + 4 + 4 = 27 values with the 12-D Bezier action. The one table of the
layout: the observables, the flat state and the batched environment's
observations all follow it."""

PHASE_OBSERVABLE = 'leg_phases'
"""The 4 leg phases, which the paper's code also fed the policy (31 values)."""

NUM_PHASES = 4

STATE_OBSERVABLES = tuple(name for name, _ in STATE_LAYOUT)

READING_LAYOUT: tuple[tuple[str, int], ...] = (
  ('world_linvel', 3),
  ('gyro', 3),
  ('framequat', 4),
  ('foot_touch', 4),
  ('accelerometer', 3),
  ('torso_position', 3),
  ('torso_zaxis', 3),
  ('joint_angles', 8),
  ('joint_velocities', 8),
  ('actuator_forces', 8),
  ('foot_positions', 12),
)
"""What one sensor reading of a rat holds, in order (see `SensorIndex`)."""


def _slices(layout) -> dict[str, slice]:
  out, start = {}, 0
  for name, size in layout:
    out[name] = slice(start, start + size)
    start += size
  return out


READING = _slices(READING_LAYOUT)
"""Slices of a reading by name, e.g. `reading[:, READING['gyro']]`."""

READING_SIZE = sum(size for _, size in READING_LAYOUT)

STATE_SENSORS = slice(READING['world_linvel'].start, READING['foot_touch'].stop)
"""The state's sensor block within a reading: its first 14 values."""
SENSOR_BLOCK_SIZE = STATE_SENSORS.stop - STATE_SENSORS.start
STATE_SENSOR_OBSERVABLES = dict(
  zip(
    STATE_OBSERVABLES[2:],
    (
      READING['world_linvel'],
      READING['gyro'],
      READING['framequat'],
      READING['foot_touch'],
    ),
  )
)
"""Observable name -> its slice of the reading, and of the state's sensor
block (the block is the reading's first 14 values)."""


def state_size(action_size: int, include_phases: bool = False) -> int:
  """Length of the flat state for an action of `action_size` values."""
  # Only prev_action's size is None (the action's); the sensors' are fixed.
  sensors = sum(size for _, size in STATE_LAYOUT[1:] if size is not None)
  return action_size + sensors + (NUM_PHASES if include_phases else 0)


def state_keys(include_phases: bool) -> tuple[str, ...]:
  """Observation keys of the flat state, in order."""
  return STATE_OBSERVABLES + ((PHASE_OBSERVABLE,) if include_phases else ())


def flat_state(
  observation: Mapping[str, np.ndarray], include_phases: bool | None = None
) -> np.ndarray:
  """The flat state (Eq. 6) from an observation, single or batched.

  Args:
    observation: An observation dict of a rat_suite environment: each entry
      of shape (k,), or (B, k) from the batched environment.
    include_phases: Append the leg phases; None appends them when present.

  Returns:
    (state_size,) or (B, state_size) float64: a new array, or, for the
    batched environment's observation (a `StateObservation`), a read-only
    view of the state its entries are views of.
  """
  if include_phases is None:
    include_phases = PHASE_OBSERVABLE in observation
  state = getattr(observation, 'state', None)
  if state is not None and not include_phases:
    # The batched environment's observation: its entries are views of this
    # very state, so it is the concatenation (read-only: it is shared).
    view = state.view()
    view.flags.writeable = False
    return view
  keys = state_keys(include_phases)
  missing = [k for k in keys if k not in observation]
  if missing:
    raise KeyError(
      f'Observation lacks {missing}; it has {sorted(observation)}.'
    )
  parts = [np.asarray(observation[k], dtype=np.float64) for k in keys]
  batch_shape = parts[0].shape[:-1]
  return np.concatenate([p.reshape(*batch_shape, -1) for p in parts], axis=-1)


@dataclasses.dataclass(frozen=True)
class SensorIndex:
  """Addresses, built once per compile, of what the rule reads and writes."""

  actuator_ids: np.ndarray
  reading: np.ndarray
  """(READING_SIZE,) `sensordata` addresses in `READING_LAYOUT` order."""
  body_geom_mask: np.ndarray
  """(ngeom,) True for the rat's trunk and head geoms."""

  @classmethod
  def build(cls, physics, walker) -> 'SensorIndex':
    """The addresses of `walker`'s sensors and elements in `physics`."""

    def addresses(sensor) -> np.ndarray:
      binding = physics.bind(sensor)
      start = int(binding.adr)
      return np.arange(start, start + int(binding.dim))

    touch = np.asarray(physics.bind(walker.foot_touch_sensors).adr)
    reading = np.concatenate(
      [
        addresses(walker.world_linvel_sensor),
        addresses(walker.gyro_sensor),
        addresses(walker.framequat_sensor),
        touch,
        addresses(walker.accelerometer_sensor),
        addresses(walker.torso_position_sensor),
        addresses(walker.torso_zaxis_sensor),
      ]
      + [addresses(sensor) for sensor in walker.gait_sensors]
    )
    if len(reading) != READING_SIZE:
      raise ValueError(
        f"The rat's sensors give {len(reading)} values, the "
        f'reading layout {READING_SIZE}.'
      )
    mask = np.zeros(physics.model.ngeom, dtype=bool)
    mask[np.asarray(physics.bind(walker.body_geoms).element_id)] = True
    return cls(
      actuator_ids=np.asarray(physics.bind(walker.actuators).element_id),
      reading=reading.astype(np.intp),
      body_geom_mask=mask,
    )


class StateObservation(dict):
  """An observation dict whose entries (phases aside) are views of one flat
  state, kept as `state`: `flat_state` then needs no concatenation. Any
  change of its keys forgets `state` (the entries may no longer be its
  views); otherwise a plain dict, as dm_env consumers expect."""

  state: np.ndarray | None = None

  def _forget(self) -> None:
    self.state = None

  def __setitem__(self, key, value):
    self._forget()
    super().__setitem__(key, value)

  def __delitem__(self, key):
    self._forget()
    super().__delitem__(key)

  def update(self, *args, **kwargs):
    self._forget()
    super().update(*args, **kwargs)

  def __ior__(self, other):  # type: ignore[misc]  # dict's own signature.
    self._forget()
    return super().__ior__(other)

  def pop(self, *args):
    self._forget()
    return super().pop(*args)

  def popitem(self):
    self._forget()
    return super().popitem()

  def setdefault(self, key, default=None):
    self._forget()
    return super().setdefault(key, default)

  def clear(self):
    self._forget()
    super().clear()

  def __reduce__(self):
    # Pickled as a plain dict: unpickled entries are copies, not views of
    # one state, so `state` must not come back.
    return (dict, (dict(self),))


def observations_of_state(
  state: np.ndarray, phases: np.ndarray | None = None
) -> StateObservation:
  """The observation dict whose entries are views of the flat state (B, k)
  (`STATE_LAYOUT` order, without phases), a fresh array the caller hands
  over: one allocation for the whole observation."""
  sensors_start = state.shape[1] - STATE_SENSORS.stop
  out = {
    'prev_action': state[:, : sensors_start - 1],
    'prev_reward': state[:, sensors_start - 1 : sensors_start],
  }
  for name, part in STATE_SENSOR_OBSERVABLES.items():
    out[name] = state[:, sensors_start + part.start : sensors_start + part.stop]
  if phases is not None:
    out[PHASE_OBSERVABLE] = phases
  observation = StateObservation(out)
  observation.state = state
  return observation


def observation_sizes(
  action_size: int, include_phases: bool
) -> Sequence[tuple[str, int]]:
  """(name, size) of each observation entry, in state order."""
  sizes = [
    (name, action_size if size is None else size) for name, size in STATE_LAYOUT
  ]
  if include_phases:
    sizes.append((PHASE_OBSERVABLE, NUM_PHASES))
  return sizes
