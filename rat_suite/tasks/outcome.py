"""After the physics: a step's outcome for a batch of rats, and its record.

The second half of a step of the locomotion task's rule (`step_rule.StepRule`
drives it): the sensor reading, the reward (Eq. 7) and the fall test
(`outcome_kernel`, with the ground asked only for a torso low enough to
matter: `fix_low_candidates`), the state's sensor noise
(`noisy_state_sensors`) and the step written into each rat's episode
(`record_kernel`). Every kernel is elementwise along the rows: row k never
depends on the others.
"""

from collections.abc import Callable
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from rat_suite.control import kernels
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import rewards

GroundHeight = Callable[[float, float], float]
"""A rat's ground height at (x, y) in its episode (`RatArena.episode_ground`)."""


class OutcomeNumbers(NamedTuple):
  """The outcome kernel's settings, as plain numbers."""

  goal_x: float
  goal_y: float
  velocity_weight: float
  velocity_threshold: float
  overspeed_penalty: float
  min_up_z: float
  min_height_m: float
  """NaN: never low."""
  low_limit: float
  """Torso heights above z = 0 under which it may be low above some ground
  (the scene's highest ground plus min_height_m; NaN: none)."""
  stuck_steps: int


def outcome_numbers(
  goal_direction: np.ndarray,
  reward_config: rewards.RewardConfig,
  fall_rule: falls.FallRule,
  control_timestep: float,
  max_ground_height: float,
) -> OutcomeNumbers:
  """The numbers of a task's reward and fall rule (Eq. 7, `falls`)."""
  min_up_z, min_height, stuck = falls.rule_numbers(fall_rule, control_timestep)
  return OutcomeNumbers(
    goal_x=float(goal_direction[0]),
    goal_y=float(goal_direction[1]),
    velocity_weight=reward_config.velocity_weight,
    velocity_threshold=reward_config.velocity_threshold,
    overspeed_penalty=reward_config.overspeed_penalty,
    min_up_z=min_up_z,
    min_height_m=min_height,
    low_limit=min_height + max_ground_height,  # NaN stays NaN.
    stuck_steps=stuck,
  )


_eq7_terms = kernels.jit(rewards.eq7_terms)
_fall_update = kernels.jit(falls.fall_update)
_LINVEL = layout.READING['world_linvel'].start
_UP_Z = layout.READING['torso_zaxis'].start + 2
_POSITION = layout.READING['torso_position'].start
_TORSO_Z = _POSITION + 2
_ACCELERATION = layout.READING['accelerometer'].start
_SENSOR_BLOCK = layout.SENSOR_BLOCK_SIZE
# The kernels copy the state's sensor block as the reading's first values.
if layout.STATE_SENSORS.start != 0:
  raise ImportError('The state sensor block must open the reading.')


def outcome_kernel(
  rows,
  sensordata,
  reading_index,
  low_steps,
  readings,
  velocity,
  reward,
  fallen,
  new_low_steps,
  candidates,
  *number_fields,
):
  """Reading, reward and fall test of rats `rows` after the physics (row k:
  rat rows[k]); True if some torso is low enough to be low above some
  ground (its height above z = 0 stands in for that until the caller asks
  the ground: `fix_low_candidates`). `number_fields`: an `OutcomeNumbers`
  splatted (see `kernels`)."""
  numbers = OutcomeNumbers(*number_fields)
  any_candidate = False
  for k in range(rows.shape[0]):
    i = rows[k]
    for j in range(reading_index.shape[0]):
      readings[k, j] = sensordata[i, reading_index[j]]
    v = (
      readings[k, _LINVEL] * numbers.goal_x
      + readings[k, _LINVEL + 1] * numbers.goal_y
    )
    velocity[k] = v
    forward, penalty = _eq7_terms(
      v,
      numbers.velocity_weight,
      numbers.velocity_threshold,
      numbers.overspeed_penalty,
    )
    reward[k] = forward + penalty
    z = readings[k, _TORSO_Z]
    candidates[k] = z < numbers.low_limit
    any_candidate = any_candidate or candidates[k]
    fallen[k], new_low_steps[k] = _fall_update(
      readings[k, _UP_Z],
      z,
      low_steps[i],
      numbers.min_up_z,
      numbers.min_height_m,
      numbers.stuck_steps,
    )
  return any_candidate


outcome_kernel = kernels.jit(outcome_kernel)


def _fall_kernel(
  up_z,
  heights,
  low_steps,
  min_up_z,
  min_height_m,
  stuck_steps,
  fallen,
  new_low_steps,
):
  for b in range(up_z.shape[0]):
    fallen[b], new_low_steps[b] = _fall_update(
      up_z[b], heights[b], low_steps[b], min_up_z, min_height_m, stuck_steps
    )


_fall_kernel = kernels.jit(_fall_kernel)


def fix_low_candidates(
  candidates: np.ndarray,
  readings: np.ndarray,
  low_steps: np.ndarray,
  fallen: np.ndarray,
  new_low_steps: np.ndarray,
  numbers: OutcomeNumbers,
  ground_heights: Sequence[GroundHeight],
) -> None:
  """Redoes the fall test of the rows `outcome_kernel` marked as candidates
  (torso low enough to be low above some ground) with each one's ground
  height below it (`ground_heights[k]`: row k's terrain); `low_steps[k]`
  is row k's count before the step. `fallen` and `new_low_steps` are
  updated in place."""
  rows = np.flatnonzero(candidates)
  position = readings[rows][:, layout.READING['torso_position']]
  heights = np.array(
    [
      z - ground_heights[k](float(x), float(y))
      for k, (x, y, z) in zip(rows.tolist(), position)
    ]
  )
  some_fallen = np.empty(len(rows), dtype=np.bool_)
  some_low = np.empty(len(rows), dtype=np.int64)
  _fall_kernel(
    readings[rows, _UP_Z],
    heights,
    np.ascontiguousarray(low_steps[rows], dtype=np.int64),
    numbers.min_up_z,
    numbers.min_height_m,
    numbers.stuck_steps,
    some_fallen,
    some_low,
  )
  fallen[rows], new_low_steps[rows] = some_fallen, some_low


def noisy_state_sensors(
  readings: np.ndarray, draws, random_states
) -> np.ndarray:
  """The state's sensor block with each rat's episode noise (B, 14).

  Args:
    readings: (B, READING_SIZE).
    draws: B `randomisation.SensorDraw`s (this episode's bias and std of
      each rat).
    random_states: B random states, rat i's own, so that its noise never
      depends on the batch (the composer task's is its environment's).
  """
  from rat_suite.tasks import randomisation  # pylint: disable=g-import-not-at-top

  clean = readings[:, layout.STATE_SENSORS]
  return np.stack(
    [
      randomisation.noisy_sensors(
        clean[b : b + 1], draw.bias, draw.std, random_state
      )[0]
      for b, (draw, random_state) in enumerate(zip(draws, random_states))
    ]
  )


class EpisodeArrays(NamedTuple):
  """Each rat's episode so far (row i: rat i), updated in place."""

  state: np.ndarray
  """(B, state size) the flat state (Eq. 6) the policy sees next: the last
  action, the last reward, the sensor block (`layout.STATE_LAYOUT`)."""
  readings: np.ndarray
  """(B, READING_SIZE) the last reading."""
  step_counts: np.ndarray
  low_steps: np.ndarray
  """Consecutive steps the torso has been low (the fall rule's count)."""
  fallen: np.ndarray
  """Whether the last step was a fall."""
  fell: np.ndarray
  """Whether the episode had a fall."""
  ended: np.ndarray
  """Whether the last step ended the episode."""
  discount: np.ndarray
  """The last step's discount."""
  velocity: np.ndarray
  """The last step's velocity along the goal."""
  positions: np.ndarray
  """(B, steps + 1, 2) torso x, y after each step (0: the start)."""
  heights: np.ndarray
  """(B, steps + 1) torso z above z = 0 after each step."""
  accelerations: np.ndarray
  """(B, steps, 3) the accelerometer at each step."""
  gait: np.ndarray
  """(B, steps, READING_SIZE) every reading, or (0, 0, READING_SIZE) when
  the rule does not record the gait."""


def record_kernel(
  rows,
  actions,
  step_readings,
  step_velocity,
  step_reward,
  step_fallen,
  step_low_steps,
  sensors,
  episode_steps,
  terminate_on_fall,
  record_traces,
  step_type,
  step_discount,
  *episode_fields,
):
  """Writes a step of rats `rows` (row k: rat rows[k]) into their episodes
  (`episode_fields`: the rule's `EpisodeArrays` splatted, see `kernels`):
  the flat state (its sensor block: the first values of `sensors`' rows,
  the readings themselves or their noisy block), the counts, the traces,
  the episode's end; fills step_type (1 MID, 2 LAST) and step_discount.
  True if some episode ended or a reward is not finite (the driver then
  checks the physics)."""
  episode = EpisodeArrays(*episode_fields)
  check = False
  n = actions.shape[1]
  record_gait = episode.gait.shape[0] > 0
  for k in range(rows.shape[0]):
    i = rows[k]
    episode.readings[i] = step_readings[k]
    episode.velocity[i] = step_velocity[k]
    episode.low_steps[i] = step_low_steps[k]
    for j in range(n):
      episode.state[i, j] = actions[k, j]
    episode.state[i, n] = step_reward[k]
    for j in range(_SENSOR_BLOCK):  # The block opens `sensors`' rows.
      episode.state[i, n + 1 + j] = sensors[k, j]
    t = episode.step_counts[i] + 1
    episode.step_counts[i] = t
    if record_traces:
      episode.positions[i, t, 0] = step_readings[k, _POSITION]
      episode.positions[i, t, 1] = step_readings[k, _POSITION + 1]
      episode.heights[i, t] = step_readings[k, _TORSO_Z]
      for j in range(3):
        episode.accelerations[i, t - 1, j] = step_readings[k, _ACCELERATION + j]
    if record_gait:
      episode.gait[i, t - 1] = step_readings[k]
    episode.fallen[i] = step_fallen[k]
    episode.fell[i] = episode.fell[i] or step_fallen[k]
    is_end = t >= episode_steps or (terminate_on_fall and step_fallen[k])
    episode.ended[i] = is_end
    step_type[k] = 2 if is_end else 1
    step_discount[k] = (
      0.0 if (is_end and terminate_on_fall and episode.fell[i]) else 1.0
    )
    episode.discount[i] = step_discount[k]
    if is_end or not np.isfinite(step_reward[k]):
      check = True
  return check


record_kernel = kernels.jit(record_kernel)
