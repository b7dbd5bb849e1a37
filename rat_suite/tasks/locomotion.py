"""Walk forward: the paper's locomotion task as a composer `Task`.

Shaped like dm_control's `locomotion.tasks.corridors.RunThroughCorridor`:
`__init__` attaches the walker and enables the observables, episode logic
lives in the composer hooks. The action goes through a pluggable action
interface (`rat_suite.control.interfaces`): the task never cares whether the
policy chose Bezier parameters, foot positions or joint angles.

Per-step work reads the physics through `PhysicsIndex`, a table of integer
addresses built once per compile, so that the composer path and the fast
training rollout (`rat_suite.rollout`) share the same code and the same cost.
"""

import dataclasses
from typing import Mapping, Sequence

from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs
import numpy as np

from rat_suite.arenas import floors
from rat_suite.control import interfaces
from rat_suite.control import kinematics
from rat_suite.tasks import falls
from rat_suite.tasks import rewards
from rat_suite.walkers import rat as rat_walker
from rat_suite.walkers import rat_constants as consts

DEFAULT_PHYSICS_TIMESTEP = 0.002
DEFAULT_CONTROL_TIMESTEP = 0.002
DEFAULT_EPISODE_STEPS = 5000

STATE_OBSERVABLES = ('prev_action', 'prev_reward', 'rat/sensors_world_linvel',
                     'rat/sensors_gyro', 'rat/sensors_framequat',
                     'rat/sensors_foot_touch')
"""The paper's state (Eq. 6) in its order: 12 + 1 + 3 + 3 + 4 + 4 = 27 values
with the 12-D Bezier action."""

PHASE_OBSERVABLE = 'leg_phases'
"""The 4 leg phases, which the paper's code also fed the policy (31 values)."""

_STATE_SENSOR_SIZES = 3 + 3 + 4 + 4


def state_size(action_size: int, include_phases: bool = False) -> int:
  """Length of the flat state for an action of `action_size` values."""
  return action_size + 1 + _STATE_SENSOR_SIZES + (4 if include_phases else 0)


def flat_state(observation: Mapping[str, np.ndarray],
               include_phases: bool | None = None) -> np.ndarray:
  """The flat state vector the policy consumes (Eq. 6), from an observation.

  Args:
    observation: A composer observation dict from a rat_suite environment.
    include_phases: Append the leg phases; None appends them when present.
  """
  keys = list(STATE_OBSERVABLES)
  if include_phases or (include_phases is None and
                        PHASE_OBSERVABLE in observation):
    keys.append(PHASE_OBSERVABLE)
  missing = [k for k in keys if k not in observation]
  if missing:
    raise KeyError(f'Observation lacks {missing}; it has {sorted(observation)}.')
  return np.concatenate([np.asarray(observation[k], dtype=np.float64).ravel()
                         for k in keys])


@dataclasses.dataclass(frozen=True)
class PhysicsIndex:
  """Integer addresses of everything the task reads or writes each step."""
  actuator_ids: np.ndarray
  world_linvel: slice
  gyro: slice
  framequat: slice
  accelerometer: slice
  foot_touch: np.ndarray
  torso_body_id: int
  body_geom_mask: np.ndarray

  @classmethod
  def build(cls, physics, walker: rat_walker.Rat) -> 'PhysicsIndex':
    def sensor_slice(sensor) -> slice:
      binding = physics.bind(sensor)
      start = int(binding.adr)
      return slice(start, start + int(binding.dim))
    return cls(
        actuator_ids=np.asarray(physics.bind(walker.actuators).element_id),
        world_linvel=sensor_slice(walker.world_linvel_sensor),
        gyro=sensor_slice(walker.gyro_sensor),
        framequat=sensor_slice(walker.framequat_sensor),
        accelerometer=sensor_slice(walker.accelerometer_sensor),
        foot_touch=np.asarray(physics.bind(walker.foot_touch_sensors).adr),
        torso_body_id=int(physics.bind(walker.root_body).element_id),
        body_geom_mask=_mask(physics.model.ngeom,
                             physics.bind(walker.body_geoms).element_id))


def _mask(size: int, ids) -> np.ndarray:
  mask = np.zeros(size, dtype=bool)
  mask[np.asarray(ids)] = True
  return mask


def forward_velocity(data, index: PhysicsIndex,
                     goal_direction: np.ndarray) -> float:
  """v = V_vel . u_dir: IMU world-frame velocity along the goal direction."""
  linvel = data.sensordata[index.world_linvel]
  return float(linvel[0] * goal_direction[0] + linvel[1] * goal_direction[1])


def torso_up_z(data, index: PhysicsIndex) -> float:
  """World z component of the torso's up axis."""
  return float(data.xmat[index.torso_body_id, 8])


def body_touches_ground(data, index: PhysicsIndex) -> bool:
  """Whether a trunk or head geom of the rat is in contact with anything."""
  ncon = data.ncon
  if ncon == 0:
    return False
  return falls.contacts_touch_any(data.contact.geom[:ncon], index.body_geom_mask)


def standing_joint_angles() -> np.ndarray:
  """The 8 servo angles that put every foot at its neutral point."""
  feet = np.asarray(consts.NEUTRAL_FOOT_POSITION, dtype=np.float64)
  return kinematics.inverse_kinematics(feet).angles.ravel()


def standing_height() -> float:
  """Height of the torso origin above flat ground in the standing pose."""
  fore = -consts.NEUTRAL_FOOT_POSITION[0][1] - consts.HIP_POSITIONS[0][2]
  return fore + consts.FOOT_RADIUS


class Locomotion(composer.Task):
  """Walk along the goal direction as fast as the reward allows.

  Timing follows the paper's experiments: the policy acts at every 2 ms
  physics step and an episode lasts 5000 steps (10 s). Both are settings.
  An episode ends early, with discount 0, when the rat falls (see
  `falls.has_fallen`); the paper's code had no such check, so
  `terminate_on_fall=False` restores its behaviour. At the step limit the
  episode ends with discount 1 (a time limit, not a terminal state).
  """

  def __init__(self,
               walker: rat_walker.Rat,
               arena: floors.RatArena,
               controller: interfaces.ActionInterface,
               *,
               physics_timestep: float = DEFAULT_PHYSICS_TIMESTEP,
               control_timestep: float = DEFAULT_CONTROL_TIMESTEP,
               episode_steps: int = DEFAULT_EPISODE_STEPS,
               reward_config: rewards.RewardConfig | Mapping[str, float] = (
                   rewards.RewardConfig()),
               goal_direction: Sequence[float] = (1.0, 0.0),
               terminate_on_fall: bool = True,
               max_tilt_deg: float = 60.0,
               body_contact_is_fall: bool = True,
               include_phases: bool = False,
               settle_steps: int = 50,
               initial_joint_noise: float = 0.0) -> None:
    """Builds the task.

    Args:
      walker: The rat.
      arena: The scene; the rat is attached at its `start_position`.
      controller: Turns the policy's action into the 8 servo targets.
      physics_timestep: MuJoCo timestep in seconds (the model needs 0.002 or
        less).
      control_timestep: Seconds between actions; a multiple of the physics
        timestep. The paper's code acted every physics step (0.002 s).
      episode_steps: Control steps in an episode (the paper's M = 5000).
      reward_config: W_vel, T_vel, r_p of Eq. 7: a `RewardConfig` or a
        mapping of its fields.
      goal_direction: u_dir, the (x, y) direction the rat should walk in.
      terminate_on_fall: End the episode (discount 0) when the rat falls.
      max_tilt_deg: The torso counts as tipped over beyond this tilt.
      body_contact_is_fall: A trunk or head touching the ground is a fall.
      include_phases: Add the 4 leg phases to the observation (the paper's
        code fed them, making a 31-D state).
      settle_steps: Physics steps in the standing pose before an episode
        starts, so the rat begins at rest on its feet (the paper's code: 50).
      initial_joint_noise: Std in radians of Gaussian noise on the initial
        joint angles; 0 makes every episode start from the same state.
    """
    if not isinstance(controller, interfaces.ActionInterface):
      raise TypeError('controller must be a rat_suite.control ActionInterface, '
                      f'got {type(controller).__name__}.')
    if int(episode_steps) != episode_steps or episode_steps < 1:
      raise ValueError(f'episode_steps must be a positive integer, got '
                       f'{episode_steps!r}.')
    if int(settle_steps) != settle_steps or settle_steps < 0:
      raise ValueError(f'settle_steps must be a non-negative integer, got '
                       f'{settle_steps!r}.')
    if not initial_joint_noise >= 0:
      raise ValueError('initial_joint_noise must be >= 0 radians, got '
                       f'{initial_joint_noise!r}.')
    direction = np.asarray(goal_direction, dtype=np.float64)
    if direction.shape != (2,) or not np.all(np.isfinite(direction)) or not (
        np.linalg.norm(direction) > 0):
      raise ValueError('goal_direction must be a non-zero (x, y) pair, got '
                       f'{goal_direction!r}.')

    self._walker = walker
    self._arena = arena
    self._controller = controller
    self._episode_steps = int(episode_steps)
    if isinstance(reward_config, Mapping):
      try:
        reward_config = rewards.RewardConfig(**reward_config)
      except TypeError:
        raise ValueError(
            f'reward_config has unknown fields {sorted(reward_config)}; '
            'allowed: ' + ', '.join(
                f.name for f in dataclasses.fields(rewards.RewardConfig)) +
            '.') from None
    if not isinstance(reward_config, rewards.RewardConfig):
      raise ValueError('reward_config must be a RewardConfig or a mapping of '
                       f'its fields, got {type(reward_config).__name__}.')
    self._reward_config = reward_config
    self._goal_direction = direction / np.linalg.norm(direction)
    self._terminate_on_fall = bool(terminate_on_fall)
    self._min_up_z = falls.max_tilt_to_min_up_z(max_tilt_deg)
    self._body_contact_is_fall = bool(body_contact_is_fall)
    self._include_phases = bool(include_phases)
    self._settle_steps = int(settle_steps)
    self._initial_joint_noise = float(initial_joint_noise)
    self._standing_angles = standing_joint_angles()

    start_x, start_y = arena.start_position
    frame = arena.add_free_entity(walker)
    frame.pos = (start_x, start_y, 0.0)
    self.set_timesteps(control_timestep=control_timestep,
                       physics_timestep=physics_timestep)
    self._control_timestep_s = float(control_timestep)

    self._action_size = controller.action_size
    self._prev_action = np.zeros(self._action_size)
    self._prev_reward = np.zeros(1)
    self._reward_terms = {'forward_velocity': 0.0, 'overspeed_penalty': 0.0}
    self._step_count = 0
    self._fallen = False
    self._index: PhysicsIndex | None = None
    self._action_spec = controller.action_spec()

    for name in ('sensors_world_linvel', 'sensors_gyro', 'sensors_framequat',
                 'sensors_foot_touch'):
      getattr(walker.observables, name).enabled = True
    self._task_observables = {
        'prev_action': observable.Generic(lambda _: self._prev_action.copy()),
        'prev_reward': observable.Generic(lambda _: self._prev_reward.copy()),
        PHASE_OBSERVABLE: observable.Generic(
            lambda _: self._controller.leg_phases(self._elapsed_time())),
    }
    self._task_observables['prev_action'].enabled = True
    self._task_observables['prev_reward'].enabled = True
    self._task_observables[PHASE_OBSERVABLE].enabled = self._include_phases

  # Properties used by environments, scripts and the fast rollout path.
  @property
  def root_entity(self) -> floors.RatArena:
    return self._arena

  @property
  def walker(self) -> rat_walker.Rat:
    return self._walker

  @property
  def arena(self) -> floors.RatArena:
    return self._arena

  @property
  def controller(self) -> interfaces.ActionInterface:
    return self._controller

  @property
  def task_observables(self):
    return self._task_observables

  @property
  def reward_config(self) -> rewards.RewardConfig:
    return self._reward_config

  @property
  def goal_direction(self) -> np.ndarray:
    return self._goal_direction.copy()

  @property
  def episode_steps(self) -> int:
    return self._episode_steps

  @property
  def settle_steps(self) -> int:
    return self._settle_steps

  @property
  def terminate_on_fall(self) -> bool:
    return self._terminate_on_fall

  @property
  def include_phases(self) -> bool:
    return self._include_phases

  @property
  def state_size(self) -> int:
    return state_size(self._action_size, self._include_phases)

  @property
  def index(self) -> PhysicsIndex:
    if self._index is None:
      raise RuntimeError('The physics index exists once the environment has '
                         'compiled the model: call env.reset() first.')
    return self._index

  @property
  def reward_terms(self) -> Mapping[str, float]:
    """The named terms of the last reward, for logging."""
    return dict(self._reward_terms)

  @property
  def step_count(self) -> int:
    return self._step_count

  @property
  def fallen(self) -> bool:
    return self._fallen

  def _elapsed_time(self) -> float:
    return self._step_count * self._control_timestep_s

  def action_spec(self, physics) -> specs.BoundedArray:
    del physics
    return self._action_spec

  # Episode logic.
  def after_compile(self, physics, random_state) -> None:
    del random_state
    self._index = PhysicsIndex.build(physics, self._walker)

  def initialize_episode(self, physics, random_state) -> None:
    self._arena.regenerate_terrain(physics, random_state)
    angles = self._standing_angles
    if self._initial_joint_noise > 0:
      angles = angles + random_state.normal(0, self._initial_joint_noise,
                                            size=angles.shape)
    start_x, start_y = self._arena.start_position
    ground = self._arena.ground_height(start_x, start_y)
    self._walker.set_pose(
        physics,
        position=(start_x, start_y, ground + standing_height() + 0.001),
        quaternion=(1.0, 0.0, 0.0, 0.0))
    self._walker.set_velocity(physics, velocity=np.zeros(3),
                              angular_velocity=np.zeros(3))
    physics.bind(self._walker.observable_joints).qpos = angles
    physics.bind(self._walker.observable_joints).qvel = 0.0
    physics.data.ctrl[self.index.actuator_ids] = self._standing_angles
    for _ in range(self._settle_steps):
      physics.step()
    self._prev_action = np.zeros(self._action_size)
    self._prev_reward = np.zeros(1)
    self._reward_terms = {'forward_velocity': 0.0, 'overspeed_penalty': 0.0}
    self._step_count = 0
    self._fallen = False

  def before_step(self, physics, action, random_state) -> None:
    del random_state
    action = interfaces.validate_action(action, self._action_spec)
    targets = self._controller.joint_targets(action, self._elapsed_time())
    physics.data.ctrl[self.index.actuator_ids] = targets
    self._prev_action = action

  def after_step(self, physics, random_state) -> None:
    del random_state
    data = physics.data
    index = self.index
    velocity = forward_velocity(data, index, self._goal_direction)
    self._reward_terms = rewards.reward_terms(velocity, self._reward_config)
    self._prev_reward[0] = rewards.thresholded_velocity_reward(
        velocity, self._reward_config)
    self._step_count += 1
    self._fallen = self.rat_has_fallen(data)

  def rat_has_fallen(self, data) -> bool:
    """Whether the rat is down now (see `falls.has_fallen`)."""
    index = self.index
    return falls.has_fallen(
        torso_up_z(data, index), body_touches_ground(data, index),
        self._min_up_z, self._body_contact_is_fall)

  def get_reward(self, physics) -> float:
    del physics
    return float(self._prev_reward[0])

  def should_terminate_episode(self, physics) -> bool:
    del physics
    return ((self._terminate_on_fall and self._fallen) or
            self._step_count >= self._episode_steps)

  def get_discount(self, physics) -> float:
    del physics
    return 0.0 if (self._terminate_on_fall and self._fallen) else 1.0
