"""The locomotion task's per-step rule, one object for a batch of rats.

`StepRule` is built once from the task's settings (`Locomotion.make_step_rule`)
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

The rule holds the arrays and the order; the kernels of its two halves
live by subject, `actuation` (before the physics) and `outcome` (after it).
Every kernel is elementwise along the rows: row k never depends on the
others. Numbers that cross module lines travel as NamedTuples
(`outcome.OutcomeNumbers`, `outcome.EpisodeArrays`, `ControllerArrays`,
`kernels.CurveStep`); a kernel takes a structure's fields as its last, star
parameter, which callers splat (`kernels` says why), so each structure's
fields are written once.
"""

from collections.abc import Callable
import dataclasses
import enum
from typing import NamedTuple, cast

import numpy as np

from rat_suite.control import interfaces
from rat_suite.tasks import actuation
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import outcome

ContactGeoms = Callable[[int], np.ndarray]
"""Row i -> its simulation's active contacts' geom pairs (ncon, 2)."""


class StepStatus(enum.IntEnum):
  """What the record of a step asks of its driver."""

  STEPPED = 0
  CHECK = 1
  """Some episode ended or a reward is not finite: check the physics."""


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
  numbers: outcome.OutcomeNumbers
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
    self.episode = outcome.EpisodeArrays(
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
    self.grounds: list[outcome.GroundHeight] = [lambda x, y: 0.0] * b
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
    ground: outcome.GroundHeight,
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
        sensors = outcome.noisy_state_sensors(
          reading[None], [draw], [random_state]
        )[0]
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
    torso = reading[layout.READING['torso_position']]
    episode.positions[i, 0] = torso[:2]
    episode.heights[i, 0] = torso[2]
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
    if not actuation.commands_kernel(
      rows, actions, weight, memory.commands, commands
    ):
      # Out of range or NaN: `validate_action` names it, or clips.
      spec = self._controller.action_spec()
      actions = np.stack(
        [interfaces.validate_action(row, spec) for row in actions]
      )
      actuation.commands_kernel(
        rows, actions, weight, memory.commands, commands
      )
    self._actions[:m] = actions
    episode = self.episode
    if self._curve is not None:
      targets = self._targets[:m]
      actuation.curve_targets_kernel(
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
    actuation.servo_kernel(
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
    if outcome.outcome_kernel(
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
      outcome.fix_low_candidates(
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
      sensors = outcome.noisy_state_sensors(
        readings,
        [self.draws[i] for i in ids],
        [self.random_states[i] for i in ids],
      )
    step_type = np.empty(m, dtype=np.int32)
    discount = np.empty(m)
    check = outcome.record_kernel(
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
