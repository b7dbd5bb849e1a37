"""B rats stepping in lockstep behind one dm_env interface.

Shaped like EnvPool's dm_env API: specs, actions and every `TimeStep` field
carry a leading batch dimension, and `step(action, env_id)` / `reset(env_id)`
may address a subset of the rats, in any order. Each rat has its own
terrain, its own random stream and its own episode end; a rat whose last
step was LAST starts a new episode when it is next stepped (EnvPool's
auto-reset), and that step ignores its action and returns FIRST.

Built from the composer task, so nothing of an episode is re-implemented:
every reset runs through the composer environment (terrain, start pose,
settling, any randomisation), and the rat's copy of the compiled model and
its `MjData` are taken from there. Every step is the task's own step rule
(`rat_suite.tasks.step_rule.StepRule`, built by the task for B rats), the
one the composer task's hooks drive with a batch of one: this class only
batches, copies models and steps the physics. So for the same seed a rat
here gives the composer environment's observations, rewards and discounts
bit for bit (`tests/test_batched.py`).

Physics runs in MuJoCo's own batch (`mujoco.batch.Batch`, persistent: one
model copy and one MjData per rat), one call a step for the rats stepped:
bit for bit a loop of `mj_step`, and an error in a simulation is raised, not
fatal.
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
from rat_suite.tasks import layout
from rat_suite.tasks import locomotion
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


def _copy_episode_model(destination, source) -> None:
  for name in EPISODE_MODEL_FIELDS:
    if name.startswith('opt.'):
      setattr(destination.opt, name[4:], getattr(source.opt, name[4:]))
    else:
      np.copyto(getattr(destination, name), getattr(source, name))


_FIRST = int(dm_env.StepType.FIRST)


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
    self._n_substeps = round(
      env.control_timestep() / physics.model.opt.timestep
    )
    self._action_size = task.controller.action_size
    self._include_phases = task.include_phases
    self._rule = task.make_step_rule(batch_size, record_gait=record_gait)
    # Every rat starts a new episode at its first step (or reset).
    self._rule.episode.ended[:] = True
    sequence = np.random.SeedSequence(seed)
    self._random_states = [
      np.random.RandomState(np.random.MT19937(child))
      for child in sequence.spawn(batch_size)
    ]
    self._models = [copy.copy(physics.model.ptr) for _ in range(batch_size)]
    # Each rat's obstacle height (`reset`'s obstacle_heights): kept for the
    # episodes it starts by itself after its last step.
    self._obstacle_heights: list[float | None] = [None] * batch_size
    # MuJoCo's own batch steps every rat in one call, each rat on its own
    # model and, being persistent, its own MjData: bit for bit a loop of
    # mj_step (tests/test_batched.py), and an error in one simulation is
    # raised, not fatal. One thread: the ARS workers are processes already.
    self._batch = mujoco_batch.Batch(
      physics.model.ptr, batch_size, nthread=1, persistent=True
    )
    self._batch.set_models(self._models)
    self._batch.reset()
    self._ctrl = self._batch.bind('ctrl')
    self._sensordata = self._batch.bind('sensordata')
    self._scratch = mujoco.MjData(physics.model.ptr)
    self._all_ids = np.arange(batch_size, dtype=np.int64)
    self._all_ids.setflags(write=False)

  # ------------------------------------------------------------------ specs --
  @property
  def batch_size(self) -> int:
    return self._batch_size

  @property
  def task(self) -> locomotion.Locomotion:
    return self._task

  @property
  def rule(self) -> step_rule.StepRule:
    """The rats' step rule (its `episode` arrays hold each rat's episode)."""
    return self._rule

  @property
  def physics_batch(self) -> mujoco_batch.Batch:
    """MuJoCo's batch of the rats' simulations (`step` advances them all):
    for timing the physics alone, as `benchmark --breakdown` does."""
    return self._batch

  def observation_spec(self) -> dict[str, specs.Array]:
    return {
      name: specs.Array((self._batch_size, size), np.float64, name)
      for name, size in layout.observation_sizes(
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
    return ids.astype(np.int64)

  def reset(
    self,
    env_id=None,
    seeds: Sequence[int] | None = None,
    obstacle_heights: Sequence[float | None] | None = None,
  ) -> dm_env.TimeStep:
    """Starts new episodes for the rats `env_id` (default: all).

    Args:
      env_id: Rat indices; None for all.
      seeds: One seed per rat: its episode then has the terrain (and any
        initial noise) that `env.random_state.seed(seed); env.reset()` gives
        the composer environment. None continues each rat's own stream.
      obstacle_heights: One per rat: the height of the scene's tallest
        obstacles in its episodes (`Locomotion.obstacle_height`, a
        curriculum's level), None for the scene as designed; kept for the
        episodes the rat starts by itself. None: every rat's None.
    """
    ids = self._ids(env_id)
    if seeds is not None and len(seeds) != len(ids):
      raise ValueError(
        f'Need one seed per rat: {len(ids)} rats, {len(seeds)} seeds.'
      )
    if obstacle_heights is not None and len(obstacle_heights) != len(ids):
      raise ValueError(
        f'Need one obstacle height per rat: {len(ids)} rats, '
        f'{len(obstacle_heights)} heights.'
      )
    for k, i in enumerate(ids.tolist()):
      self._obstacle_heights[i] = (
        None if obstacle_heights is None else obstacle_heights[k]
      )
      self._reset_one(i, None if seeds is None else seeds[k])
    return self._time_step(
      ids,
      np.full(len(ids), _FIRST, dtype=np.int32),
      np.zeros(len(ids)),
      np.ones(len(ids)),
    )

  def _reset_one(self, i: int, seed: int | None) -> None:
    env = self._env
    self._task.obstacle_height = self._obstacle_heights[i]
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
    # The episode as the composer task's rule began it (its first sensor
    # block drawn already, noise and all, from the stream copied above).
    task = self._task
    self._rule.begin_episode(
      i,
      data.sensordata,
      latency_steps=task.episode_latency_steps,
      draw=task.sensor_draw,
      ground=task.arena.episode_ground(),
      random_state=self._random_states[i],
      sensors=task.rule.episode.state[0, self._action_size + 1 :],
    )

  def step(self, action, env_id=None) -> dm_env.TimeStep:
    """Steps the rats `env_id` (default: all) with `action` (len(env_id), n).

    Rats whose last step was LAST start a new episode instead (their action
    is ignored) and return FIRST.
    """
    ids = self._ids(env_id)
    try:
      actions = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
      raise ValueError(f'Actions must be numeric, got {action!r}.') from None
    if actions.shape != (len(ids), self._action_size):
      raise ValueError(
        f'Actions have shape {actions.shape}; {len(ids)} rats of the '
        f'{self._task.controller.name!r} controller need '
        f'{(len(ids), self._action_size)}.'
      )
    restart = self._rule.episode.ended[ids]
    if not restart.any():
      result = self._step_physics(ids, actions)
      return self._time_step(
        ids, result.step_type, result.reward, result.discount
      )
    for i in ids[restart].tolist():
      self._reset_one(i, None)
    step_type = np.full(len(ids), _FIRST, dtype=np.int32)
    rewards, discount = np.zeros(len(ids)), np.ones(len(ids))
    go = ~restart
    if go.any():
      result = self._step_physics(ids[go], actions[go])
      step_type[go], rewards[go], discount[go] = (
        result.step_type,
        result.reward,
        result.discount,
      )
    return self._time_step(ids, step_type, rewards, discount)

  def _step_physics(
    self, rows: np.ndarray, actions: np.ndarray
  ) -> step_rule.StepResult:
    """The rule before the physics, the physics, the rule after it."""
    rule = self._rule
    rule.before_physics(rows, actions, self._ctrl)
    every = rows is self._all_ids
    # MuJoCo's batch takes its rats in order; each steps on its own.
    self._batch.step(
      None if every else np.sort(rows).astype(np.int32), self._n_substeps
    )
    result = rule.after_physics(rows, self._sensordata, self._contacts)
    if result.status == step_rule.StepStatus.CHECK:
      self._check_divergence(rows, result.reward)
    return result

  def _contacts(self, i: int) -> np.ndarray:
    """Rat i's active contacts' geom pairs (the body-contact fall rule)."""
    self._batch.get_data(i, self._scratch)
    # A copy: the scratch data holds the next rat's contacts after the next call.
    return self._scratch.contact.geom[: self._scratch.ncon].copy()

  def _check_divergence(self, ids: np.ndarray, rewards: np.ndarray) -> None:
    # MuJoCo resets a diverged simulation by itself and carries on; composer
    # raises instead, and so does this environment.
    # (rats, warnings, (lastinfo, number)): how many of each warning.
    counts = self._batch.warning[:, :, 1]
    steps = self._rule.episode.step_counts
    for k, i in enumerate(ids.tolist()):
      diverged = [w.name for w in _DIVERGENCE_WARNINGS if counts[i, int(w)] > 0]
      if diverged or not np.isfinite(rewards[k]):
        raise PhysicsDivergedError(
          f'The physics of rat {i} diverged '
          f'({", ".join(diverged) or "non-finite reward"}) after '
          f'{steps[i]} steps: check the policy and the model settings.'
        )

  def _time_step(self, ids, step_type, rewards, discount) -> dm_env.TimeStep:
    """The TimeStep of rats `ids`."""
    sel = slice(None) if ids is self._all_ids else ids
    phases = (
      self._task.leg_phases_batch(self._rule.episode.step_counts[sel])
      if self._include_phases
      else None
    )
    # Fresh arrays: a TimeStep must not change when the environment steps on.
    observation = layout.observations_of_state(self._rule.states(sel), phases)
    # As EnvPool: a FIRST step carries reward 0 and discount 1 (dm_env's
    # single environments give None, which an array cannot hold).
    return dm_env.TimeStep(
      step_type=step_type,
      reward=rewards,
      discount=discount,
      observation=observation,
    )

  # ---------------------------------------------------------------- metrics --
  def ground_height(self, i: int, x: float, y: float) -> float:
    """Height of rat i's own episode terrain at (x, y), in metres."""
    return float(self._rule.grounds[i](x, y))

  def episode_steps_taken(self, i: int) -> int:
    """Steps of rat i's current (or just ended) episode."""
    return int(self._rule.episode.step_counts[i])

  def episode_metrics(self, i: int) -> metrics_lib.EpisodeMetrics:
    """Metrics (`rat_suite.metrics`) of rat i's current or last episode."""
    episode = self._rule.episode
    t = int(episode.step_counts[i])
    return metrics_lib.episode_metrics(
      episode.positions[i, : t + 1],
      episode.heights[i, : t + 1],
      episode.accelerations[i, :t],
      self._task.goal_direction,
      bool(episode.fell[i]),
      self._task.control_timestep_s,
    )

  def gait_realism(self, i: int) -> metrics_lib.GaitRealism:
    """The gait-realism report of rat i's current or last episode (needs
    `record_gait=True` and a step in the episode)."""
    episode = self._rule.episode
    if episode.gait.shape[0] == 0:
      raise ValueError(
        'Build the environment with record_gait=True for the '
        'gait-realism report.'
      )
    t = int(episode.step_counts[i])
    if t == 0:
      raise ValueError(
        f"Rat {i}'s episode has no step yet: the gait-realism report needs "
        'at least one.'
      )
    trace = episode.gait[i, :t]

    def part(name):
      return trace[:, layout.READING[name]]

    model = self._models[i]
    nominal = self._task.nominal
    velocities = part('joint_velocities')
    gears = nominal.gear_ids
    torques = metrics_lib.shaft_torques(
      part('actuator_forces'),
      velocities,
      model.dof_damping[nominal.dof_ids],
      gear_slope=model.actuator_biasprm[gears, 2] if len(gears) else 0.0,
      gear_limit=model.actuator_forcerange[gears, 1] if len(gears) else 0.0,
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
