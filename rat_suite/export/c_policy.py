"""A trained policy and its trajectory generator as a C99 pair for the robot.

The robot's microcontroller has no Python and no numpy, so the export holds
everything between the state and the servos as constant tables plus a few
loops: the normaliser (mean, inverse std with the run's std floor), theta,
a = tanh(theta^T norm(s)), the gait clock, the controller's foot curve, the
2-link IK with its clamping (or, for 'joint', the linear map onto the joint
ranges). No heap, no library beyond <math.h>.

How each controller becomes data. For 'bezier', 'rahme' and 'foot_position'
the foot target of a leg at a fixed phase is affine in the action, so the
export stores one affine map, action -> *curve vector*, in the layout of
`rat_suite.control.curve_layout` (metres, in each leg's plane relative to its
hip, x forward and y up), with the swing control points of Table I as its
swing entries. The map is measured from the Python interface itself
(`make_interface` with the run's settings: `curve`, `residuals`,
`foot_targets`, through `AffineMap.from_function`), so the C cannot drift
from the controller that was trained. 'foot_position' is the case with
a zero curve: its base points are the targets. 'joint' is an affine map
action -> servo targets and needs no IK. The swing curve is evaluated in
Bernstein form: its weights are a convex combination, accurate in float,
where the power basis (fast_path's choice in float64) sums coefficients up to
10^4 times the control points: their float rounding alone is 1e-5 m.

Precision. The tables and the arithmetic are `float` (the 'float' export,
the default: Cortex-M4F has a single-precision FPU only) or `double`
('double', for hosts with a double FPU and for checking). The gait clock is
always double, op for op as `GaitClock`: at 2 ms steps a leg's stance/swing
switch falls exactly on an interval end, where a float clock would pick the
other branch at some steps, and where stance and swing do not meet
(continuity 'none') the foot target would jump. Where the C and Python still
differ measurably is a foot target within micrometres of the edge of the
leg's reach, where the knee angle changes as the square root of the distance
to the edge: a float rounding of 1e-9 m there moves the knee by up to 1e-3 rad
(docs/export_c.md).
"""

from collections.abc import Mapping
from collections.abc import Sequence
import dataclasses
import hashlib
import importlib.resources
import math
import os
import string
from typing import Any, cast

import numpy as np

import rat_suite
from rat_suite import training
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import normalizer
from rat_suite.common import fixed_order
from rat_suite.common import run_files
from rat_suite.control import curve_layout
from rat_suite.control import fast_path
from rat_suite.control import interfaces
from rat_suite.walkers import rat_constants

PRECISIONS = ('float', 'double')
HEADER_NAME = 'rat_policy.h'
SOURCE_NAME = 'rat_policy.c'
EXAMPLE_NAME = 'rat_policy_example.c'

LEGS = rat_constants.LEG_GEOMETRY
"""The legs the export is for: the rat's."""
NUM_LEGS = LEGS.num_legs
NUM_JOINTS = LEGS.num_joints
SWING_POINTS = curve_layout.SWING_POINTS
CURVE_SIZE = curve_layout.size(NUM_LEGS)

# What each entry of the state (rat_suite.STATE_OBSERVABLES, then the phases)
# is, for the header: (C name, size or None for the action size, meaning).
_STATE_ENTRIES = {
  'prev_action': (
    'PREV_ACTION',
    None,
    'the action this policy returned at the previous step (the action '
    'output of rat_policy_step); zeros at the first step',
  ),
  'prev_reward': (
    'PREV_REWARD',
    1,
    'the reward of the previous step, rat_policy_reward() of the world '
    'velocity below; 0 at the first step',
  ),
  'rat/sensors_world_linvel': (
    'WORLD_LINVEL',
    3,
    'IMU (torso origin) linear velocity in the world frame, m/s; the '
    "world frame is the start pose's: x forward, y left, z up",
  ),
  'rat/sensors_gyro': (
    'GYRO',
    3,
    'angular velocity in the torso frame (x forward, y left, z up), rad/s',
  ),
  'rat/sensors_framequat': (
    'FRAMEQUAT',
    4,
    'torso orientation in the world frame, unit quaternion (w, x, y, z) '
    "as MuJoCo's framequat sensor gives it; (1, 0, 0, 0) in the start "
    'pose',
  ),
  'rat/sensors_foot_touch': (
    'FOOT_TOUCH',
    4,
    'normal contact force on each foot, FL, FR, RL, RR, in N (0 in the air)',
  ),
}
_PHASE_ENTRY = (
  'LEG_PHASES',
  NUM_LEGS,
  'the leg phases at time_s, from rat_policy_leg_phases(); the policy was '
  'trained with include_phases',
)


@dataclasses.dataclass(frozen=True)
class ExportSettings:
  """What the export needs to know about the training run.

  Attributes:
    controller: Name of the action interface.
    controller_config: Its settings as the run stored them.
    std_floor: The normaliser's std floor.
    include_phases: Whether the state ends with the 4 leg phases.
    control_timestep_s: Seconds between actions.
    velocity_weight, velocity_threshold, overspeed_penalty: Eq. 7's reward.
    goal_direction: Unit (x, y) walking direction in the world frame.
  """

  controller: str
  controller_config: Mapping[str, Any]
  std_floor: float
  include_phases: bool
  control_timestep_s: float
  velocity_weight: float
  velocity_threshold: float
  overspeed_penalty: float
  goal_direction: tuple[float, float] = (1.0, 0.0)


def settings_from_config(config: Mapping[str, Any]) -> ExportSettings:
  """The export's settings from a training config (a checkpoint's, parsed).

  The one place that knows the layout of the trainer's config: controller,
  controller_config, ars.std_floor, env.include_phases,
  env.control_timestep, reward.*.

  Raises:
    ValueError: naming the missing or broken field.
  """
  try:
    env = config['env']
    reward = config['reward']
    direction = np.asarray(env.get('goal_direction', (1.0, 0.0)), dtype=float)
    controller, controller_config = training.controller_settings(config)
    settings = ExportSettings(
      controller=controller,
      controller_config=controller_config,
      std_floor=training.normalizer_std_floor(config),
      include_phases=bool(env['include_phases']),
      control_timestep_s=float(env['control_timestep']),
      velocity_weight=float(reward['velocity_weight']),
      velocity_threshold=float(reward['velocity_threshold']),
      overspeed_penalty=float(reward['overspeed_penalty']),
      # An (x, y) pair: the training run's task checked it.
      goal_direction=cast(
        tuple[float, float],
        tuple(float(v) for v in direction / fixed_order.norm(direction)),
      ),
    )
  except (KeyError, TypeError, ValueError) as error:
    raise ValueError(
      f'The training config is not usable for an export: {error!r}.'
    ) from None
  if settings.controller not in interfaces.INTERFACE_NAMES:
    raise ValueError(
      f'Unknown controller {settings.controller!r}; known: '
      f'{", ".join(interfaces.INTERFACE_NAMES)}.'
    )
  # The ablation's readings with controller memory or a clip: the C step is
  # the stateless affine one.
  unsupported = {
    'env.action_filter': float(config['env'].get('action_filter', 0.0)) != 0,
    'controller_config.continuity=at_lift_off': settings.controller_config.get(
      'continuity'
    )
    == 'at_lift_off',
    'controller_config.convention=authors_clipped': settings.controller_config.get(
      'convention'
    )
    == 'authors_clipped',
  }
  named = [name for name, used in unsupported.items() if used]
  if named:
    raise ValueError(
      f'The C export has no {", ".join(named)} (ablation '
      'settings); it exports the default controller step '
      '(action filter 0, continuity none or tie_swing_ends, '
      'convention authors or table_ii).'
    )
  return settings


@dataclasses.dataclass(frozen=True, eq=False)
class PolicyToExport:
  """A linear policy with its normaliser and the run's settings.

  Attributes:
    settings: The run's settings.
    theta: Weights (state_size, action_size).
    mean: Normaliser mean (state_size,).
    inv_std: Normaliser inverse std (state_size,), std floor applied.
    source: Lines that say where the policy came from (for the header).
  """

  settings: ExportSettings
  theta: np.ndarray
  mean: np.ndarray
  inv_std: np.ndarray
  source: tuple[str, ...] = ()

  @classmethod
  def from_arrays(
    cls,
    settings: ExportSettings,
    theta,
    stats: normalizer.ObservationStats,
    source: Sequence[str] = (),
  ) -> 'PolicyToExport':
    """From theta and the running statistics it was trained with."""
    mean, inv_std = normalizer.normalization_arrays(stats, settings.std_floor)
    return cls(
      settings,
      np.array(theta, dtype=np.float64),
      np.array(mean),
      np.array(inv_std),
      tuple(source),
    )


def policy_from_checkpoint(path: str, which: str = 'best') -> PolicyToExport:
  """The best (default) or last policy of a training checkpoint, chosen as
  `rat_suite.evaluation.from_checkpoint` chooses (`TrainerState.policy`)."""
  checkpoint_lib.check_policy_choice(which)
  state = checkpoint_lib.load_checkpoint(path)
  settings = settings_from_config(state.config)
  theta, stats = state.policy(which)
  with open(path, 'rb') as handle:
    digest = hashlib.sha256(handle.read()).hexdigest()
  if state.uses_best(which):
    chosen = (
      f'best policy: epoch {state.best_epoch}, evaluation distance '
      f'{state.best_distance:.3f} m'
    )
  else:
    chosen = f'last policy: after epoch {state.epoch}' + (
      ' (no best yet)' if which == 'best' else ''
    )
  source = (
    f'checkpoint {os.path.basename(os.fspath(path))} (sha256 {digest[:16]}...)',
    f'task {state.task_name!r}, {chosen}',
  )
  return PolicyToExport.from_arrays(settings, theta, stats, source)


# ------------------------------------------------------------------ tables --


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerTables:
  """An action interface as data.

  Attributes:
    name: The interface's name.
    uses_curve: True: `matrix`, `offset` give the curve vector (module doc),
      followed by the IK; False ('joint'): they give the servo targets.
    matrix: (CURVE_SIZE or NUM_JOINTS, action_size).
    offset: (CURVE_SIZE or NUM_JOINTS,).
    period_s, duty_factor: The gait clock.
    cycle_shifts: Each leg's phase offset dS / 2, in cycles.
    knee_signs: IK branch of each leg.
    thigh_length, shank_length: Link lengths in metres.
    joint_ranges: (min, max) of each servo, radians (the servos' ctrlrange).
  """

  name: str
  uses_curve: bool
  matrix: np.ndarray
  offset: np.ndarray
  period_s: float
  duty_factor: float
  cycle_shifts: tuple[float, ...]
  knee_signs: tuple[float, ...]
  thigh_length: float
  shank_length: float
  joint_ranges: tuple[tuple[float, float], ...]


def _curve_vector(curve, bases) -> np.ndarray:
  """The curve vector with the swing control points as they are (Bernstein
  form, see the module doc)."""
  points = np.asarray(curve.swing_points, dtype=np.float64)
  if points.shape != (SWING_POINTS, 2):
    raise ValueError(
      f'Expected {SWING_POINTS} swing control points, got shape {points.shape}.'
    )
  return curve_layout.assemble(
    points[:, 0], points[:, 1], curve.half_stride, curve.stance_depth, bases
  )


def controller_tables(
  interface: interfaces.ActionInterface,
) -> ControllerTables:
  """The tables of an action interface from `interfaces.make_interface`."""
  name = interface.name
  legs = interface.geometry
  no_swing = np.zeros(SWING_POINTS)

  def bezier(a):
    return _curve_vector(interface.curve(a), legs.neutral_array)

  def rahme(a):
    return _curve_vector(
      interface.curve(a), legs.neutral_array + interface.residuals(a)
    )

  def foot_position(a):
    # The box does not move with the clock: the targets are the base points
    # of a curve that is zero everywhere.
    return curve_layout.assemble(
      no_swing, no_swing, 0.0, 0.0, interface.foot_targets(a, 0.0)
    )

  def joint(a):
    return interface.joint_targets(a, 0.0)

  functions = {
    'bezier': bezier,
    'rahme': rahme,
    'foot_position': foot_position,
    'joint': joint,
  }
  if name in functions:
    function = functions[name]
  else:
    raise ValueError(f'No C export for controller {name!r}.')
  try:
    table = fast_path.AffineMap.from_function(function, interface.action_size)
  except ValueError:
    raise ValueError(
      'The controller is not affine in the action: it cannot '
      'be exported as a table.'
    ) from None
  clock = interface.clock
  return ControllerTables(
    name=name,
    uses_curve=name != 'joint',
    matrix=table.matrix,
    offset=table.offset,
    period_s=float(clock.period_s),
    duty_factor=float(clock.duty_factor),
    # As GaitClock: offset / 2.0, so the sums below round the same way.
    cycle_shifts=tuple(float(offset) / 2.0 for offset in clock.offsets),
    knee_signs=tuple(legs.knee_signs),
    thigh_length=legs.thigh_length,
    shank_length=legs.shank_length,
    joint_ranges=tuple(legs.joint_ranges),
  )


# ------------------------------------------------------------------ layout --


def _state_layout(
  action_size: int, include_phases: bool
) -> list[tuple[str, int, int, str]]:
  """[(C name, start, size, meaning)] of the flat state, in order."""
  entries = []
  for key in rat_suite.STATE_OBSERVABLES:
    if key not in _STATE_ENTRIES:
      raise ValueError(
        f'The state holds {key!r}, which the C export does not '
        'know: describe it in _STATE_ENTRIES.'
      )
    entries.append(_STATE_ENTRIES[key])
  if include_phases:
    entries.append(_PHASE_ENTRY)
  layout, start = [], 0
  for c_name, entry_size, meaning in entries:
    size = action_size if entry_size is None else entry_size
    layout.append((c_name, start, size, meaning))
    start += size
  return layout


# --------------------------------------------------------------- rendering --


def _literal(value: float, precision: str) -> str:
  value = float(value)
  if not math.isfinite(value):
    raise ValueError(f'Cannot export a non-finite value {value!r}.')
  if precision == 'float':
    # 9 significant digits give back the float32 value exactly.
    text, suffix = f'{float(np.float32(value)):.9g}', 'f'
  else:
    text, suffix = repr(value), ''
  if not any(c in text for c in '.e'):
    text += '.0'
  return text + suffix


def _array(values, precision: str, indent: str = '    ') -> str:
  """Comma-separated literals wrapped at 80 columns."""
  items = [_literal(v, precision) for v in np.ravel(values)]
  lines, line = [], indent
  for item in items:
    piece = item + ','
    if len(line) + len(piece) + 1 > 80 and line.strip():
      lines.append(line.rstrip())
      line = indent
    line += piece + ' '
  lines.append(line.rstrip().rstrip(','))
  return '\n'.join(lines)


def _matrix(rows, precision: str) -> str:
  """Rows of literals, one brace pair each."""
  return ',\n'.join(
    '  {' + _array(row, precision, '   ')[3:] + '}' for row in rows
  )


def _double(value: float) -> str:
  return _literal(value, 'double')


def _comment_lines(lines: Sequence[str], width: int = 76) -> str:
  """Lines wrapped into ' * ' comment lines."""
  out = []
  for line in lines:
    words, current = line.split(), ''
    if not words:
      out.append(' *')
      continue
    for word in words:
      if current and len(current) + 1 + len(word) > width:
        out.append(' * ' + current)
        current = word
      else:
        current = f'{current} {word}' if current else word
    out.append(' * ' + current)
  return '\n'.join(out)


def _controller_settings(settings: ExportSettings) -> dict[str, Any]:
  merged = interfaces.default_config(settings.controller).to_dict()
  merged.update(settings.controller_config)
  return merged


def _template_text(name: str) -> str:
  """The text of a C template file in `rat_suite/export/templates/`."""
  return (
    importlib.resources.files('rat_suite.export')
    .joinpath('templates', name)
    .read_text(encoding='utf-8')
  )


# The C code as files beside this module (package data): `$name` fields are
# filled by `render`; the entry points and the example are copied as they
# are.
_HEADER = string.Template(_template_text('rat_policy.h.template'))
_SOURCE_COMMON = string.Template(_template_text('source_common.c.template'))
_SOURCE_CURVE = string.Template(_template_text('source_curve.c.template'))
_SOURCE_JOINT = string.Template(_template_text('source_joint.c.template'))
_SOURCE_ENTRY_POINTS = _template_text('source_entry_points.c')
_EXAMPLE = _template_text('rat_policy_example.c')


def render(policy: PolicyToExport, precision: str = 'float') -> dict[str, str]:
  """The C files of `policy`: {file name: text}.

  Args:
    policy: The policy and the run's settings.
    precision: 'float' (the robot's) or 'double' (see the module doc).

  Raises:
    ValueError: for an unknown precision, a controller the export does not
      know, or a theta whose shape does not fit the controller and state.
  """
  if precision not in PRECISIONS:
    raise ValueError(
      f'precision must be one of {PRECISIONS}, got {precision!r}.'
    )
  settings = policy.settings
  interface = interfaces.make_interface(
    settings.controller, settings.controller_config, geometry=LEGS
  )
  tables = controller_tables(interface)
  action_size = interface.action_size
  layout = _state_layout(action_size, settings.include_phases)
  state_size = sum(size for _, _, size, _ in layout)
  theta = np.asarray(policy.theta, dtype=np.float64)
  if theta.shape != (state_size, action_size):
    raise ValueError(
      f'theta has shape {theta.shape}; the {settings.controller!r} '
      f'controller with include_phases={settings.include_phases} needs '
      f'({state_size}, {action_size}).'
    )
  for name in ('mean', 'inv_std'):
    if np.shape(getattr(policy, name)) != (state_size,):
      raise ValueError(f'{name} must have shape ({state_size},).')

  f = 'f' if precision == 'float' else ''

  def lit(value):
    return _literal(value, precision)

  controller_settings = _controller_settings(settings)
  if tables.uses_curve:
    controller_line = (
      'foot targets = curve(a, leg phase), 2-link IK -> servo targets'
    )
  else:
    controller_line = 'servo targets = joint range mid + half range * a'
  state_doc = []
  state_defines = []
  for c_name, start, size, meaning in layout:
    state_doc.append(f'[{start}, {start + size}) {c_name}: {meaning}.')
    state_defines.append(f'#define RAT_POLICY_STATE_{c_name} {start}')
  if settings.include_phases:
    state_doc.append(
      'With include_phases, fill LEG_PHASES with '
      'rat_policy_leg_phases(time_s) before each step.'
    )
  names = [f'"{n}"' for n in rat_constants.ACTUATOR_NAMES]
  joint_names = ', \\\n   '.join(
    ', '.join(names[i : i + NUM_LEGS]) for i in range(0, NUM_JOINTS, NUM_LEGS)
  )
  joint_defines = '\n'.join(
    f'#define RAT_POLICY_JOINT_{n.upper()} {i}'
    for i, n in enumerate(rat_constants.ACTUATOR_NAMES)
  )
  header = _HEADER.substitute(
    source=_comment_lines(list(policy.source) or ['(source not recorded)']),
    std_floor=f'{settings.std_floor:g}',
    action_size=action_size,
    controller_line=controller_line,
    precision='float' if precision == 'float' else 'double',
    controller=settings.controller,
    settings=_comment_lines(
      [f'{k} = {v}' for k, v in sorted(controller_settings.items())]
    ),
    state_size=state_size,
    num_joints=NUM_JOINTS,
    num_legs=NUM_LEGS,
    control_timestep=_double(settings.control_timestep_s),
    period=_double(tables.period_s),
    duty=_double(tables.duty_factor),
    state_doc=_comment_lines(state_doc),
    state_defines='\n'.join(state_defines),
    joint_names=joint_names,
    joint_defines=joint_defines,
    reward_doc=(
      f'v = {settings.goal_direction[0]:g} vx + '
      f'{settings.goal_direction[1]:g} vy; {settings.velocity_weight:g} v '
      f'if v < {settings.velocity_threshold:g} m/s, else '
      f'-{settings.overspeed_penalty:g}.'
    ),
  )

  joint_min = ', '.join(_literal(lo, 'float') for lo, _ in tables.joint_ranges)
  joint_max = ', '.join(_literal(hi, 'float') for _, hi in tables.joint_ranges)
  source = _SOURCE_COMMON.substitute(
    real=precision,
    f=f,
    std_floor=f'{settings.std_floor:g}',
    mean=_array(policy.mean, precision),
    inv_std=_array(policy.inv_std, precision),
    theta=_matrix(theta, precision),
    period=_double(tables.period_s),
    duty=_double(tables.duty_factor),
    cycle_shifts=', '.join(_double(s) for s in tables.cycle_shifts),
    goal_x=lit(settings.goal_direction[0]),
    goal_y=lit(settings.goal_direction[1]),
    threshold=lit(settings.velocity_threshold),
    weight=lit(settings.velocity_weight),
    penalty=lit(settings.overspeed_penalty),
    joint_min=joint_min,
    joint_max=joint_max,
  )
  if tables.uses_curve:
    thigh, shank = tables.thigh_length, tables.shank_length
    source += _SOURCE_CURVE.substitute(
      f=f,
      curve_matrix=_matrix(tables.matrix, precision),
      curve_offset=_array(tables.offset, precision),
      binomials=_array(
        [math.comb(SWING_POINTS - 1, i) for i in range(SWING_POINTS)], precision
      ),
      half_pi=lit(0.5 * math.pi),
      thigh=lit(thigh),
      shank=lit(shank),
      inner=lit(abs(thigh - shank)),
      outer=lit(thigh + shank),
      knee_signs=', '.join(lit(s) for s in tables.knee_signs),
      swing_points=SWING_POINTS,
      swing_y=curve_layout.SWING_Y.start,
      half_stride=curve_layout.HALF_STRIDE,
      depth=curve_layout.DEPTH,
      bases=curve_layout.BASES,
      curve_size=CURVE_SIZE,
    )
  else:
    source += _SOURCE_JOINT.substitute(
      joint_matrix=_matrix(tables.matrix, precision),
      joint_offset=_array(tables.offset, precision),
    )
  source += _SOURCE_ENTRY_POINTS
  return {HEADER_NAME: header, SOURCE_NAME: source}


def write_files(
  policy: PolicyToExport,
  output_dir: str,
  precision: str = 'float',
  example: bool = False,
) -> list[str]:
  """Writes the C files of `policy` into `output_dir`; returns their paths.

  Args:
    policy: The policy and the run's settings.
    output_dir: Created if missing; files there of the same names are
      replaced.
    precision: 'float' or 'double' (see `render`).
    example: Also write rat_policy_example.c, a host program with the
      control loop that prints the time a step takes.
  """
  files = render(policy, precision)
  if example:
    files[EXAMPLE_NAME] = _EXAMPLE
  os.makedirs(output_dir, exist_ok=True)
  paths = []
  for name, text in files.items():
    text.encode('ascii')  # Plain C: a character beyond ASCII is a bug here.
    path = os.path.join(output_dir, name)
    # Atomically: a full disk leaves the last complete file, never half of
    # one that a robot's build would compile.
    run_files.write_text_atomically(path, text)
    paths.append(path)
  return paths
