"""Action interfaces: what an action in [-1, 1]^n means to the rat's servos.

Stateless and composer-agnostic: the locomotion task and the fast training
rollout call the same objects. Each turns a valid action and the elapsed
episode time (step index * control timestep) into the servo targets, leg by
leg, hip before knee, for the legs of a `geometry.LegGeometry` that the
builder hands in (the rat's is `rat_constants.LEG_GEOMETRY`).

  'bezier'         12-D, the paper's generator (Sec. IV-C; `generators`).
  'rahme'          10-D, Rahme et al.'s: Hyun's curve scaled by a0 (stride)
                   and a1 (clearance), plus (x, y) residuals per leg.
  'foot_position'  8-D, each foot's target = neutral + a * box half-extents
                   (the paper's ARS-pos baseline), through the IK.
  'joint'          8-D, a mapped linearly onto each servo's joint range (the
                   ARS-end baseline; the authors used tanh * pi/2, which
                   exceeds this robot's ranges).

The interfaces assume a finite action of the right shape within the bounds:
the task checks it with `validate_action`. `make_interface(name, config,
geometry=...)` builds one from its settings; `default_config(name)` lists
them all.
"""

import abc
from collections.abc import Sequence
import dataclasses
from typing import Protocol

from dm_env import specs
import ml_collections
import numpy as np

from rat_suite import validation
from rat_suite.control import fast_path
from rat_suite.control import generators
from rat_suite.control import geometry as geometry_lib
from rat_suite.control import kernels
from rat_suite.control import kinematics
from rat_suite.control import phase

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


def make_action_spec(size: int) -> specs.BoundedArray:
  """The spec every interface uses: shape (size,), float64, [-1, 1]."""
  return specs.BoundedArray(
    shape=(size,), dtype=np.float64, minimum=-1.0, maximum=1.0, name='action'
  )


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
    raise ValueError(f'Action must be numeric, got {action!r}.') from None
  if array.shape != tuple(spec.shape):
    raise ValueError(
      f'Action has shape {array.shape}, but {spec.name!r} '
      f'expects shape {tuple(spec.shape)}.'
    )
  minimum, maximum = spec.minimum, spec.maximum
  if minimum.ndim == 0 and maximum.ndim == 0:
    # The common case, in plain floats (cheaper than numpy's calls for a
    # few values): NaN fails every comparison, so it takes the slow path.
    low, high = float(minimum), float(maximum)
    if all(low <= value <= high for value in array.ravel().tolist()):
      return array
  finite = np.isfinite(array)
  if not finite.all():
    bad = np.flatnonzero(~finite).tolist()
    raise ValueError(
      f'Action has non-finite values (NaN or inf) at indices '
      f'{bad}: {array.tolist()}.'
    )
  return np.clip(array, minimum, maximum)


class ActionInterface(abc.ABC):
  """How an action in [-1, 1]^n becomes the servo targets of some legs."""

  name: str

  def __init__(
    self,
    action_size: int,
    clock: phase.GaitClock,
    geometry: geometry_lib.LegGeometry,
  ):
    if len(clock.offsets) != geometry.num_legs:
      raise ValueError(
        f'The gait clock has {len(clock.offsets)} phase offsets '
        f'(phase_offsets), but the legs {geometry.leg_names} need '
        f'{geometry.num_legs}.'
      )
    self._spec = make_action_spec(action_size)
    self._clock = clock
    self._geometry = geometry

  def action_spec(self) -> specs.BoundedArray:
    """Shape (n,), float64, bounds [-1, 1], name 'action'."""
    return self._spec

  @property
  def action_size(self) -> int:
    return self._spec.shape[0]

  @property
  def clock(self) -> phase.GaitClock:
    return self._clock

  @property
  def geometry(self) -> geometry_lib.LegGeometry:
    """The legs this interface drives."""
    return self._geometry

  def compiled_step(self) -> kernels.CurveStep | None:
    """The compiled curve step's arguments (`_CurveInterface`); None where
    the batch path computes the targets itself."""
    return None

  def leg_phases(self, time_s: float) -> np.ndarray:
    """Phases (legs,) in [0, 2) of the gait clock (every interface has one)."""
    return self._clock.phases(time_s)

  def joint_targets(self, action: np.ndarray, time_s: float) -> np.ndarray:
    """Servo targets (joints,) in radians, leg by leg, hip before knee (not
    clipped to the joint ranges: the servos' ctrlrange does that)."""
    return self.joint_targets_batch(
      np.asarray(action, dtype=np.float64)[None], np.array([float(time_s)])
    )[0]

  def joint_targets_and_clamped(
    self, action: np.ndarray, time_s: float
  ) -> tuple[np.ndarray, np.ndarray]:
    """Servo targets (joints,) and, per leg (legs,), whether the IK clamped
    its foot target into the workspace (always False for 'joint')."""
    joints, clamped = self.joint_targets_and_clamped_batch(
      np.asarray(action, dtype=np.float64)[None], np.array([float(time_s)])
    )
    return joints[0], clamped[0]

  def joint_targets_batch(
    self, actions: np.ndarray, times_s: np.ndarray
  ) -> np.ndarray:
    """Servo targets (B, joints) of valid actions (B, n) at times (B,).

    The one per-step rule of every path: a single rat is a batch of one, and
    row i never depends on the other rows (see `fast_path`).
    """
    return self.joint_targets_and_clamped_batch(actions, times_s)[0]

  def foot_targets(self, action: np.ndarray, time_s: float) -> np.ndarray:
    """Foot targets (legs, 2) relative to the hips, metres, before clamping."""
    return self.foot_targets_batch(
      np.asarray(action, dtype=np.float64)[None], np.array([float(time_s)])
    )[0]

  @abc.abstractmethod
  def foot_targets_batch(
    self, actions: np.ndarray, times_s: np.ndarray
  ) -> np.ndarray:
    """Foot targets (B, legs, 2) relative to the hips, before clamping."""

  @abc.abstractmethod
  def joint_targets_and_clamped_batch(
    self, actions: np.ndarray, times_s: np.ndarray
  ) -> tuple[np.ndarray, np.ndarray]:
    """(servo targets (B, joints), clamped (B, legs)) of actions (B, n)."""


class SwingLatching(Protocol):
  """An interface whose `latches_swing` is True: each swing curve is held
  from its lift-off, in a per-rat memory that the caller keeps."""

  def joint_targets_latched_batch(
    self,
    actions: np.ndarray,
    times_s: np.ndarray,
    swing_actions: np.ndarray,
    in_swing: np.ndarray,
  ) -> np.ndarray: ...


class _CurveInterface(ActionInterface):
  """An interface whose action affinely sets a foot curve (and residuals)."""

  def __init__(
    self,
    action_size: int,
    clock: phase.GaitClock,
    geometry: geometry_lib.LegGeometry,
    curve_vector_of_action,
  ):
    super().__init__(action_size, clock, geometry)
    self._curve_map = fast_path.AffineMap.from_function(
      curve_vector_of_action, action_size
    )
    self._curve_step = fast_path.curve_kernel_arguments(
      self._curve_map, clock, geometry
    )

  @property
  def curve_map(self) -> fast_path.AffineMap:
    """action -> curve vector (`curve_layout`, power-basis swing)."""
    return self._curve_map

  def foot_targets_batch(self, actions, times_s):
    return fast_path.foot_targets_batch(
      self._curve_map.batch(actions), self._clock.phases_batch(times_s)
    )

  def joint_targets_and_clamped_batch(self, actions, times_s):
    return fast_path.curve_joint_targets_batch(
      actions, times_s, self._curve_step
    )

  def compiled_step(self) -> kernels.CurveStep | None:
    """`fast_path.curve_kernel_arguments` when the whole step is the curve
    kernel on the action as given (no clip), else None. A held swing
    (`latches_swing`) is the same kernel with the caller's swing memory."""
    return self._curve_step

  latches_swing = False
  """Whether a leg's swing curve is held from its lift-off (needs the
  per-rat memory of `joint_targets_latched_batch`; the task keeps it)."""

  def joint_targets_latched_batch(
    self,
    actions: np.ndarray,
    times_s: np.ndarray,
    swing_actions: np.ndarray,
    in_swing: np.ndarray,
  ) -> np.ndarray:
    """Servo targets (B, joints) with each swing curve held from lift-off;
    the memory swing_actions (B, legs, n) and in_swing (B, legs) is updated."""
    return fast_path.curve_joint_targets_batch(
      actions, times_s, self._curve_step, (swing_actions, in_swing)
    )[0]


class BezierInterface(_CurveInterface):
  """The paper's 12-D Bezier generator (Table I, Table II, Eq. 5)."""

  name = 'bezier'

  def __init__(
    self,
    geometry: geometry_lib.LegGeometry,
    k: float = generators.DEFAULT_K,
    convention: str = 'authors',
    continuity: str = 'none',
    clock: phase.GaitClock = phase.GaitClock(),
    stance_depth_scale: float = 1.0,
  ):
    self.parameter_map = generators.parameter_map(
      convention, k, stance_depth_scale
    )
    self.convention = convention
    self.continuity = continuity  # Checked by the first `curve` below.
    self.latches_swing = continuity == 'at_lift_off'
    low, high = generators.action_bounds(convention).T
    # Only 'authors_clipped' clips; the others take [-1, 1] as it is.
    self._clip = (
      None
      if convention != 'authors_clipped'
      else (np.ascontiguousarray(low), np.ascontiguousarray(high))
    )
    # The affine map is of the action after the clip (the batch paths below
    # clip first).
    super().__init__(
      generators.ACTION_SIZE, clock, geometry, self._curve_vector_of_clipped
    )

  def clip_actions(self, actions: np.ndarray) -> np.ndarray:
    """The actions the convention uses ('authors_clipped' clips them)."""
    if self._clip is None:
      return actions
    return np.clip(actions, self._clip[0], self._clip[1])

  def compiled_step(self) -> kernels.CurveStep | None:
    return None if self._clip is not None else super().compiled_step()

  def curve(self, action) -> generators.FootCurve:
    """The foot curve an action sets (direct evaluation)."""
    return self._curve_of_clipped(
      self.clip_actions(np.asarray(action, dtype=np.float64))
    )

  def _curve_of_clipped(self, action) -> generators.FootCurve:
    parameters = generators.action_to_parameters(action, self.parameter_map)
    return generators.paper_curve(parameters, self.continuity)

  def _curve_vector_of_clipped(self, action) -> np.ndarray:
    return fast_path.curve_vector(
      self._curve_of_clipped(action), self._geometry.neutral_array
    )

  def foot_targets_batch(self, actions, times_s):
    return super().foot_targets_batch(self.clip_actions(actions), times_s)

  def joint_targets_and_clamped_batch(self, actions, times_s):
    return super().joint_targets_and_clamped_batch(
      self.clip_actions(actions), times_s
    )

  def joint_targets_latched_batch(
    self, actions, times_s, swing_actions, in_swing
  ):
    return super().joint_targets_latched_batch(
      self.clip_actions(actions), times_s, swing_actions, in_swing
    )


class RahmeInterface(_CurveInterface):
  """Rahme et al.'s 10-D generator: 2 curve parameters and 8 residuals."""

  name = 'rahme'

  def __init__(
    self,
    geometry: geometry_lib.LegGeometry,
    k: float = generators.DEFAULT_K,
    base_clearance: float | None = None,
    stance_depth: float | None = None,
    residual_scale: float = DEFAULT_RESIDUAL_SCALE,
    clock: phase.GaitClock = phase.GaitClock(),
  ):
    self.k = k
    self.base_clearance = (
      generators.RAHME_BASE_CLEARANCE_IN_K * k
      if base_clearance is None
      else base_clearance
    )
    self.stance_depth = (
      k * generators.AUTHORS_TEMPLATE_IN_K[11]
      if stance_depth is None
      else stance_depth
    )
    self.residual_scale = residual_scale
    super().__init__(
      generators.RAHME_ACTION_SIZE, clock, geometry, self._curve_vector
    )

  def curve(self, action) -> generators.FootCurve:
    """The shared foot curve an action sets (without residuals)."""
    return generators.rahme_curve(
      action, self.k, self.base_clearance, self.stance_depth
    )

  def residuals(self, action) -> np.ndarray:
    """Per-leg offsets (legs, 2) added to every foot target."""
    return generators.rahme_residuals(action, self.residual_scale)

  def _curve_vector(self, action) -> np.ndarray:
    return fast_path.curve_vector(
      self.curve(action), self._geometry.neutral_array + self.residuals(action)
    )


class FootPositionInterface(ActionInterface):
  """8-D: foot targets neutral + a * half-extents, then IK (ARS-pos)."""

  name = 'foot_position'

  def __init__(
    self,
    geometry: geometry_lib.LegGeometry,
    box_half_extents: Sequence[float] = DEFAULT_BOX_HALF_EXTENTS,
    clock: phase.GaitClock = phase.GaitClock(),
  ):
    super().__init__(2 * geometry.num_legs, clock, geometry)
    self.box_half_extents = tuple(float(e) for e in box_half_extents)
    self._offset = geometry.neutral_array.ravel()
    self._slope = np.tile(self.box_half_extents, geometry.num_legs)

  def foot_targets_batch(self, actions, times_s):
    del times_s  # The box does not move with the gait clock.
    return (self._offset + self._slope * actions).reshape(len(actions), -1, 2)

  def joint_targets_and_clamped_batch(self, actions, times_s):
    return fast_path.joint_targets_batch(
      self.foot_targets_batch(actions, times_s), self._geometry
    )


class JointInterface(ActionInterface):
  """8-D: each servo target is its action mapped linearly onto its range."""

  name = 'joint'

  def __init__(
    self,
    geometry: geometry_lib.LegGeometry,
    clock: phase.GaitClock = phase.GaitClock(),
  ):
    super().__init__(geometry.num_joints, clock, geometry)
    ranges = geometry.joint_range_array
    self._offset = ranges.mean(axis=1)
    self._slope = (ranges[:, 1] - ranges[:, 0]) / 2.0

  def foot_targets_batch(self, actions, times_s):
    """Where the feet would be at the joint targets (forward kinematics)."""
    joints = self.joint_targets_and_clamped_batch(actions, times_s)[0]
    return kinematics.forward_kinematics(
      joints.reshape(len(actions), -1, 2),
      self._geometry.thigh_length,
      self._geometry.shank_length,
    )

  def joint_targets_and_clamped_batch(self, actions, times_s):
    del times_s
    return (
      self._offset + self._slope * actions,
      np.zeros((len(actions), self._geometry.num_legs), dtype=bool),
    )


# ----------------------------------------------------------------- settings --
#
# Each interface's settings are a frozen dataclass whose fields are the
# interface's constructor arguments but the leg geometry (the clock's three
# given flat), checked once in `__post_init__` through `rat_suite.validation`
# (the number of phase offsets, which depends on the legs, by the interface).
# `default_config` is a dataclass at its defaults as a ConfigDict (so
# --config overrides are typed by ml_collections), and `make_interface`
# builds the dataclass from a config, then the interface from the dataclass
# and the geometry.


@dataclasses.dataclass(frozen=True)
class ClockSettings(abc.ABC):
  """The gait clock (`phase.GaitClock`): every interface has one."""

  period_s: float = phase.DEFAULT_PERIOD_S
  duty_factor: float = phase.DEFAULT_DUTY_FACTOR
  phase_offsets: tuple[float, ...] = phase.TROT_OFFSETS

  def __post_init__(self):
    try:
      clock = self.clock()
    except ValueError as error:
      raise ValueError(f'Bad gait clock in config: {error}') from None
    object.__setattr__(self, 'phase_offsets', clock.offsets)

  def clock(self) -> phase.GaitClock:
    return phase.GaitClock(self.period_s, self.duty_factor, self.phase_offsets)

  @abc.abstractmethod
  def build(self, geometry: geometry_lib.LegGeometry) -> ActionInterface:
    """The interface these settings describe, for the legs of `geometry`."""


@dataclasses.dataclass(frozen=True)
class BezierSettings(ClockSettings):
  """`BezierInterface`'s arguments: k in metres, the range convention
  ('authors' | 'table_ii' | 'authors_clipped'), the continuity ('none' |
  'tie_swing_ends' | 'at_lift_off') and the stance depth's scale (> 0; 1 is
  the convention's)."""

  k: float = generators.DEFAULT_K
  convention: str = 'authors'
  continuity: str = 'none'
  stance_depth_scale: float = 1.0

  def __post_init__(self):
    super().__post_init__()
    validation.positive(self.k, 'config.k')
    validation.positive(self.stance_depth_scale, 'config.stance_depth_scale')
    validation.choice(
      self.convention, 'config.convention', generators.CONVENTIONS
    )
    validation.choice(
      self.continuity, 'config.continuity', generators.CONTINUITY_OPTIONS
    )

  def build(self, geometry: geometry_lib.LegGeometry) -> 'BezierInterface':
    return BezierInterface(
      geometry,
      k=float(self.k),
      convention=self.convention,
      continuity=self.continuity,
      clock=self.clock(),
      stance_depth_scale=float(self.stance_depth_scale),
    )


@dataclasses.dataclass(frozen=True)
class RahmeSettings(ClockSettings):
  """`RahmeInterface`'s arguments, heights in units of k: k (the base half
  stride L0), base_clearance_in_k (h0 / k, the authors' template apex),
  stance_depth_in_k (<= 0) and residual_scale_m."""

  k: float = generators.DEFAULT_K
  base_clearance_in_k: float = generators.RAHME_BASE_CLEARANCE_IN_K
  stance_depth_in_k: float = float(generators.AUTHORS_TEMPLATE_IN_K[11])
  residual_scale_m: float = DEFAULT_RESIDUAL_SCALE

  def __post_init__(self):
    super().__post_init__()
    validation.positive(self.k, 'config.k')
    validation.positive(self.base_clearance_in_k, 'config.base_clearance_in_k')
    validation.at_most(
      self.stance_depth_in_k,
      'config.stance_depth_in_k (negative presses the foot below neutral)',
      0.0,
    )
    validation.non_negative(self.residual_scale_m, 'config.residual_scale_m')

  def build(self, geometry: geometry_lib.LegGeometry) -> 'RahmeInterface':
    k = float(self.k)
    return RahmeInterface(
      geometry,
      k=k,
      base_clearance=k * float(self.base_clearance_in_k),
      stance_depth=k * float(self.stance_depth_in_k),
      residual_scale=float(self.residual_scale_m),
      clock=self.clock(),
    )


@dataclasses.dataclass(frozen=True)
class FootPositionSettings(ClockSettings):
  """`FootPositionInterface`'s arguments: the box half-extents (x, y), m."""

  box_half_extents_m: tuple[float, float] = DEFAULT_BOX_HALF_EXTENTS

  def __post_init__(self):
    super().__post_init__()
    extents = validation.numbers(
      self.box_half_extents_m, 'config.box_half_extents_m (x, y in metres)', 2
    )
    for extent in extents:
      validation.positive(extent, 'config.box_half_extents_m')
    object.__setattr__(self, 'box_half_extents_m', extents)

  def build(
    self, geometry: geometry_lib.LegGeometry
  ) -> 'FootPositionInterface':
    return FootPositionInterface(
      geometry, self.box_half_extents_m, clock=self.clock()
    )


@dataclasses.dataclass(frozen=True)
class JointSettings(ClockSettings):
  """`JointInterface`'s arguments: only the clock."""

  def build(self, geometry: geometry_lib.LegGeometry) -> 'JointInterface':
    return JointInterface(geometry, clock=self.clock())


SETTINGS: dict[str, type[ClockSettings]] = {
  'bezier': BezierSettings,
  'rahme': RahmeSettings,
  'foot_position': FootPositionSettings,
  'joint': JointSettings,
}
"""Each interface name's settings dataclass."""


def _check_name(name: str) -> str:
  if name not in INTERFACE_NAMES:
    raise ValueError(
      f'Unknown action interface {name!r}; valid names: '
      f'{", ".join(INTERFACE_NAMES)}.'
    )
  return name


def default_config(name: str) -> ml_collections.ConfigDict:
  """Every setting of interface `name` at its default, as a ConfigDict.

  The fields are those of `SETTINGS[name]` (see each dataclass).
  """
  defaults = dataclasses.asdict(SETTINGS[_check_name(name)]())
  return ml_collections.ConfigDict(
    {k: list(v) if isinstance(v, tuple) else v for k, v in defaults.items()}
  )


def settings_from_config(name: str, config=None) -> ClockSettings:
  """`SETTINGS[name]` from a config holding some or all of its fields.

  Raises:
    ValueError: for an unknown name or setting (listing the allowed ones),
      or a broken value (naming the field and what is allowed).
  """
  cls = SETTINGS[_check_name(name)]
  given = {} if config is None else dict(config.items())
  allowed = [f.name for f in dataclasses.fields(cls)]
  unknown = sorted(set(given) - set(allowed))
  if unknown:
    raise ValueError(
      f'Unknown setting(s) {unknown} for action interface {name!r}; '
      f'allowed: {", ".join(sorted(allowed))}.'
    )
  for key, value in given.items():
    if isinstance(value, list):
      given[key] = tuple(value)
  return cls(**given)


def make_interface(
  name: str,
  config: ml_collections.ConfigDict | None = None,
  *,
  geometry: geometry_lib.LegGeometry,
) -> ActionInterface:
  """The action interface `name`, with `config` overriding its defaults.

  Args:
    name: One of INTERFACE_NAMES.
    config: None, or some or all of `default_config(name)`'s fields.
    geometry: The legs it drives (the rat's: `rat_constants.LEG_GEOMETRY`).

  Raises:
    ValueError: for an unknown name (listing the valid ones), an unknown
      setting, or a broken value (naming the field and what is allowed).
  """
  return settings_from_config(name, config).build(geometry)
