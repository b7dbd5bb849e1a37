"""B rats stepping in lockstep behind one dm_env interface.

Shaped like EnvPool's dm_env API: specs, actions and every `TimeStep` field
carry a leading batch dimension, and `step(action, env_id)` / `reset(env_id)`
may address a subset of the rats. Each rat has its own terrain, its own
random stream and its own episode end; a rat whose last step was LAST
starts a new episode when it is next stepped (EnvPool's auto-reset), and
that step ignores its action and returns FIRST.

Built from the composer task, so nothing of an episode is re-implemented:
every reset runs through the composer environment (terrain, start pose,
settling, any randomisation), and the rat's copy of the compiled model and
its `MjData` are taken from there. Every step runs the task's own step rule
(`rat_suite.tasks.step_rule`) for the whole batch. So for the same seed a rat
here gives the composer environment's observations, rewards and discounts
bit for bit (`tests/test_batched.py`).

Physics runs in MuJoCo's own batch (`mujoco.batch.Batch`, persistent: one
MjData per rat), one call a step for all rats: bit for bit a loop of
`mj_step`. The per-step rule is compiled (`rat_suite.control.kernels`), so
what a step costs beyond the physics is a few numpy calls per batch.
"""

from collections.abc import Callable
from collections.abc import Sequence
import copy

from dm_control import composer
import dm_env
from dm_env import specs
import mujoco
from mujoco import batch as mujoco_batch
import numpy as np

from rat_suite import metrics as metrics_lib
from rat_suite.control import interfaces
from rat_suite.tasks import locomotion
from rat_suite.tasks import randomisation
from rat_suite.tasks import step_rule

_DIVERGENCE_WARNINGS = (
  mujoco.mjtWarning.mjWARN_BADQACC,
  mujoco.mjtWarning.mjWARN_BADQVEL,
  mujoco.mjtWarning.mjWARN_BADQPOS,
)

# Model fields that a reset may change (terrain, randomisation), copied into a
# rat's model at each of its resets. `tests/test_batched.py` checks, field by
# field, that a rat's model equals the composer environment's after a reset.
EPISODE_MODEL_FIELDS = (
  'geom_pos',
  'geom_quat',
  'geom_size',
  'geom_rbound',
  'geom_aabb',
  'geom_friction',
  'geom_rgba',
  'geom_solref',
  'geom_solimp',
  'body_mass',
  'body_inertia',
  'body_ipos',
  'body_iquat',
  'dof_damping',
  'dof_armature',
  'dof_frictionloss',
  'jnt_stiffness',
  'actuator_gainprm',
  'actuator_biasprm',
  'actuator_forcerange',
  'actuator_ctrlrange',
  'opt.enableflags',
)


class PhysicsDivergedError(FloatingPointError):
  """The simulation of a rat blew up during an episode."""


def _model_field(model, name: str):
  if name.startswith('opt.'):
    return getattr(model.opt, name[4:])
  return getattr(model, name)


def _copy_episode_model(destination, source) -> None:
  for name in EPISODE_MODEL_FIELDS:
    if name.startswith('opt.'):
      setattr(destination.opt, name[4:], getattr(source.opt, name[4:]))
    else:
      np.copyto(getattr(destination, name), getattr(source, name))


class BatchedLocomotion(dm_env.Environment):
  """A dm_env of B rats of one rat_suite task, stepped in lockstep."""

  def __init__(
    self,
    make_env: Callable[[], composer.Environment],
    batch_size: int,
    seed: int | None = None,
    record_gait: bool = False,
  ) -> None:
    """Builds B rats.

    Args:
      make_env: Builds the composer environment (e.g. a `rat_suite.load`
        call); one is built and used for every reset.
      batch_size: B, the number of rats.
      seed: Seeds the rats' random streams (rat i draws from
        `RandomState(SeedSequence(seed).spawn(B)[i])`); None draws one.
        `reset(seeds=...)` chooses terrains explicitly instead.
      record_gait: Also record each episode's joint, servo and foot traces
        for `gait_realism` (evaluation; training leaves it off).
    """
    if (
      isinstance(batch_size, bool)
      or not isinstance(batch_size, int)
      or batch_size < 1
    ):
      raise ValueError(
        f'batch_size must be a positive integer, got {batch_size!r}.'
      )
    env = make_env()
    task = getattr(env, 'task', None)
    if not isinstance(task, locomotion.Locomotion):
      raise TypeError(
        'make_env must build a rat_suite environment (a '
        f'Locomotion task), got {type(task).__name__}.'
      )
    self._env = env
    self._task = task
    env.reset()  # Compiles, so that the index and the model exist.
    self._batch_size = batch_size
    physics = env.physics
    self._index = task.index
    self._n_substeps = round(
      env.control_timestep() / physics.model.opt.timestep
    )
    self._action_spec_one = task.controller.action_spec()
    self._action_size = task.controller.action_size
    self._include_phases = task.include_phases
    self._terminate_on_fall = task.terminate_on_fall
    self._episode_steps = task.episode_steps
    self._goal = task.goal_direction
    sequence = np.random.SeedSequence(seed)
    self._random_states = [
      np.random.RandomState(np.random.MT19937(child))
      for child in sequence.spawn(batch_size)
    ]
    self._models = [copy.copy(physics.model.ptr) for _ in range(batch_size)]
    # MuJoCo's own batch steps every rat in one call, each rat on its own
    # model and, being persistent, its own MjData: bit for bit a loop of
    # mj_step (tests/test_batched.py). One thread: the ARS workers are
    # processes already.
    self._batch = mujoco_batch.Batch(
      physics.model.ptr, batch_size, nthread=1, persistent=True
    )
    self._batch.set_models(self._models)
    self._batch.reset()
    self._ctrl = self._batch.bind('ctrl')
    self._sensordata = self._batch.bind('sensordata')
    self._state_size = mujoco.mj_stateSize(
      physics.model.ptr, mujoco.mjtState.mjSTATE_INTEGRATION
    )
    self._scratch = mujoco.MjData(physics.model.ptr)
    self._actuators = self._index.actuator_ids
    self._all_actuators_are_legs = np.array_equal(
      self._actuators, np.arange(physics.model.nu)
    )
    b, a = batch_size, self._action_size
    self._step_counts = np.zeros(b, dtype=np.int64)
    self._prev_actions = np.zeros((b, a))
    self._prev_rewards = np.zeros(b)
    self._readings = np.zeros((b, step_rule.READING_SIZE))
    self._raw = np.zeros((b, physics.model.nsensordata))
    self._needs_reset = np.ones(b, dtype=bool)
    self._all_ids = np.arange(b)
    self._all_ids.setflags(write=False)
    self._fell = np.zeros(b, dtype=bool)
    self._low_steps = np.zeros(b, dtype=np.int64)
    self._sensors = np.zeros((b, 14))
    self._draws: list[randomisation.SensorDraw | None] = [None] * b
    hold, latency = task.servo_timing
    self._servo_history = np.zeros((b, hold + latency, len(self._actuators)))
    self._timed_servos = (hold, latency) != (1, 0)
    self._latency_steps = np.zeros(b, dtype=np.int64)
    self._memory = (
      step_rule.ControllerMemory.zeros(b, a)
      if task.has_controller_memory
      else None
    )
    steps = self._episode_steps
    self._gait = (
      np.zeros((b, steps, step_rule.READING_SIZE)) if record_gait else None
    )
    # Per-episode traces for the metrics (rat_suite.metrics).
    self._positions = np.zeros((b, steps + 1, 2))
    self._heights = np.zeros((b, steps + 1))
    self._accelerations = np.zeros((b, steps, 3))

  # ------------------------------------------------------------------ specs --
  @property
  def batch_size(self) -> int:
    return self._batch_size

  @property
  def task(self) -> locomotion.Locomotion:
    return self._task

  def observation_spec(self) -> dict[str, specs.Array]:
    return {
      name: specs.Array((self._batch_size, size), np.float64, name)
      for name, size in step_rule.observation_sizes(
        self._action_size, self._include_phases
      )
    }

  def action_spec(self) -> specs.BoundedArray:
    return specs.BoundedArray(
      (self._batch_size, self._action_size), np.float64, -1.0, 1.0, 'action'
    )

  def reward_spec(self) -> specs.Array:
    return specs.Array((self._batch_size,), np.float64, 'reward')

  def discount_spec(self) -> specs.BoundedArray:
    return specs.BoundedArray(
      (self._batch_size,), np.float64, 0.0, 1.0, 'discount'
    )

  # ---------------------------------------------------------------- control --
  def _ids(self, env_id) -> np.ndarray:
    if env_id is None:
      return self._all_ids
    ids = np.asarray(env_id)
    if len(ids) == self._batch_size and np.array_equal(ids, self._all_ids):
      return self._all_ids
    if (
      ids.ndim != 1
      or not np.issubdtype(ids.dtype, np.integer)
      or (
        len(ids)
        and (
          ids.min() < 0
          or ids.max() >= self._batch_size
          or np.bincount(ids).max() > 1
        )
      )
    ):
      raise ValueError(
        f'env_id must be distinct integers in [0, '
        f'{self._batch_size}), got {env_id!r}.'
      )
    return ids

  def reset(
    self, env_id=None, seeds: Sequence[int] | None = None
  ) -> dm_env.TimeStep:
    """Starts new episodes for the rats `env_id` (default: all).

    Args:
      env_id: Rat indices; None for all.
      seeds: One seed per rat: its episode then has the terrain (and any
        initial noise) that `env.random_state.seed(seed); env.reset()` gives
        the composer environment. None continues each rat's own stream.
    """
    ids = self._ids(env_id)
    if seeds is not None and len(seeds) != len(ids):
      raise ValueError(
        f'Need one seed per rat: {len(ids)} rats, {len(seeds)} seeds.'
      )
    for k, i in enumerate(ids):
      self._reset_one(i, None if seeds is None else seeds[k])
    return self._time_step(
      ids,
      first=np.ones(len(ids), dtype=bool),
      rewards=np.zeros(len(ids)),
      last=np.zeros(len(ids), dtype=bool),
    )

  def _reset_one(self, i: int, seed: int | None) -> None:
    env = self._env
    if seed is None:
      env.random_state.set_state(self._random_states[i].get_state())
    else:
      env.random_state.seed(seed)
    env.reset()
    self._random_states[i].set_state(env.random_state.get_state())
    model, data = self._models[i], env.physics.data.ptr
    _copy_episode_model(model, env.physics.model.ptr)
    # A fresh MjData for the rat (mj_resetData), then the composer reset's
    # whole integration state, warm start included: its next step is the
    # composer environment's next step.
    self._batch.reset(np.array([i], dtype=np.int32))
    mujoco.mj_getState(
      model, data, self._batch.state[i], mujoco.mjtState.mjSTATE_INTEGRATION
    )
    self._raw[i] = data.sensordata
    self._readings[i] = self._raw[i, self._index.reading]
    self._step_counts[i] = 0
    self._prev_actions[i] = 0.0
    self._prev_rewards[i] = 0.0
    self._needs_reset[i] = False
    self._fell[i] = False
    self._low_steps[i] = 0
    self._servo_history[i] = 0.0
    if self._memory is not None:
      self._memory.clear(i)
    self._latency_steps[i] = self._task.episode_latency_steps
    self._draws[i] = self._task.sensor_draw
    self._sensors[i] = (
      self._task.state_sensors[0]
      if self._task.adds_sensor_noise
      else step_rule.state_sensors(self._readings[i : i + 1])[0]
    )
    reading = self._readings[i]
    self._positions[i, 0] = reading[step_rule.READING['torso_position']][:2]
    self._heights[i, 0] = reading[step_rule.READING['torso_position']][2]

  def step(self, action, env_id=None) -> dm_env.TimeStep:
    """Steps the rats `env_id` (default: all) with `action` (len(env_id), n).

    Rats whose last step was LAST start a new episode instead (their action
    is ignored) and return FIRST.
    """
    ids = self._ids(env_id)
    actions = self._validate(action, len(ids))
    restart = self._needs_reset[ids]
    if restart.any():
      for i in ids[restart]:
        self._reset_one(i, None)
      go, actions_go = ids[~restart], actions[~restart]
    else:
      go, actions_go = ids, actions
    # Every rat at once (training runs whole epochs in lockstep): plain
    # slices, several times cheaper than fancy indexing.
    sel = slice(None) if go is self._all_ids else go
    rewards = np.zeros(len(ids))
    last = np.zeros(len(ids), dtype=bool)
    if len(go):
      task = self._task
      steps_go = self._step_counts[sel]
      if self._memory is None:
        targets = task.joint_targets_batch(actions_go, steps_go)
      else:
        memory = self._memory.take(sel)
        targets = task.joint_targets_batch(actions_go, steps_go, memory)
        if not isinstance(sel, slice):  # A slice's views are updated already.
          self._memory.put(sel, memory)
      if self._timed_servos:
        history = self._servo_history[sel]
        targets = task.servo_commands(
          targets, history, steps_go, self._latency_steps[sel]
        )
        self._servo_history[sel] = history
      touching = None
      if task.body_contact_is_fall:
        touching = np.zeros(len(go), dtype=bool)
      if self._all_actuators_are_legs:
        self._ctrl[sel] = targets
      else:
        self._ctrl[np.ix_(go, self._actuators)] = targets
      self._batch.step(
        None if isinstance(sel, slice) else go.astype(np.int32),
        self._n_substeps,
      )
      raw = self._sensordata[sel]
      if touching is not None:
        for k, i in enumerate(go.tolist()):
          self._batch.get_data(i, self._scratch)
          touching[k] = task.body_touching(self._scratch)
      outcome = task.step_outcome(raw, self._low_steps[sel], touching)
      readings = outcome.readings
      self._readings[sel] = readings
      self._low_steps[sel] = outcome.low_steps
      if task.adds_sensor_noise:
        self._sensors[sel] = task.noisy_state_sensors(
          readings,
          [self._draws[i] for i in go],
          [self._random_states[i] for i in go],
        )
      else:
        self._sensors[sel] = step_rule.state_sensors(readings)
      self._prev_actions[sel] = actions_go
      self._prev_rewards[sel] = outcome.reward
      counts = steps_go + 1
      self._step_counts[sel] = counts
      position = readings[:, step_rule.READING['torso_position']]
      acceleration = readings[:, step_rule.READING['accelerometer']]
      t = int(counts[0])
      if sel is not go or (counts == t).all():
        # Lockstep: one time index for the whole batch.
        rows = sel
        self._positions[rows, t] = position[:, :2]
        self._heights[rows, t] = position[:, 2]
        self._accelerations[rows, t - 1] = acceleration
        if self._gait is not None:
          self._gait[rows, t - 1] = readings
      else:
        self._positions[go, counts] = position[:, :2]
        self._heights[go, counts] = position[:, 2]
        self._accelerations[go, counts - 1] = acceleration
        if self._gait is not None:
          self._gait[go, counts - 1] = readings
      fell = outcome.fallen
      self._fell[sel] |= fell
      ended = counts >= self._episode_steps
      if self._terminate_on_fall:
        ended = ended | fell
      self._needs_reset[sel] = ended
      if ended.any() or not np.isfinite(outcome.reward).all():
        self._check_divergence(go, outcome.reward)
      if len(go) == len(ids):
        rewards, last = outcome.reward.copy(), ended.copy()
      else:
        rewards[~restart] = outcome.reward
        last[~restart] = ended
    return self._time_step(ids, first=restart, rewards=rewards, last=last)

  def _validate(self, action, n: int) -> np.ndarray:
    try:
      actions = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
      raise ValueError(f'Actions must be numeric, got {action!r}.') from None
    if actions.shape != (n, self._action_size):
      raise ValueError(
        f'Actions have shape {actions.shape}; {n} rats of the '
        f'{self._task.controller.name!r} controller need '
        f'{(n, self._action_size)}.'
      )
    if not np.all((actions >= -1.0) & (actions <= 1.0)):
      # NaN fails both comparisons: `validate_action` names it, row by row.
      actions = np.stack(
        [
          interfaces.validate_action(row, self._action_spec_one)
          for row in actions
        ]
      )
    return actions

  def _check_divergence(self, ids: np.ndarray, rewards: np.ndarray) -> None:
    # MuJoCo resets a diverged simulation by itself and carries on; composer
    # raises instead, and so does this environment.
    counts = self._batch.warning[:, :, 0]  # (rats, warnings): how many.
    for k, i in enumerate(ids.tolist()):
      diverged = [w.name for w in _DIVERGENCE_WARNINGS if counts[i, int(w)] > 0]
      if diverged or not np.isfinite(rewards[k]):
        raise PhysicsDivergedError(
          f'The physics of rat {i} diverged '
          f'({", ".join(diverged) or "non-finite reward"}) after '
          f'{self._step_counts[i]} steps: check the policy and the model '
          'settings.'
        )

  def _time_step(self, ids, first, rewards, last) -> dm_env.TimeStep:
    sel = slice(None) if ids is self._all_ids else ids
    step_type = np.full(len(ids), int(dm_env.StepType.MID), dtype=np.int32)
    discount = np.ones(len(ids))
    if last.any():
      step_type[last] = dm_env.StepType.LAST
      if self._terminate_on_fall:
        discount[last & self._fell[sel]] = 0.0
    if first.any():
      step_type[first] = dm_env.StepType.FIRST
    phases = (
      self._task.leg_phases_batch(self._step_counts[sel])
      if self._include_phases
      else None
    )
    # Copies: a TimeStep must not change when the environment steps on.
    observation = step_rule.observations(
      self._prev_actions[sel],
      self._prev_rewards[sel],
      self._sensors[sel].copy(),
      phases,
    )
    # As EnvPool: a FIRST step carries reward 0 and discount 1 (dm_env's
    # single environments give None, which an array cannot hold).
    return dm_env.TimeStep(
      step_type=step_type,
      reward=rewards,
      discount=discount,
      observation=observation,
    )

  # ---------------------------------------------------------------- metrics --
  def episode_steps_taken(self, i: int) -> int:
    """Steps of rat i's current (or just ended) episode."""
    return int(self._step_counts[i])

  def episode_metrics(self, i: int) -> metrics_lib.EpisodeMetrics:
    """Metrics (`rat_suite.metrics`) of rat i's current or last episode."""
    t = int(self._step_counts[i])
    return metrics_lib.episode_metrics(
      self._positions[i, : t + 1],
      self._heights[i, : t + 1],
      self._accelerations[i, :t],
      self._goal,
      bool(self._fell[i]),
      self._task.control_timestep_s,
    )

  def gait_realism(self, i: int) -> metrics_lib.GaitRealism:
    """The gait-realism report of rat i's current or last episode (needs
    `record_gait=True`)."""
    if self._gait is None:
      raise ValueError(
        'Build the environment with record_gait=True for the '
        'gait-realism report.'
      )
    t = int(self._step_counts[i])
    trace = self._gait[i, :t]

    def part(name):
      return trace[:, step_rule.READING[name]]

    model = self._models[i]
    nominal = self._task.nominal
    velocities = part('joint_velocities')
    torques = metrics_lib.shaft_torques(
      part('actuator_forces'), velocities, model.dof_damping[nominal.dof_ids]
    )
    touch = part('foot_touch')
    mass = float(model.body_mass[nominal.body_ids].sum())
    return metrics_lib.gait_realism(
      part('joint_angles'),
      velocities,
      torques,
      touch,
      part('foot_positions').reshape(t, -1, 3),
      self._task.control_timestep_s,
      mass,
      self.episode_metrics(i).advance_distance,
      self._task.walker.servo.max_speed,
    )

  def close(self) -> None:
    self._env.close()
