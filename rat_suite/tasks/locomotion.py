"""Walk forward: the paper's locomotion task as a composer `Task`.

Shaped like dm_control's `locomotion.tasks.corridors.RunThroughCorridor`:
`__init__` attaches the walker and enables the observables, episode logic
lives in the composer hooks. The walker owns its sensors (`rat.Rat`); the
task reads them, in one gather of `layout.SensorIndex`. The action goes
through a pluggable action interface (`rat_suite.control.interfaces`): the
task never cares whether the policy chose Bezier parameters, foot positions
or joint angles.

Per-step work is a `step_rule.StepRule`, built from this task's settings:
the hooks here drive it with a batch of one, the batched environment
(`rat_suite.batched`) with B rats, so both give the same bits.
"""

from collections.abc import Mapping
from collections.abc import Sequence
from typing import Any

from dm_control import composer
from dm_control import mjcf
from dm_control.composer import variation
from dm_control.composer.observation import observable
from dm_control.composer.variation import base as variation_base
from dm_env import specs
import mujoco
import numpy as np

from rat_suite import validation
from rat_suite.arenas import floors
from rat_suite.common import fixed_order
from rat_suite.control import interfaces
from rat_suite.control import kinematics
from rat_suite.tasks import falls
from rat_suite.tasks import layout
from rat_suite.tasks import outcome
from rat_suite.tasks import randomisation as randomisation_lib
from rat_suite.tasks import rewards
from rat_suite.tasks import step_rule
from rat_suite.walkers import rat as rat_walker
from rat_suite.walkers import rat_constants as consts

DEFAULT_PHYSICS_TIMESTEP = 0.002
DEFAULT_CONTROL_TIMESTEP = 0.002
DEFAULT_EPISODE_STEPS = 5000

# The state's layout lives in `layout`; these names are the task's API.
STATE_OBSERVABLES = layout.STATE_OBSERVABLES
PHASE_OBSERVABLE = layout.PHASE_OBSERVABLE
state_size = layout.state_size
flat_state = layout.flat_state
_ROW = np.zeros(1, dtype=np.int64)  # The composer task's one rat.


def standing_joint_angles() -> np.ndarray:
  """The 8 servo angles that put every foot at its neutral point."""
  feet = np.asarray(consts.NEUTRAL_FOOT_POSITION, dtype=np.float64)
  return kinematics.inverse_kinematics(
    feet, consts.KNEE_SIGN, consts.THIGH_LENGTH, consts.SHANK_LENGTH
  ).angles.ravel()


def standing_height() -> float:
  """Height of the torso origin above flat ground in the standing pose."""
  fore = -consts.NEUTRAL_FOOT_POSITION[0][1] - consts.HIP_POSITIONS[0][2]
  return fore + consts.FOOT_RADIUS


def _check_controller(controller: object) -> None:
  if not isinstance(controller, interfaces.ActionInterface):
    raise TypeError(
      'controller must be a rat_suite.control ActionInterface, '
      f'got {type(controller).__name__}.'
    )


def _largest_latency(
  latency_steps: int | variation_base.Variation,
  max_latency_steps: int | None,
) -> int:
  """The largest servo latency an episode may have, in control steps (it
  sizes the servo buffer): the fixed latency, or a variation's bound."""
  if isinstance(latency_steps, variation_base.Variation):
    if max_latency_steps is None:
      raise ValueError(
        'max_latency_steps must be given when latency_steps '
        'is a variation: it sizes the servo buffer.'
      )
    return validation.count(max_latency_steps, 'max_latency_steps')
  fixed = validation.count(latency_steps, 'latency_steps')
  if max_latency_steps is not None:
    # Silently ignored, it would look like a bound that holds.
    raise ValueError(
      'max_latency_steps bounds a latency_steps variation only; '
      f'latency_steps is fixed at {latency_steps!r}: leave it out.'
    )
  return fixed


def _unit_goal_direction(goal_direction: Sequence[float]) -> np.ndarray:
  """u_dir of Eq. 7: the (x, y) goal scaled to length 1."""
  direction = np.asarray(goal_direction, dtype=np.float64)
  if (
    direction.shape != (2,)
    or not np.all(np.isfinite(direction))
    or not (fixed_order.norm(direction) > 0)
  ):
    raise ValueError(
      f'goal_direction must be a non-zero (x, y) pair, got {goal_direction!r}.'
    )
  return direction / fixed_order.norm(direction)


def _check_action_filter(action_filter: float) -> None:
  validation.non_negative(action_filter, 'action_filter')
  if not action_filter < 1:
    raise ValueError(
      'action_filter (the weight of the previous command) '
      f'must be in [0, 1), got {action_filter!r}.'
    )


class Locomotion(composer.Task):
  """Walk along the goal direction as fast as the reward allows.

  Timing follows the paper's experiments: the policy acts at every 2 ms
  physics step and an episode lasts 5000 steps (10 s). Both are settings.
  An episode ends early, with discount 0, when the rat falls (see
  `falls.FallRule`); the paper's code had no such check, so
  `terminate_on_fall=False` restores its behaviour. At the step limit the
  episode ends with discount 1 (a time limit, not a terminal state).
  """

  def __init__(
    self,
    walker: rat_walker.Rat,
    arena: floors.RatArena,
    controller: interfaces.ActionInterface,
    *,
    physics_timestep: float = DEFAULT_PHYSICS_TIMESTEP,
    control_timestep: float = DEFAULT_CONTROL_TIMESTEP,
    episode_steps: int = DEFAULT_EPISODE_STEPS,
    reward_config: rewards.RewardConfig = rewards.RewardConfig(),
    goal_direction: Sequence[float] = (1.0, 0.0),
    terminate_on_fall: bool = True,
    fall_rule: falls.FallRule = falls.DEFAULT_RULE,
    include_phases: bool = False,
    settle_steps: int = 50,
    initial_joint_noise: float = 0.0,
    sleep: bool = True,
    randomisation: randomisation_lib.Randomisation = randomisation_lib.OFF,
    command_period_steps: int = 1,
    latency_steps: int | variation_base.Variation = 0,
    max_latency_steps: int | None = None,
    action_filter: float = 0.0,
  ) -> None:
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
      reward_config: W_vel, T_vel, r_p of Eq. 7.
      goal_direction: u_dir, the (x, y) direction the rat should walk in.
      terminate_on_fall: End the episode (discount 0) when the rat falls.
      fall_rule: When the rat counts as fallen (`falls.RULES` has the named
        ones; `rat_suite.load` takes a name and overrides).
      include_phases: Add the 4 leg phases to the observation (the paper's
        code fed them, making a 31-D state).
      settle_steps: Physics steps in the standing pose before an episode
        starts, so the rat begins at rest on its feet (the paper's code: 50).
      initial_joint_noise: Std in radians of Gaussian noise on the initial
        joint angles; 0 makes every episode start from the same state.
      randomisation: What varies per episode (masses, foot friction, servo
        torque, speed and gain) and the sensor noise, its fields numbers or
        `composer.Variation`s drawn from the environment's random state
        (`randomisation.preset` has 'off' and 'sim2real': docs/twin.md).
      command_period_steps: The servos take a new command every this many
        control steps (zero-order hold; 10 = a 20 ms analogue servo pulse at
        2 ms steps, 1 = every step, the default).
      latency_steps: Control steps between a command and the servo acting on
        it (0, the default: at once), or a `composer.Variation` drawn (and
        rounded) per episode from the environment's random state.
      max_latency_steps: The largest latency a `latency_steps` variation may
        draw (required with one, refused without: draws are clipped to
        [0, it]).
      action_filter: Weight w of the previous command in Rahme et al.'s
        action filter, command = w * previous + (1 - w) * action (theirs:
        0.7); 0, the default, passes the action through. In [0, 1).
      sleep: Enable MuJoCo's sleeping of bodies at rest: the static terrain
        then costs no pose update each step (docs/speed.md), and a moving
        rat's trajectory is unchanged bit for bit.
    """
    _check_controller(controller)
    validation.count(episode_steps, 'episode_steps', minimum=1)
    validation.count(settle_steps, 'settle_steps')
    validation.non_negative(
      initial_joint_noise, 'initial_joint_noise (radians)'
    )
    validation.count(command_period_steps, 'command_period_steps', minimum=1)
    max_latency = _largest_latency(latency_steps, max_latency_steps)
    goal = _unit_goal_direction(goal_direction)
    _check_action_filter(action_filter)

    self._walker = walker
    self._arena = arena
    self._controller = controller
    self._episode_steps = int(episode_steps)
    self._reward_config = reward_config
    self._goal_direction = goal
    self._terminate_on_fall = bool(terminate_on_fall)
    self._fall_rule = fall_rule
    self._randomisation = randomisation
    self._hold_steps = int(command_period_steps)
    self._latency_setting = latency_steps
    self._max_latency_steps = max_latency
    # A variation's latency is drawn per episode; until then, none.
    self._latency_steps = (
      0
      if isinstance(latency_steps, variation_base.Variation)
      else int(latency_steps)
    )
    self._include_phases = bool(include_phases)
    self._settle_steps = int(settle_steps)
    self._initial_joint_noise = float(initial_joint_noise)
    self._standing_angles = standing_joint_angles()
    self._action_filter = float(action_filter)
    self._sleep = bool(sleep)

    start_x, start_y = arena.start_position
    frame = arena.add_free_entity(walker)
    frame.pos = (start_x, start_y, 0.0)
    self.set_timesteps(
      control_timestep=control_timestep, physics_timestep=physics_timestep
    )
    self._control_timestep_s = float(control_timestep)

    self._action_size = controller.action_size
    self._action_spec = controller.action_spec()
    # Built at each compile (`after_compile`): they hold model addresses.
    self._index: layout.SensorIndex | None = None
    self._rule: step_rule.StepRule | None = None
    self._sensor_draw: randomisation_lib.SensorDraw | None = None
    self._noisy = not randomisation_lib.sensor_noise_is_off(randomisation)
    self._enable_state_observables()
    self._task_observables = self._build_task_observables()

  def _enable_state_observables(self) -> None:
    """Turns on the walker's observables of the paper's state (Eq. 6); with
    sensor noise, they show the noisy values the step rule drew."""
    for name, part in layout.STATE_SENSOR_OBSERVABLES.items():
      walker_observable = getattr(
        self._walker.observables, name.split('/', 1)[1]
      )
      if self._noisy:
        walker_observable.corruptor = self._shown_sensors(part)
      walker_observable.enabled = True

  def _build_task_observables(self) -> dict[str, observable.Observable]:
    """The state's last action and reward, and the optional leg phases."""
    n = self._action_size
    task_observables = {
      'prev_action': observable.Generic(
        lambda _: self.rule.episode.state[0, :n].copy()
      ),
      'prev_reward': observable.Generic(
        lambda _: self.rule.episode.state[0, n : n + 1].copy()
      ),
      PHASE_OBSERVABLE: observable.Generic(
        lambda _: self._controller.leg_phases(self._elapsed_time())
      ),
    }
    task_observables['prev_action'].enabled = True
    task_observables['prev_reward'].enabled = True
    task_observables[PHASE_OBSERVABLE].enabled = self._include_phases
    return task_observables

  # Properties used by environments, scripts and the batched environment.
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

  def dynamics_settings(self) -> dict[str, Any]:
    """The settings of this task that change what the physics does, for the
    twin fingerprint (`rat_suite.twin`): servo timing, fall rule,
    randomisation, action filter, settling and the initial pose noise."""
    return {
      'command_period_steps': self._hold_steps,
      'latency_steps': self._latency_setting,
      'max_latency_steps': self._max_latency_steps,
      'fall_rule': self._fall_rule,
      'randomisation': self._randomisation,
      'action_filter': self._action_filter,
      'settle_steps': self._settle_steps,
      'initial_joint_noise': self._initial_joint_noise,
      'sleep': self._sleep,
    }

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
  def index(self) -> layout.SensorIndex:
    if self._index is None:
      raise RuntimeError(
        'The sensor index exists once the environment has '
        'compiled the model: call env.reset() first.'
      )
    return self._index

  @property
  def control_timestep_s(self) -> float:
    return self._control_timestep_s

  @property
  def rule(self) -> step_rule.StepRule:
    """The step rule the hooks drive (one rat), once compiled."""
    if self._rule is None:
      raise RuntimeError(
        'The step rule exists once the environment has '
        'compiled the model: call env.reset() first.'
      )
    return self._rule

  def rule_settings(self) -> step_rule.RuleSettings:
    """What this task's step rule is made of (after compiling)."""
    return step_rule.RuleSettings(
      controller=self._controller,
      index=self.index,
      control_timestep=self._control_timestep_s,
      episode_steps=self._episode_steps,
      terminate_on_fall=self._terminate_on_fall,
      numbers=outcome.outcome_numbers(
        self._goal_direction,
        self._reward_config,
        self._fall_rule,
        self._control_timestep_s,
        self._arena.max_ground_height,
      ),
      body_contact=self._fall_rule.body_contact,
      action_filter=self._action_filter,
      hold_steps=self._hold_steps,
      max_latency_steps=self._max_latency_steps,
      standing=self._standing_angles,
      noisy=self._noisy,
    )

  def make_step_rule(
    self,
    batch_size: int,
    record_traces: bool = True,
    record_gait: bool = False,
  ) -> step_rule.StepRule:
    """A step rule of this task for `batch_size` rats (after compiling)."""
    return step_rule.StepRule(
      self.rule_settings(), batch_size, record_traces, record_gait
    )

  @property
  def reward_terms(self) -> Mapping[str, float]:
    """The named terms of the last reward, for logging."""
    velocity = 0.0 if self._rule is None else self._rule.episode.velocity[0]
    return dict(rewards.reward_terms(float(velocity), self._reward_config))

  @property
  def step_count(self) -> int:
    return 0 if self._rule is None else int(self._rule.episode.step_counts[0])

  @property
  def fallen(self) -> bool:
    """Whether the last step was a fall (what ends an episode when falls
    terminate it)."""
    return self._rule is not None and bool(self._rule.episode.fallen[0])

  @property
  def obstacle_height(self) -> float | None:
    """The height of the scene's tallest obstacles from the next episode on,
    metres (the arena's: the tallest logs' proud height, the prisms' h_max);
    None: the scene as designed. A terrain curriculum's level: set it
    before `reset`. Scenes without obstacles to raise take only None."""
    return self._arena.obstacle_height

  @obstacle_height.setter
  def obstacle_height(self, height: float | None) -> None:
    self._arena.obstacle_height = height

  @property
  def fell(self) -> bool:
    """Whether the episode so far had a fall, at any step: the one meaning
    of "fell" in every result (`EpisodeMetrics.fell` of the batched
    environment is the same flag)."""
    return self._rule is not None and bool(self._rule.episode.fell[0])

  def _elapsed_time(self) -> float:
    return self.step_count * self._control_timestep_s

  def action_spec(self, physics) -> specs.BoundedArray:
    del physics
    return self._action_spec

  def leg_phases_batch(self, step_counts: np.ndarray) -> np.ndarray:
    """Leg phases (B, 4) at step indices (B,)."""
    return self._controller.clock.phases_batch(
      step_counts * self._control_timestep_s
    )

  @property
  def fall_rule(self) -> falls.FallRule:
    return self._fall_rule

  @property
  def nominal(self) -> randomisation_lib.Nominal:
    """The compiled model's own values of what randomisation changes."""
    return self._nominal

  @property
  def randomisation(self) -> randomisation_lib.Randomisation:
    return self._randomisation

  @property
  def sensor_draw(self) -> randomisation_lib.SensorDraw | None:
    """This episode's sensor bias and noise std (None without noise)."""
    return self._sensor_draw

  @property
  def standing_angles(self) -> np.ndarray:
    return self._standing_angles.copy()

  @property
  def episode_latency_steps(self) -> int:
    """This episode's servo latency in control steps."""
    return self._latency_steps

  def _shown_sensors(self, part: slice):
    start = self._action_size + 1 + part.start
    stop = self._action_size + 1 + part.stop

    def corrupt(value, random_state=None):
      del value, random_state  # The step rule drew all 14 already.
      return self.rule.episode.state[0, start:stop].copy()

    return corrupt

  # Episode logic.
  def after_compile(self, physics, random_state) -> None:
    del random_state
    self._index = layout.SensorIndex.build(physics, self._walker)
    self._nominal = randomisation_lib.Nominal.capture(physics, self._walker)
    # The composer environment has no use for the metric traces.
    self._rule = self.make_step_rule(1, record_traces=False)
    # The rule's batch of one: views of this MjData's arrays, valid until
    # the next compile (which comes back here).
    data = physics.data
    self._ctrl = data.ctrl[None]
    self._sensordata = data.sensordata[None]
    if self._sleep:
      # Sleeping skips the pose updates of bodies at rest, here the world
      # body's terrain geoms, and leaves the rat's trajectory bit for bit
      # unchanged (docs/terrains.md).
      physics.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP

  def initialize_episode(self, physics, random_state) -> None:
    self._arena.regenerate_terrain(physics, random_state)
    # In this order, so that with randomisation off the random stream
    # (terrain, joint noise) is as it always was: nothing is drawn.
    randomisation_lib.apply_model_randomisation(
      physics, self._walker, self._randomisation, self._nominal, random_state
    )
    self._sensor_draw = (
      randomisation_lib.draw_sensor_noise(self._randomisation, random_state)
      if self._noisy
      else None
    )
    if isinstance(self._latency_setting, variation_base.Variation):
      drawn = variation.evaluate(
        self._latency_setting, random_state=random_state
      )
      self._latency_steps = int(
        np.clip(np.round(drawn), 0, self._max_latency_steps)
      )
    angles = self._standing_angles
    if self._initial_joint_noise > 0:
      angles = angles + random_state.normal(
        0, self._initial_joint_noise, size=angles.shape
      )
    start_x, start_y = self._arena.start_position
    ground = self._arena.ground_height(start_x, start_y)
    self._walker.set_pose(
      physics, position=(start_x, start_y, ground + standing_height() + 0.001)
    )
    # Upright, written as it is: `set_pose(quaternion=...)` normalises with
    # np.linalg.norm, a BLAS dot (exact for this quaternion, but the one
    # BLAS call left on the step's path: docs/twin.md, section 6).
    root = mjcf.get_frame_freejoint(self._walker.mjcf_model)
    physics.bind(root).qpos[3:] = (1.0, 0.0, 0.0, 0.0)
    self._walker.set_velocity(
      physics, velocity=np.zeros(3), angular_velocity=np.zeros(3)
    )
    physics.bind(self._walker.observable_joints).qpos = angles
    physics.bind(self._walker.observable_joints).qvel = 0.0
    physics.data.ctrl[self.index.actuator_ids] = self._standing_angles
    for _ in range(self._settle_steps):
      physics.step()
    # The state the policy first sees is of the settled physics as the
    # environment's reset leaves it: dm_control's `Physics.after_reset`,
    # mj_forward with actuation disabled. The same call here (mj_forward
    # changes no state) gives that reading now.
    with physics.model.disable('actuation'):
      physics.forward()
    self.rule.begin_episode(
      0,
      physics.data.sensordata,
      latency_steps=self._latency_steps,
      draw=self._sensor_draw,
      ground=self._arena.episode_ground(),
      random_state=random_state,
    )

  def before_step(self, physics, action, random_state) -> None:
    del random_state
    try:
      actions = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
      actions = np.empty(0)
    if actions.shape != self._action_spec.shape:
      interfaces.validate_action(action, self._action_spec)  # Names it.
    del physics  # Its ctrl: `self._ctrl`.
    self.rule.before_physics(_ROW, actions[None], self._ctrl)

  def after_step(self, physics, random_state) -> None:
    del random_state  # The rule's (the environment's, as of the episode).

    def contacts(i: int) -> np.ndarray:
      del i  # The one rat.
      data = physics.data
      return data.contact.geom[: data.ncon]

    self.rule.after_physics(_ROW, self._sensordata, contacts)

  def get_reward(self, physics) -> float:
    del physics
    return float(self.rule.episode.state[0, self._action_size])

  def should_terminate_episode(self, physics) -> bool:
    del physics
    return bool(self.rule.episode.ended[0])

  def get_discount(self, physics) -> float:
    del physics
    return float(self.rule.episode.discount[0])
