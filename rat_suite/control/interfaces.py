"""Action interfaces: what an action in [-1, 1]^n means to the rat's servos.

Stateless and composer-agnostic: the locomotion task and the fast training
rollout call the same objects. Each turns a valid action and the elapsed
episode time (step index * control timestep) into the 8 servo targets, in
`rat_constants.ACTUATOR_NAMES` order.

  'bezier'         12-D, the paper's generator (Sec. IV-C; `generators`).
  'rahme'          10-D, Rahme et al.'s: Hyun's curve scaled by a0 (stride)
                   and a1 (clearance), plus (x, y) residuals per leg.
  'foot_position'  8-D, each foot's target = neutral + a * box half-extents
                   (the paper's ARS-pos baseline), through the IK.
  'joint'          8-D, a mapped linearly onto each servo's JOINT_RANGES (the
                   ARS-end baseline; the authors used tanh * pi/2, which
                   exceeds this robot's ranges).

The interfaces assume a finite action of the right shape within the bounds:
the task checks it with `validate_action`. `make_interface(name, config)`
builds one from its settings; `default_config(name)` lists them all.
"""

import abc
import math
from typing import Sequence

from dm_env import specs
import ml_collections
import numpy as np

from rat_suite.control import fast_path
from rat_suite.control import generators
from rat_suite.control import kinematics
from rat_suite.control import phase
from rat_suite.walkers import rat_constants

INTERFACE_NAMES = ('bezier', 'rahme', 'foot_position', 'joint')

DEFAULT_RESIDUAL_SCALE = 0.01
"""Rahme residual scale in metres. Rahme et al. used 0.015 m on a robot whose
legs are about 3 times longer; scaling by leg length would give about 5 mm,
which could not lift a foot over this project's 1 cm obstacles. 1 cm is the
template's swing clearance and obstacle size: residuals can double the
clearance or cancel it, and move a foot by a third of the half stride."""

DEFAULT_BOX_HALF_EXTENTS = (0.035, 0.02)
"""Foot-position box half-extents (x, y) in metres around the neutral point.
The authors' 0.05 m in both axes reaches 0.1 m below the hip, far outside this
leg's 0.066 m reach; this box is mostly inside it (its lower corners are not,
and are clamped by the IK)."""

_NEUTRAL = np.asarray(rat_constants.NEUTRAL_FOOT_POSITION, dtype=np.float64)


def make_action_spec(size: int) -> specs.BoundedArray:
  """The spec every interface uses: shape (size,), float64, [-1, 1]."""
  return specs.BoundedArray(shape=(size,), dtype=np.float64, minimum=-1.0,
                            maximum=1.0, name='action')


def validate_action(action, spec: specs.BoundedArray) -> np.ndarray:
  """Checks an action against its spec; returns it as float64, clipped.

  Documented behaviour: a wrong shape or a non-finite value is an error (it
  means a broken policy); a finite value outside the bounds is clipped to
  them (a linear policy without tanh can overshoot, and the generators'
  ranges assume [-1, 1]). An action already valid is returned as is (the
  same array when it is float64): do not write into it afterwards.

  Raises:
    ValueError: naming the problem: not numeric, wrong shape, NaN or inf.
  """
  try:
    array = np.asarray(action, dtype=np.float64)
  except (TypeError, ValueError):
    raise ValueError(
        f'Action must be numeric, got {action!r}.') from None
  if array.shape != tuple(spec.shape):
    raise ValueError(f'Action has shape {array.shape}, but {spec.name!r} '
                     f'expects shape {tuple(spec.shape)}.')
  minimum, maximum = spec.minimum, spec.maximum
  if minimum.ndim == 0 and maximum.ndim == 0:
    # The common case, in plain floats (about 1 us against 3 us for numpy):
    # NaN fails every comparison, so it takes the slow path below.
    low, high = float(minimum), float(maximum)
    if all(low <= value <= high for value in array.ravel().tolist()):
      return array
  finite = np.isfinite(array)
  if not finite.all():
    bad = np.flatnonzero(~finite).tolist()
    raise ValueError(f'Action has non-finite values (NaN or inf) at indices '
                     f'{bad}: {array.tolist()}.')
  return np.clip(array, minimum, maximum)


class ActionInterface(abc.ABC):
  """How an action in [-1, 1]^n becomes the 8 servo targets."""

  name: str

  def __init__(self, action_size: int, clock: phase.GaitClock):
    self._spec = make_action_spec(action_size)
    self._clock = clock

  def action_spec(self) -> specs.BoundedArray:
    """Shape (n,), float64, bounds [-1, 1], name 'action'."""
    return self._spec

  @property
  def action_size(self) -> int:
    return self._spec.shape[0]

  @property
  def clock(self) -> phase.GaitClock:
    return self._clock

  def leg_phases(self, time_s: float) -> np.ndarray:
    """Phases (4,) in [0, 2) of the gait clock (every interface has one)."""
    return self._clock.phases(time_s)

  def joint_targets(self, action: np.ndarray, time_s: float) -> np.ndarray:
    """Servo targets (8,) in radians, ACTUATOR_NAMES order (not clipped to
    JOINT_RANGES: the servos' ctrlrange does that)."""
    return self.joint_targets_batch(
        np.asarray(action, dtype=np.float64)[None],
        np.array([float(time_s)]))[0]

  def joint_targets_and_clamped(
      self, action: np.ndarray, time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Servo targets (8,) and, per leg (4,), whether the IK clamped its foot
    target into the workspace (always False for 'joint')."""
    joints, clamped = self.joint_targets_and_clamped_batch(
        np.asarray(action, dtype=np.float64)[None],
        np.array([float(time_s)]))
    return joints[0], clamped[0]

  def joint_targets_batch(self, actions: np.ndarray,
                          times_s: np.ndarray) -> np.ndarray:
    """Servo targets (B, 8) of valid actions (B, n) at episode times (B,).

    The one per-step rule of every path: a single rat is a batch of one, and
    row i never depends on the other rows (see `fast_path`).
    """
    return self.joint_targets_and_clamped_batch(actions, times_s)[0]

  def foot_targets(self, action: np.ndarray, time_s: float) -> np.ndarray:
    """Foot targets (4, 2) relative to the hips, metres, before clamping."""
    return self.foot_targets_batch(
        np.asarray(action, dtype=np.float64)[None],
        np.array([float(time_s)]))[0]

  @abc.abstractmethod
  def foot_targets_batch(self, actions: np.ndarray,
                         times_s: np.ndarray) -> np.ndarray:
    """Foot targets (B, 4, 2) relative to the hips, before clamping."""

  @abc.abstractmethod
  def joint_targets_and_clamped_batch(
      self, actions: np.ndarray,
      times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(servo targets (B, 8), clamped (B, 4)) of actions (B, n)."""


class _CurveInterface(ActionInterface):
  """An interface whose action affinely sets a foot curve (and residuals)."""

  def __init__(self, action_size: int, clock: phase.GaitClock,
               curve_vector_of_action):
    super().__init__(action_size, clock)
    self._curve_map = fast_path.AffineMap.from_function(
        curve_vector_of_action, action_size)

  @property
  def curve_map(self) -> fast_path.AffineMap:
    """action -> curve vector (see `fast_path`), e.g. for exporting."""
    return self._curve_map

  def foot_targets_batch(self, actions, times_s):
    return fast_path.foot_targets_batch(self._curve_map.batch(actions),
                                        self._clock.phases_batch(times_s))

  def joint_targets_and_clamped_batch(self, actions, times_s):
    return fast_path.curve_joint_targets_batch(actions, times_s,
                                               self._curve_map, self._clock)


class BezierInterface(_CurveInterface):
  """The paper's 12-D Bezier generator (Table I, Table II, Eq. 5)."""

  name = 'bezier'

  def __init__(self, k: float = generators.DEFAULT_K,
               convention: str = 'authors', continuity: str = 'none',
               clock: phase.GaitClock = phase.GaitClock()):
    self.parameter_map = generators.parameter_map(convention, k)
    self.convention = convention
    self.continuity = continuity  # Checked by the first `curve` below.
    super().__init__(generators.ACTION_SIZE, clock, self._curve_vector)

  def curve(self, action) -> generators.FootCurve:
    """The foot curve an action sets (direct evaluation)."""
    parameters = generators.action_to_parameters(action, self.parameter_map)
    return generators.paper_curve(parameters, self.continuity)

  def _curve_vector(self, action) -> np.ndarray:
    return fast_path.curve_vector(self.curve(action))


class RahmeInterface(_CurveInterface):
  """Rahme et al.'s 10-D generator: 2 curve parameters and 8 residuals."""

  name = 'rahme'

  def __init__(self, k: float = generators.DEFAULT_K,
               base_clearance: float | None = None,
               stance_depth: float | None = None,
               residual_scale: float = DEFAULT_RESIDUAL_SCALE,
               clock: phase.GaitClock = phase.GaitClock()):
    self.k = k
    self.base_clearance = (generators.rahme_base_clearance_in_k() * k
                           if base_clearance is None else base_clearance)
    self.stance_depth = (k * generators.AUTHORS_TEMPLATE_IN_K[11]
                         if stance_depth is None else stance_depth)
    self.residual_scale = residual_scale
    super().__init__(generators.RAHME_ACTION_SIZE, clock, self._curve_vector)

  def curve(self, action) -> generators.FootCurve:
    """The shared foot curve an action sets (without residuals)."""
    return generators.rahme_curve(action, self.k, self.base_clearance,
                                  self.stance_depth)

  def residuals(self, action) -> np.ndarray:
    """Per-leg offsets (4, 2) added to every foot target."""
    return generators.rahme_residuals(action, self.residual_scale)

  def _curve_vector(self, action) -> np.ndarray:
    return fast_path.curve_vector(self.curve(action), self.residuals(action))


class FootPositionInterface(ActionInterface):
  """8-D: foot targets neutral + a * half-extents, then IK (ARS-pos)."""

  name = 'foot_position'

  def __init__(self,
               box_half_extents: Sequence[float] = DEFAULT_BOX_HALF_EXTENTS,
               clock: phase.GaitClock = phase.GaitClock()):
    super().__init__(2 * fast_path.NUM_LEGS, clock)
    self.box_half_extents = tuple(float(e) for e in box_half_extents)
    self._offset = _NEUTRAL.ravel()
    self._slope = np.tile(self.box_half_extents, fast_path.NUM_LEGS)

  def foot_targets_batch(self, actions, times_s):
    del times_s  # The box does not move with the gait clock.
    return (self._offset + self._slope * actions).reshape(len(actions), -1, 2)

  def joint_targets_and_clamped_batch(self, actions, times_s):
    return fast_path.joint_targets_batch(
        self.foot_targets_batch(actions, times_s))


class JointInterface(ActionInterface):
  """8-D: each servo target is its action mapped linearly onto JOINT_RANGES."""

  name = 'joint'

  def __init__(self, clock: phase.GaitClock = phase.GaitClock()):
    super().__init__(len(rat_constants.ACTUATOR_NAMES), clock)
    ranges = np.asarray(rat_constants.JOINT_RANGES, dtype=np.float64)
    self._offset = ranges.mean(axis=1)
    self._slope = (ranges[:, 1] - ranges[:, 0]) / 2.0

  def foot_targets_batch(self, actions, times_s):
    """Where the feet would be at the joint targets (forward kinematics)."""
    joints = self.joint_targets_and_clamped_batch(actions, times_s)[0]
    return kinematics.forward_kinematics(joints.reshape(len(actions), -1, 2))

  def joint_targets_and_clamped_batch(self, actions, times_s):
    del times_s
    return (self._offset + self._slope * actions,
            np.zeros((len(actions), fast_path.NUM_LEGS), dtype=bool))


# ----------------------------------------------------------------- settings --

def _clock_fields() -> dict:
  return dict(period_s=phase.DEFAULT_PERIOD_S,
              duty_factor=phase.DEFAULT_DUTY_FACTOR,
              phase_offsets=phase.TROT_OFFSETS)


def _check_name(name: str) -> str:
  if name not in INTERFACE_NAMES:
    raise ValueError(f'Unknown action interface {name!r}; valid names: '
                     f'{", ".join(INTERFACE_NAMES)}.')
  return name


def default_config(name: str) -> ml_collections.ConfigDict:
  """Every setting of interface `name`, at its default.

  Fields (all interfaces): period_s (0.8), duty_factor (0.5), phase_offsets
  ((0, 1, 1, 0) for FL, FR, RL, RR). 'bezier': k (0.03 m), convention
  ('authors' | 'table_ii'), continuity ('none' | 'tie_swing_ends'). 'rahme':
  k (0.03 m, the base half stride L0), base_clearance_in_k (h0 / k, 0.3524:
  the authors' template apex), stance_depth_in_k (-0.2), residual_scale_m
  (0.01). 'foot_position': box_half_extents_m ((0.035, 0.02)). 'joint': only
  the clock.
  """
  fields = _clock_fields()
  if _check_name(name) == 'bezier':
    fields.update(k=generators.DEFAULT_K, convention='authors',
                  continuity='none')
  elif name == 'rahme':
    fields.update(
        k=generators.DEFAULT_K,
        base_clearance_in_k=generators.rahme_base_clearance_in_k(),
        stance_depth_in_k=float(generators.AUTHORS_TEMPLATE_IN_K[11]),
        residual_scale_m=DEFAULT_RESIDUAL_SCALE)
  elif name == 'foot_position':
    fields.update(box_half_extents_m=DEFAULT_BOX_HALF_EXTENTS)
  return ml_collections.ConfigDict(fields)


def _number(config, field: str, condition, requirement: str) -> float:
  value = config[field]
  try:
    number = float(value)
  except (TypeError, ValueError):
    number = math.nan
  if isinstance(value, bool) or not (math.isfinite(number) and
                                     condition(number)):
    raise ValueError(f'config.{field} must be {requirement}, got {value!r}.')
  return number


def _choice(config, field: str, allowed: tuple[str, ...]) -> str:
  if config[field] not in allowed:
    raise ValueError(f'config.{field} must be one of {", ".join(allowed)}; '
                     f'got {config[field]!r}.')
  return config[field]


def _merged_config(name: str, config) -> ml_collections.ConfigDict:
  merged = default_config(name)
  if config is None:
    return merged
  unknown = sorted(set(config.keys()) - set(merged.keys()))
  if unknown:
    raise ValueError(
        f'Unknown setting(s) {unknown} for action interface {name!r}; '
        f'allowed: {", ".join(sorted(merged.keys()))}.')
  with merged.unlocked():
    for field in config.keys():
      merged[field] = None  # Drops the default's type: checked below.
      merged[field] = config[field]
  return merged


def _clock_from(config) -> phase.GaitClock:
  try:
    offsets = tuple(config.phase_offsets)
  except TypeError:
    offsets = ()
  if len(offsets) != fast_path.NUM_LEGS:
    raise ValueError(f'config.phase_offsets must hold {fast_path.NUM_LEGS} '
                     f'numbers (FL, FR, RL, RR), got {config.phase_offsets!r}.')
  try:
    return phase.GaitClock(config.period_s, config.duty_factor, offsets)
  except ValueError as error:
    raise ValueError(f'Bad gait clock in config: {error}') from None


def make_interface(name: str,
                   config: ml_collections.ConfigDict | None = None
                   ) -> ActionInterface:
  """The action interface `name`, with `config` overriding its defaults.

  Args:
    name: One of INTERFACE_NAMES.
    config: None, or some or all of `default_config(name)`'s fields.

  Raises:
    ValueError: for an unknown name (listing the valid ones), an unknown
      setting, or a broken value (naming the field and what is allowed).
  """
  config = _merged_config(_check_name(name), config)
  clock = _clock_from(config)
  if name == 'bezier':
    return BezierInterface(
        k=_number(config, 'k', lambda k: k > 0, 'a positive length in metres'),
        convention=_choice(config, 'convention', generators.CONVENTIONS),
        continuity=_choice(config, 'continuity',
                           generators.CONTINUITY_OPTIONS),
        clock=clock)
  if name == 'rahme':
    k = _number(config, 'k', lambda k: k > 0, 'a positive length in metres')
    return RahmeInterface(
        k=k,
        base_clearance=k * _number(config, 'base_clearance_in_k',
                                   lambda h: h > 0, 'a positive number'),
        stance_depth=k * _number(
            config, 'stance_depth_in_k', lambda d: d <= 0,
            'a number <= 0 (negative presses the foot below neutral)'),
        residual_scale=_number(config, 'residual_scale_m', lambda r: r >= 0,
                               'a non-negative length in metres'),
        clock=clock)
  if name == 'foot_position':
    extents = config.box_half_extents_m
    try:
      extents = tuple(float(e) for e in extents)
    except (TypeError, ValueError):
      extents = ()
    if len(extents) != 2 or not all(math.isfinite(e) and e > 0
                                    for e in extents):
      raise ValueError(
          f'config.box_half_extents_m must be two positive lengths (x, y) in '
          f'metres, got {config.box_half_extents_m!r}.')
    return FootPositionInterface(extents, clock=clock)
  return JointInterface(clock=clock)
