"""The locomotion task's per-step rule, written once for a batch of rats.

Every path that steps a rat calls these functions: the composer task's hooks
(a batch of one) and the batched environment (`rat_suite.batched`, B rats in
lockstep). So the state layout, the sensor reading, the reward and the fall
test cannot drift apart between evaluation and training.

Each function works on arrays with a leading batch dimension and is
elementwise along it: row i never depends on the other rows, so a rat gives
the same bits alone and in a batch of any size.

One reading per rat and step: the task adds two sensors of the torso frame
(position and z axis) to the rat's own, and `SensorIndex` lists the
`sensordata` addresses of everything the rule needs, in `READING_LAYOUT`
order. A rat's reading is then a single gather from its `sensordata`.
"""

import dataclasses
from typing import Callable, Mapping, Sequence

import numpy as np

from rat_suite.tasks import falls
from rat_suite.tasks import rewards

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

# The state's sensor block is the reading's first 14 values, in the same order.
_STATE_SENSORS = slice(READING['world_linvel'].start, READING['foot_touch'].stop)
STATE_SENSOR_OBSERVABLES = dict(zip(STATE_OBSERVABLES[2:], (
    READING['world_linvel'], READING['gyro'], READING['framequat'],
    READING['foot_touch'])))
"""Observable name -> slice of the reading it shows."""


def state_size(action_size: int, include_phases: bool = False) -> int:
  """Length of the flat state for an action of `action_size` values."""
  sensors = sum(size for _, size in STATE_LAYOUT[1:])
  return action_size + sensors + (NUM_PHASES if include_phases else 0)


def state_keys(include_phases: bool) -> tuple[str, ...]:
  """Observation keys of the flat state, in order."""
  return STATE_OBSERVABLES + ((PHASE_OBSERVABLE,) if include_phases else ())


def flat_state(observation: Mapping[str, np.ndarray],
               include_phases: bool | None = None) -> np.ndarray:
  """The flat state (Eq. 6) from an observation, single or batched.

  Args:
    observation: An observation dict of a rat_suite environment: each entry
      of shape (k,), or (B, k) from the batched environment.
    include_phases: Append the leg phases; None appends them when present.

  Returns:
    (state_size,) or (B, state_size) float64.
  """
  if include_phases is None:
    include_phases = PHASE_OBSERVABLE in observation
  keys = state_keys(include_phases)
  missing = [k for k in keys if k not in observation]
  if missing:
    raise KeyError(f'Observation lacks {missing}; it has {sorted(observation)}.')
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
  def build(cls, physics, walker, torso_position_sensor,
            torso_zaxis_sensor) -> 'SensorIndex':
    def addresses(sensor) -> np.ndarray:
      binding = physics.bind(sensor)
      start = int(binding.adr)
      return np.arange(start, start + int(binding.dim))
    touch = np.asarray(physics.bind(walker.foot_touch_sensors).adr)
    reading = np.concatenate([
        addresses(walker.world_linvel_sensor), addresses(walker.gyro_sensor),
        addresses(walker.framequat_sensor), touch,
        addresses(walker.accelerometer_sensor),
        addresses(torso_position_sensor), addresses(torso_zaxis_sensor)])
    if len(reading) != READING_SIZE:
      raise ValueError(f'The rat\'s sensors give {len(reading)} values, the '
                       f'reading layout {READING_SIZE}.')
    mask = np.zeros(physics.model.ngeom, dtype=bool)
    mask[np.asarray(physics.bind(walker.body_geoms).element_id)] = True
    return cls(
        actuator_ids=np.asarray(physics.bind(walker.actuators).element_id),
        reading=reading.astype(np.intp), body_geom_mask=mask)


def body_touches(contact_geom_pairs: np.ndarray,
                 body_geom_mask: np.ndarray) -> bool:
  """Whether any contact (ncon, 2) involves a trunk or head geom."""
  if contact_geom_pairs.size == 0:
    return False
  return bool(body_geom_mask[contact_geom_pairs].any())


@dataclasses.dataclass(frozen=True)
class StepOutcome:
  """What one step gave each rat of a batch."""
  forward_velocity: np.ndarray
  reward: np.ndarray
  fallen: np.ndarray
  low_steps: np.ndarray


def forward_velocity(readings: np.ndarray,
                     goal_direction: np.ndarray) -> np.ndarray:
  """v = V_vel . u_dir (B,): IMU world-frame velocity along the goal."""
  linvel = readings[:, READING['world_linvel']]
  return linvel[:, 0] * goal_direction[0] + linvel[:, 1] * goal_direction[1]


def torso_up_z(readings: np.ndarray) -> np.ndarray:
  """World z component of the torso's up axis (B,): 1 upright, -1 on its back."""
  return readings[:, READING['torso_zaxis'].start + 2]


def heights_above_ground(readings: np.ndarray, min_height_m: float | None,
                         max_ground_height: float,
                         ground_height: Callable[[float, float], float]
                         ) -> np.ndarray:
  """Torso origin height above the ground under it (B,), where it matters.

  Only rats whose torso is below `min_height_m + max_ground_height` can be
  low; the scene's `ground_height` is asked for those alone (a Python call
  per rat), the others get their height above z = 0, which is then >= the
  threshold as well.
  """
  position = readings[:, READING['torso_position']]
  heights = position[:, 2].copy()
  if min_height_m is None:
    return heights
  for i in np.flatnonzero(heights < min_height_m + max_ground_height):
    heights[i] -= ground_height(float(position[i, 0]), float(position[i, 1]))
  return heights


def step_outcome(readings: np.ndarray,
                 low_steps: np.ndarray,
                 heights: np.ndarray,
                 body_touching: np.ndarray | None,
                 goal_direction: np.ndarray,
                 reward_config: rewards.RewardConfig,
                 fall_rule: falls.FallRule,
                 control_timestep: float) -> StepOutcome:
  """Reward (Eq. 7) and fall test (`falls.fall_step`) of a batch after a step.

  Args:
    readings: (B, READING_SIZE) sensor readings after the step.
    low_steps: (B,) consecutive low steps before this one.
    heights: (B,) torso heights above the ground (`heights_above_ground`).
    body_touching: (B,) bool, a trunk or head geom in contact; read only by
      a rule that counts contacts.
    goal_direction: (2,) unit vector u_dir.
    reward_config: Eq. 7's weights.
    fall_rule: When the rat counts as fallen.
    control_timestep: Seconds per step.
  """
  velocity = forward_velocity(readings, goal_direction)
  reward = rewards.thresholded_velocity_rewards(velocity, reward_config)
  fallen, low_steps = falls.fall_step(fall_rule, torso_up_z(readings), heights,
                                      low_steps, control_timestep,
                                      body_touching)
  return StepOutcome(velocity, reward, fallen, low_steps)


def states(prev_actions: np.ndarray, prev_rewards: np.ndarray,
           readings: np.ndarray,
           phases: np.ndarray | None = None) -> np.ndarray:
  """Flat states (B, state_size) in `STATE_LAYOUT` order (+ phases)."""
  parts = [prev_actions, prev_rewards[:, None], readings[:, _STATE_SENSORS]]
  if phases is not None:
    parts.append(phases)
  return np.concatenate(parts, axis=1)


def observations(prev_actions: np.ndarray, prev_rewards: np.ndarray,
                 readings: np.ndarray,
                 phases: np.ndarray | None = None) -> dict[str, np.ndarray]:
  """The task's observation dict for a batch: entries (B, k)."""
  out = {'prev_action': prev_actions.copy(),
         'prev_reward': prev_rewards[:, None].copy()}
  for name, part in STATE_SENSOR_OBSERVABLES.items():
    out[name] = readings[:, part]
  if phases is not None:
    out[PHASE_OBSERVABLE] = phases
  return out


def observation_sizes(action_size: int,
                      include_phases: bool) -> Sequence[tuple[str, int]]:
  """(name, size) of each observation entry, in state order."""
  sizes = [(name, action_size if size is None else size)
           for name, size in STATE_LAYOUT]
  if include_phases:
    sizes.append((PHASE_OBSERVABLE, NUM_PHASES))
  return sizes
