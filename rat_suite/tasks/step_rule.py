"""The locomotion task's per-step rule, one object for a batch of rats.

`StepRule` is built once from the task's settings (`Locomotion.step_rule`)
and owns everything a step does besides the physics: the action check, the
controller (with its memory: Rahme et al.'s action filter, swing curves held
from lift-off) and the servo timing before the physics; the sensor reading,
the reward (Eq. 7), the fall test, the episode's end and discount, the flat
state and the episode record after it. Two drivers call it the same way:

    rule.before_physics(rows, actions, ctrl)      # writes the servo targets
    ...                                            # the driver steps physics
    result = rule.after_physics(rows, sensordata, contacts)

The composer task's hooks with a batch of one (`rows` = [0], its MjData's
arrays), the batched environment (`rat_suite.batched`) with B rats or any
subset. One path whatever the settings: optional parts (filter, held swing,
timed servos, sensor noise, body contacts, a controller that is not
compiled) are flags or a Python call in the same sequence, so a rat gives
the same bits alone, in a batch of any size and through either driver.

Every kernel is elementwise along the rows: row k never depends on the
others. Numbers that cross module lines travel as NamedTuples
(`OutcomeNumbers`, `EpisodeArrays`, `ControllerArrays`); a kernel takes a
structure's fields as its last, star parameter, which callers splat
(`kernels` says why), so each structure's fields are written once.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import enum
from typing import NamedTuple, cast

import numpy as np

from rat_suite.control import interfaces
from rat_suite.control import kernels
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import rewards

GroundHeight = Callable[[float, float], float]
"""A rat's ground height at (x, y) in its episode (`RatArena.episode_ground`)."""

ContactGeoms = Callable[[int], np.ndarray]
"""Row i -> its simulation's active contacts' geom pairs (ncon, 2)."""


class StepStatus(enum.IntEnum):
  """What the record of a step asks of its driver."""

  STEPPED = 0
  CHECK = 1
  """Some episode ended or a reward is not finite: check the physics."""


def filter_command(previous: float, action: float, weight: float) -> float:
  """Rahme et al.'s action filter, one value: weight * previous + (1 -
  weight) * action (their 0.7 and 0.3 is weight 0.7). The state's previous
  action stays the policy's own output; the filtered command is what the
  controller gets. Compiled as it stands for `_commands_kernel`."""
  return weight * previous + (1.0 - weight) * action


_filter_command = kernels.jit(filter_command)


def _commands_kernel(rows, actions, filter_weight, previous, commands):
  """False, nothing written, if an action is outside [-1, 1] (or NaN);
  else the commands of rats `rows` (row k: rat rows[k]), filtered when the
  weight is positive, the filter's memory updated."""
  m, n = actions.shape
  for k in range(m):
    for j in range(n):
      if not (actions[k, j] >= -1.0 and actions[k, j] <= 1.0):
        return False
  for k in range(m):
    i = rows[k]
    for j in range(n):
      if filter_weight > 0.0:
        command = _filter_command(previous[i, j], actions[k, j], filter_weight)
        previous[i, j] = command
        commands[k, j] = command
      else:
        commands[k, j] = actions[k, j]
  return True


_commands_kernel = kernels.jit(_commands_kernel)


def _curve_targets_kernel(
  rows,
  commands,
  step_counts,
  control_timestep,
  latch,
  swing_actions,
  in_swing,
  targets,
  clamped,
  *curve_step,
):
  """The compiled controller for rats `rows`: each row's curve kernel call
  at its own time, on its own swing memory (`kernels`; `curve_step` is the
  interface's `kernels.CurveStep`, splatted)."""
  times = np.empty(1)
  for k in range(rows.shape[0]):
    i = rows[k]
    times[0] = step_counts[i] * control_timestep
    kernels.curve_joint_targets_kernel(
      commands[k : k + 1],
      times,
      latch,
      swing_actions[i : i + 1],
      in_swing[i : i + 1],
      targets[k : k + 1],
      clamped[k : k + 1],
      *curve_step,
    )


_curve_targets_kernel = kernels.jit(_curve_targets_kernel)


def _servo_kernel(
  rows,
  targets,
  history,
  step_counts,
  hold_steps,
  latency_steps,
  standing,
  timed,
  actuator_ids,
  ctrl,
):
  """What each servo of rats `rows` acts on, into their ctrl.

  Timed servos take a new command every `hold_steps` control steps and act
  on it `latency_steps[i]` steps later, the standing pose until the first
  arrives (`history[i]` holds the recent targets); untimed ones act on the
  targets at once."""
  size = history.shape[1]
  for k in range(rows.shape[0]):
    i = rows[k]
    if not timed:
      for j in range(actuator_ids.shape[0]):
        ctrl[i, actuator_ids[j]] = targets[k, j]
      continue
    t = step_counts[i]
    history[i, t % size] = targets[k]
    late = t - latency_steps[i]
    for j in range(actuator_ids.shape[0]):
      if late < 0:
        applied = standing[j]
      else:
        applied = history[i, ((late // hold_steps) * hold_steps) % size, j]
      ctrl[i, actuator_ids[j]] = applied


_servo_kernel = kernels.jit(_servo_kernel)


def servo_commands(
  targets: np.ndarray,
  history: np.ndarray,
  step_counts: np.ndarray,
  hold_steps: int,
  latency_steps: np.ndarray,
  standing: np.ndarray,
) -> np.ndarray:
  """What each servo acts on this step, given the controller's targets
  (`_servo_kernel` on its own, for rats 0 .. B-1).

  A servo takes a new command every `hold_steps` control steps (zero-order
  hold: a 20 ms analogue pulse is 10 steps of 2 ms) and acts on it
  `latency_steps` steps later; before its first command arrives it holds the
  standing pose it settled in.

  Args:
    targets: (B, joints) the controller's targets at this step.
    history: (B, hold_steps + the largest latency, joints) each rat's recent
      targets, updated in place (zeros at an episode's start).
    step_counts: (B,) the steps taken so far this episode.
    hold_steps: Control steps per command pulse, >= 1.
    latency_steps: (B,) each rat's latency this episode, in control steps.
    standing: (joints,) the settled pose's servo targets.
  """
  targets = np.ascontiguousarray(targets, dtype=np.float64)
  applied = np.empty_like(targets)
  rows = np.arange(len(targets), dtype=np.int64)
  _servo_kernel(
    rows,
    targets,
    history,
    np.ascontiguousarray(step_counts, np.int64),
    int(hold_steps),
    np.ascontiguousarray(latency_steps, np.int64),
    np.ascontiguousarray(standing, np.float64),
    True,
    np.arange(targets.shape[1], dtype=np.int64),
    applied,
  )
  return applied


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


def _outcome_kernel(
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
  *outcome_numbers,
):
  """Reading, reward and fall test of rats `rows` after the physics (row k:
  rat rows[k]); True if some torso is low enough to be low above some
  ground (its height above z = 0 stands in for that until the caller asks
  the ground: `fix_low_candidates`). `outcome_numbers`: an `OutcomeNumbers`
  splatted (see `kernels`)."""
  numbers = OutcomeNumbers(*outcome_numbers)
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


_outcome_kernel = kernels.jit(_outcome_kernel)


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
  """Redoes the fall test of the rows `_outcome_kernel` marked as candidates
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


def _record_kernel(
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
  *episode_arrays,
):
  """Writes a step of rats `rows` (row k: rat rows[k]) into their episodes
  (`episode_arrays`: the rule's `EpisodeArrays` splatted, see `kernels`):
  the flat state (its sensor block: the first values of `sensors`' rows,
  the readings themselves or their noisy block), the counts, the traces,
  the episode's end; fills step_type (1 MID, 2 LAST) and step_discount.
  True if some episode ended or a reward is not finite (the driver then
  checks the physics)."""
  episode = EpisodeArrays(*episode_arrays)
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


_record_kernel = kernels.jit(_record_kernel)


class ControllerArrays(NamedTuple):
  """What the controller and the servos remember per rat (row i: rat i)."""

  commands: np.ndarray
  """(B, n) the last filtered command (the action filter's memory)."""
  swing_actions: np.ndarray
  """(B, legs, n) each leg's action at its last lift-off (held swing)."""
  in_swing: np.ndarray
  """(B, legs) whether each leg was in swing at the last step."""
  servo_history: np.ndarray
  """(B, hold + largest latency, joints) the recent servo targets."""
  latency_steps: np.ndarray
  """(B,) this episode's servo latency, in control steps."""


@dataclasses.dataclass(frozen=True)
class RuleSettings:
  """What a task's step rule is made of (`Locomotion.rule_settings`)."""

  controller: interfaces.ActionInterface
  index: layout.SensorIndex
  control_timestep: float
  episode_steps: int
  terminate_on_fall: bool
  numbers: OutcomeNumbers
  body_contact: bool
  """The fall rule counts trunk and head contacts (needs `contacts`)."""
  action_filter: float
  """Weight of the previous command, 0: no filter."""
  hold_steps: int
  max_latency_steps: int
  standing: np.ndarray
  """(joints,) the settled pose's servo targets."""
  noisy: bool
  """The state's sensors get each episode's noise."""


@dataclasses.dataclass(frozen=True)
class StepResult:
  """What a step gave rats `rows` (row k: rat rows[k]); fresh arrays."""

  reward: np.ndarray
  step_type: np.ndarray
  """int32, dm_env's MID (1) or LAST (2)."""
  discount: np.ndarray
  status: StepStatus


class StepRule:
  """The per-step rule of one task for B rats (see the module doc)."""

  def __init__(
    self,
    settings: RuleSettings,
    batch_size: int,
    record_traces: bool = True,
    record_gait: bool = False,
  ) -> None:
    """Builds the rule's arrays for `batch_size` rats.

    Args:
      settings: The task's (`Locomotion.rule_settings()`).
      batch_size: B.
      record_traces: Keep each episode's torso positions, heights and
        accelerations (`rat_suite.metrics`).
      record_gait: Also keep every reading of each episode (for the
        gait-realism report; evaluation only).
    """
    self._settings = settings
    controller = settings.controller
    self._controller = controller
    b, n = batch_size, controller.action_size
    steps = settings.episode_steps
    joints = len(settings.index.actuator_ids)
    legs = joints // 2
    self.batch_size = b
    self.action_size = n
    self.record_traces = bool(record_traces)
    self._curve = controller.compiled_step()
    self._latches = bool(getattr(controller, 'latches_swing', False))
    # Only an interface that has the latched step sets `latches_swing`.
    self._latched = cast(interfaces.SwingLatching, controller)
    self.episode = EpisodeArrays(
      state=np.zeros((b, layout.state_size(n))),
      readings=np.zeros((b, layout.READING_SIZE)),
      step_counts=np.zeros(b, dtype=np.int64),
      low_steps=np.zeros(b, dtype=np.int64),
      fallen=np.zeros(b, dtype=np.bool_),
      fell=np.zeros(b, dtype=np.bool_),
      ended=np.zeros(b, dtype=np.bool_),
      discount=np.ones(b),
      velocity=np.zeros(b),
      positions=np.zeros((b, steps + 1 if record_traces else 1, 2)),
      heights=np.zeros((b, steps + 1 if record_traces else 1)),
      accelerations=np.zeros((b, steps if record_traces else 0, 3)),
      gait=np.zeros(
        (b, steps, layout.READING_SIZE)
        if record_gait
        else (0, 0, layout.READING_SIZE)
      ),
    )
    self.memory = ControllerArrays(
      commands=np.zeros((b, n)),
      swing_actions=np.zeros((b, legs, n)),
      in_swing=np.zeros((b, legs), dtype=np.bool_),
      servo_history=np.zeros(
        (b, settings.hold_steps + settings.max_latency_steps, joints)
      ),
      latency_steps=np.zeros(b, dtype=np.int64),
    )
    self._timed = (settings.hold_steps, settings.max_latency_steps) != (1, 0)
    self._actuators = np.ascontiguousarray(
      settings.index.actuator_ids, dtype=np.int64
    )
    self._reading_index = np.ascontiguousarray(
      settings.index.reading, dtype=np.intp
    )
    self._standing = np.ascontiguousarray(settings.standing, dtype=np.float64)
    self.draws: list = [None] * b
    """Each rat's episode sensor draw (`randomisation.SensorDraw`; None
    without noise)."""
    self.random_states: list = [None] * b
    """Each rat's random state (its sensor noise draws from it)."""
    self.grounds: list[GroundHeight] = [lambda x, y: 0.0] * b
    """Each rat's episode ground, for the fall test."""
    # Scratch for a step of up to B rats.
    self._actions = np.zeros((b, n))
    self._commands = np.zeros((b, n))
    self._targets = np.zeros((b, joints))
    self._clamped = np.zeros((b, legs), dtype=np.bool_)
    self._readings = np.zeros((b, layout.READING_SIZE))
    self._velocity = np.zeros(b)
    self._fallen = np.zeros(b, dtype=np.bool_)
    self._new_low_steps = np.zeros(b, dtype=np.int64)
    self._candidates = np.zeros(b, dtype=np.bool_)

  @property
  def settings(self) -> RuleSettings:
    return self._settings

  # --------------------------------------------------------------- episodes --
  def begin_episode(
    self,
    i: int,
    sensordata: np.ndarray,
    *,
    latency_steps: int,
    draw,
    ground: GroundHeight,
    random_state: np.random.RandomState,
    sensors: np.ndarray | None = None,
  ) -> None:
    """Starts rat i's episode from the settled physics' `sensordata`.

    Args:
      i: The rat.
      sensordata: Its simulation's sensordata now.
      latency_steps: Its servo latency this episode.
      draw: Its `randomisation.SensorDraw` this episode (None: no noise).
      ground: Its episode's ground height.
      random_state: Its random state; the first noisy state draws from it
        unless `sensors` is given.
      sensors: (14,) the first sensor block the policy sees, drawn already
        (None: from this reading, with this episode's noise when noisy).
    """
    episode = self.episode
    reading = np.asarray(sensordata, dtype=np.float64)[self._reading_index]
    episode.readings[i] = reading
    if sensors is None:
      if self._settings.noisy:
        sensors = noisy_state_sensors(reading[None], [draw], [random_state])[0]
      else:
        sensors = reading[layout.STATE_SENSORS]
    episode.state[i] = 0.0
    episode.state[i, self.action_size + 1 :] = sensors
    episode.step_counts[i] = 0
    episode.low_steps[i] = 0
    episode.fallen[i] = False
    episode.fell[i] = False
    episode.ended[i] = False
    episode.discount[i] = 1.0
    episode.velocity[i] = 0.0
    episode.positions[i, 0] = reading[_POSITION : _POSITION + 2]
    episode.heights[i, 0] = reading[_TORSO_Z]
    memory = self.memory
    memory.commands[i] = 0.0
    memory.swing_actions[i] = 0.0
    memory.in_swing[i] = False
    memory.servo_history[i] = 0.0
    memory.latency_steps[i] = latency_steps
    self.draws[i] = draw
    self.random_states[i] = random_state
    self.grounds[i] = ground

  # ------------------------------------------------------------------ steps --
  def before_physics(
    self, rows: np.ndarray, actions: np.ndarray, ctrl: np.ndarray
  ) -> None:
    """The controller and servo step of rats `rows`: their servo targets
    into `ctrl` (rat i's row i, the actuators' columns).

    Args:
      rows: (m,) int64 rats, distinct.
      actions: (m, n) their actions in [-1, 1]; a finite value outside is
        clipped, a non-finite one (or a wrong shape) is an error naming it.
      ctrl: (B, nu) the simulations' ctrl, written in place.
    """
    m = rows.shape[0]
    actions = np.ascontiguousarray(actions, dtype=np.float64)
    if actions.shape != (m, self.action_size):
      raise ValueError(
        f'Actions have shape {actions.shape}; {m} rats of the '
        f'{self._controller.name!r} controller need {(m, self.action_size)}.'
      )
    commands = self._commands[:m]
    weight = self._settings.action_filter
    memory = self.memory
    if not _commands_kernel(rows, actions, weight, memory.commands, commands):
      # Out of range or NaN: `validate_action` names it, or clips.
      spec = self._controller.action_spec()
      actions = np.stack(
        [interfaces.validate_action(row, spec) for row in actions]
      )
      _commands_kernel(rows, actions, weight, memory.commands, commands)
    self._actions[:m] = actions
    episode = self.episode
    if self._curve is not None:
      targets = self._targets[:m]
      _curve_targets_kernel(
        rows,
        commands,
        episode.step_counts,
        self._settings.control_timestep,
        self._latches,
        memory.swing_actions,
        memory.in_swing,
        targets,
        self._clamped[:m],
        *self._curve,
      )
    else:
      targets = self._python_targets(rows, commands)
    _servo_kernel(
      rows,
      targets,
      memory.servo_history,
      episode.step_counts,
      self._settings.hold_steps,
      memory.latency_steps,
      self._standing,
      self._timed,
      self._actuators,
      ctrl,
    )

  def _python_targets(self, rows: np.ndarray, commands: np.ndarray):
    """A controller without a compiled step (clipped actions, joint or foot
    actions): its own batch call."""
    times = self.episode.step_counts[rows] * self._settings.control_timestep
    if not self._latches:
      return np.ascontiguousarray(
        self._controller.joint_targets_batch(commands, times)
      )
    memory = self.memory
    swing = np.ascontiguousarray(memory.swing_actions[rows])
    in_swing = np.ascontiguousarray(memory.in_swing[rows])
    targets = self._latched.joint_targets_latched_batch(
      commands, times, swing, in_swing
    )
    memory.swing_actions[rows] = swing
    memory.in_swing[rows] = in_swing
    return np.ascontiguousarray(targets)

  def after_physics(
    self,
    rows: np.ndarray,
    sensordata: np.ndarray,
    contacts: ContactGeoms | None = None,
  ) -> StepResult:
    """The outcome and record of rats `rows` after the physics stepped.

    Args:
      rows: The rats of `before_physics`, in its order.
      sensordata: (B, nsensordata) the simulations' sensordata.
      contacts: Rat i -> its active contacts' geom pairs; needed when the
        fall rule counts body contacts.
    """
    m = rows.shape[0]
    settings = self._settings
    episode = self.episode
    readings, fallen = self._readings[:m], self._fallen[:m]
    new_low_steps = self._new_low_steps[:m]
    reward = np.empty(m)
    if _outcome_kernel(
      rows,
      sensordata,
      self._reading_index,
      episode.low_steps,
      readings,
      self._velocity[:m],
      reward,
      fallen,
      new_low_steps,
      self._candidates[:m],
      *settings.numbers,
    ):
      fix_low_candidates(
        self._candidates[:m],
        readings,
        episode.low_steps[rows],
        fallen,
        new_low_steps,
        settings.numbers,
        [self.grounds[i] for i in rows.tolist()],
      )
    if settings.body_contact:
      if contacts is None:
        raise ValueError('This rule counts body contacts: give contacts.')
      mask = settings.index.body_geom_mask
      for k, i in enumerate(rows.tolist()):
        fallen[k] |= falls.contacts_touch_any(contacts(i), mask)
    sensors = readings  # Its rows open with the sensor block.
    if settings.noisy:
      ids = rows.tolist()
      sensors = noisy_state_sensors(
        readings,
        [self.draws[i] for i in ids],
        [self.random_states[i] for i in ids],
      )
    step_type = np.empty(m, dtype=np.int32)
    discount = np.empty(m)
    check = _record_kernel(
      rows,
      self._actions[:m],
      readings,
      self._velocity[:m],
      reward,
      fallen,
      new_low_steps,
      sensors,
      settings.episode_steps,
      settings.terminate_on_fall,
      self.record_traces,
      step_type,
      discount,
      *episode,
    )
    return StepResult(
      reward,
      step_type,
      discount,
      StepStatus.CHECK if check else StepStatus.STEPPED,
    )

  # ----------------------------------------------------------- observations --
  def states(self, rows: np.ndarray | slice) -> np.ndarray:
    """(m, state size) a copy of the flat states of rats `rows`."""
    return self.episode.state[rows].copy()
