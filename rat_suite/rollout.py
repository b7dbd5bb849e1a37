"""Fast episodes of a linear policy on a rat_suite environment.

Training needs tens of millions of 2 ms steps, and composer's per-step
machinery (hooks, observation buffers, checks) costs several times the
physics itself. `RolloutEngine` therefore resets through the composer
environment (so terrain, initial state and settling are exactly the task's)
and then steps MuJoCo directly, reading the state through the task's
`PhysicsIndex` and calling the same pure functions the task's hooks call:
the action interface, `forward_velocity`, the reward, the fall test.
`tests/test_rollout.py` checks that it reproduces the composer environment's
observations and rewards exactly.

An engine owns its environment: after `run`, use the environment only
through `env.reset()`.
"""

import dataclasses

from dm_control import composer
import mujoco
import numpy as np

from rat_suite import metrics as metrics_lib
from rat_suite.ars import normalizer
from rat_suite.ars import policy as policy_lib
from rat_suite.tasks import locomotion
from rat_suite.tasks import rewards


_DIVERGENCE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC,
                        mujoco.mjtWarning.mjWARN_BADQVEL,
                        mujoco.mjtWarning.mjWARN_BADQPOS)


class PhysicsDivergedError(FloatingPointError):
  """The simulation blew up during an episode."""


@dataclasses.dataclass(frozen=True)
class RolloutResult:
  """One episode: its return, length, ending, metrics and state statistics."""
  total_reward: float
  steps: int
  fell: bool
  metrics: metrics_lib.EpisodeMetrics
  observation_stats: normalizer.ObservationStats | None


class RolloutEngine:
  """Runs episodes of `a = tanh(theta^T Norm(s))` on one environment."""

  def __init__(self, env: composer.Environment) -> None:
    task = getattr(env, 'task', None)
    if not isinstance(task, locomotion.Locomotion):
      raise TypeError('RolloutEngine needs an environment from rat_suite.load '
                      f'(a locomotion task), got {type(env).__name__}.')
    self._env = env
    self._task = task
    self._action_size = task.controller.action_size
    self._state_size = task.state_size
    self._n_substeps = int(round(env.control_timestep() /
                                 env.physics.model.opt.timestep))
    self._control_timestep = env.control_timestep()
    self._reward_config = task.reward_config
    self._goal = task.goal_direction

  @property
  def env(self) -> composer.Environment:
    return self._env

  @property
  def state_size(self) -> int:
    return self._state_size

  @property
  def action_size(self) -> int:
    return self._action_size

  def run(self,
          theta: np.ndarray,
          stats: normalizer.ObservationStats,
          *,
          seed: int | None,
          max_steps: int | None = None,
          collect_stats: bool = True,
          std_floor: float = normalizer.DEFAULT_STD_FLOOR,
          constant_action: np.ndarray | None = None) -> RolloutResult:
    """Runs one episode.

    Args:
      theta: Policy weights, shape (state_size, action_size).
      stats: Normaliser statistics the policy acts with.
      seed: Seeds the environment's random state before the reset, which
        fixes the terrain and any initial noise; None continues its stream.
      max_steps: Episode length; None uses the task's `episode_steps`.
      collect_stats: Return the statistics of the states visited, for the
        ARS V2 normaliser.
      std_floor: See `normalizer.normalization_arrays`.
      constant_action: If given, this action at every step instead of the
        policy's (fixed gaits such as the pure Bezier one); theta and stats
        are then only checked.

    Returns:
      A `RolloutResult`.
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.shape != (self._state_size, self._action_size):
      raise ValueError(f'theta has shape {theta.shape}; this task needs '
                       f'{(self._state_size, self._action_size)} (state size '
                       f'x action size of the {self._task.controller.name!r} '
                       'controller).')
    if stats.size != self._state_size:
      raise ValueError(f'Normaliser statistics have {stats.size} components, '
                       f'the state has {self._state_size}.')
    steps = self._task.episode_steps if max_steps is None else int(max_steps)
    if steps < 1:
      raise ValueError(f'max_steps must be >= 1, got {max_steps!r}.')
    mean, inv_std = normalizer.normalization_arrays(stats, std_floor)
    if constant_action is not None:
      constant_action = np.asarray(constant_action, dtype=np.float64)
      if (constant_action.shape != (self._action_size,) or
          not np.all(np.abs(constant_action) <= 1.0)):
        raise ValueError(f'constant_action must be {self._action_size} '
                         'finite values in [-1, 1], got '
                         f'{constant_action!r}.')

    env = self._env
    if seed is not None:
      env.random_state.seed(seed)
    env.reset()
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    index = self._task.index
    controller = self._task.controller
    include_phases = self._task.include_phases
    sensordata = data.sensordata
    xpos = data.xpos
    torso = index.torso_body_id
    actuator_ids = index.actuator_ids
    n_substeps = self._n_substeps
    dt = self._control_timestep
    goal = self._goal
    reward_config = self._reward_config
    task = self._task
    terminate_on_fall = task.terminate_on_fall

    a = self._action_size
    state = np.zeros(self._state_size)
    sensors = slice(a + 1, a + 15)
    # Sensor addresses gathered once: linvel, gyro, quat, then the 4 touches.
    sensor_addresses = np.concatenate([
        np.arange(index.world_linvel.start, index.world_linvel.stop),
        np.arange(index.gyro.start, index.gyro.stop),
        np.arange(index.framequat.start, index.framequat.stop),
        index.foot_touch]).astype(np.intp)
    accelerometer = index.accelerometer
    work = np.empty(self._state_size)
    action = np.empty(a)
    states = np.empty((steps, self._state_size)) if collect_stats else None
    positions = np.empty((steps + 1, 2))
    heights = np.empty(steps + 1)
    accelerations = np.empty((steps, 3))
    positions[0] = xpos[torso, :2]
    heights[0] = xpos[torso, 2]

    total_reward = 0.0
    fell = False
    t = 0
    while t < steps:
      time_s = t * dt
      state[sensors] = sensordata[sensor_addresses]
      if include_phases:
        state[a + 15:] = controller.leg_phases(time_s)
      if states is not None:
        states[t] = state
      if constant_action is None:
        policy_lib.policy_action(theta, mean, inv_std, state, out=action,
                                 work=work)
      else:
        action[:] = constant_action
      data.ctrl[actuator_ids] = controller.joint_targets(action, time_s)
      mujoco.mj_step(model, data, n_substeps)
      velocity = locomotion.forward_velocity(data, index, goal)
      reward = rewards.thresholded_velocity_reward(velocity, reward_config)
      total_reward += reward
      state[:a] = action
      state[a] = reward
      t += 1
      positions[t] = xpos[torso, :2]
      heights[t] = xpos[torso, 2]
      accelerations[t - 1] = sensordata[accelerometer]
      if task.rat_has_fallen(data):
        fell = True
        if terminate_on_fall:
          break

    # MuJoCo resets a diverged simulation by itself and carries on; composer
    # raises instead, and so does this path, so that the two never differ.
    diverged = [w.name for w in _DIVERGENCE_WARNINGS
                if data.warning[w].number > 0]
    if diverged or not np.isfinite(total_reward):
      raise PhysicsDivergedError(
          f'The physics diverged ({", ".join(diverged) or "non-finite return"})'
          f' after {t} steps: check the policy weights and the model settings.')
    episode = metrics_lib.episode_metrics(
        positions[:t + 1], heights[:t + 1], accelerations[:t], goal, fell, dt)
    observation_stats = (normalizer.stats_from_batch(states[:t])
                         if states is not None else None)
    return RolloutResult(total_reward=float(total_reward), steps=t, fell=fell,
                         metrics=episode, observation_stats=observation_stats)
