"""Pure maps from an action to a foot curve: the paper's generator and Rahme's.

The paper's 12-D generator (Sec. IV-C). An action a in [-1, 1]^12 becomes 12
gait parameters p (metres) by an affine map, the *range convention*:

  'authors'   p = template + slope * a, the map of the paper's own code: a = 0
              gives exactly the authors' template curve (Hyun's x coordinates
              with half stride k), and each range is twice Table II's (p3's
              is equal to it).
  'table_ii'  Table II read literally: a in [-1, 1] maps linearly onto each
              range, so a = 0 is the middle of every range (half the template).
  'authors_clipped'
              the authors' map, then each parameter clipped to its Table II
              range: a = 0 is still the template, and the template is the
              edge of Table II's box. As the map is affine per parameter with
              a positive slope, the clip is a clip of the action
              (`action_bounds`: [0, 1] for p0-p2 and p11, [-1, 0] for
              p4-p10, [-1, 1] for p3: the half of each range towards 0), so
              the map stays affine on the clipped action.

The parameters then give the swing control points of Table I,

  P0 = (p0, 0)    P1 = (p1, 0)    P2..P4 = (p2, p7)   P5, P6 = (p3, p8)
  P7 = (p3, p9)   P8, P9 = (p4, p9)    P10 = (p5, 0)   P11 = (p6, 0)

and the stance curve of Eq. 5 with half stride p10 and depth p11.

Continuity. Stance ends at (-p10, 0) and begins at (p10, 0); swing runs from P0
to P11. With 'none' (the paper's code) the foot jumps wherever p0 != -p10 or
p6 != p10 (up to 6 cm with saturated actions, re-chosen every 2 ms). With
'tie_swing_ends' P0.x := -p10 and P11.x := p10, so the path is continuous (a0
and a6 then have no effect). With 'at_lift_off' each leg's swing curve is the
one of the action at its lift-off, held until touch-down, so the policy
cannot move a swinging foot (the ends are not tied; the stance follows the
current action). That needs memory of the lift-off action, so it lives in the
task's step (`BezierInterface.latches_swing`); a single curve here is the
'none' one.

The template the authors call Hyun's: at a = 0 ('authors') the x coordinates
are Hyun's at L = k and the heights are 0.3k (P2..P6) and 0.4k (P7..P9).
Hyun's own heights are 0.9h and 1.1h, so no single h matches all of them: at
h = k/3 P2..P6 agree and P7..P9 are 0.367k instead of 0.4k.

Rahme et al.'s 10-D generator: Hyun's curve itself with half stride
L = L0 (1 + a0) and clearance h = h0 (1 + a1), a stance of half stride L and a
fixed depth, plus residuals (x, y per leg, a2..a9) times a residual scale
added to every foot target.

Every map here is affine in the action for fixed phases (Bezier points are
linear in the control points, the control points affine in the action, the
stance linear in p10 and p11); `fast_path` relies on that.
"""

import functools
import math
from typing import NamedTuple

import numpy as np

from rat_suite import validation
from rat_suite.control import bezier

ACTION_SIZE = 12
RAHME_ACTION_SIZE = 10

DEFAULT_K = 0.03
"""The paper's k in metres (the authors' code): half stride of the template."""

TABLE_II_RANGES_IN_K = np.array(
  [
    [-1.0, 0.0],  # a0:  P0.x
    [-1.4, 0.0],  # a1:  P1.x
    [-1.5, 0.0],  # a2:  P2..P4.x
    [-0.5, 0.5],  # a3:  P5..P7.x
    [0.0, 1.5],  # a4:  P8, P9.x
    [0.0, 1.4],  # a5:  P10.x
    [0.0, 1.0],  # a6:  P11.x
    [0.0, 0.3],  # a7:  P2..P4.y
    [0.0, 0.3],  # a8:  P5, P6.y
    [0.0, 0.4],  # a9:  P7..P9.y
    [0.0, 1.0],  # a10: stance half stride
    [-0.2, 0.0],  # a11: stance depth
  ]
)
"""Table II: (min, max) of each gait parameter, in units of k."""

AUTHORS_TEMPLATE_IN_K = np.array(
  [-1.0, -1.4, -1.5, 0.0, 1.5, 1.4, 1.0, 0.3, 0.3, 0.4, 1.0, -0.2]
)
"""The authors' parameters at a = 0, in units of k: their template curve."""

AUTHORS_SLOPE_IN_K = np.array(
  [1.0, 1.4, 1.5, 0.5, 1.5, 1.4, 1.0, 0.3, 0.3, 0.4, 1.0, 0.2]
)
"""dp/da of the authors' map in units of k: p0 = k(a - 1), ..., p3 = 0.5 k a,
..., p11 = 0.2 k (a - 1)."""

CONVENTIONS = ('authors', 'table_ii', 'authors_clipped')
CONTINUITY_OPTIONS = ('none', 'tie_swing_ends', 'at_lift_off')

# Which parameter gives each control point's coordinates (Table I); -1 = 0.
_CONTROL_POINT_X = np.array([0, 1, 2, 2, 2, 3, 3, 3, 4, 4, 5, 6])
_CONTROL_POINT_Y = np.array([-1, -1, 7, 7, 7, 8, 8, 9, 9, 9, -1, -1])

HYUN_X_IN_L = np.array(
  [-1.0, -1.4, -1.5, -1.5, -1.5, 0.0, 0.0, 0.0, 1.5, 1.5, 1.4, 1.0]
)
HYUN_Y_IN_H = np.array(
  [0.0, 0.0, 0.9, 0.9, 0.9, 0.9, 0.9, 1.1, 1.1, 1.1, 0.0, 0.0]
)


class ParameterMap(NamedTuple):
  """p = offset + slope * a, element-wise, in metres."""

  offset: np.ndarray
  slope: np.ndarray


class FootCurve(NamedTuple):
  """One gait cycle's foot path, relative to the leg's neutral point.

  Stance (S in [0, 1)) is Eq. 5's half cosine; swing (S in [1, 2)) is the
  Bezier curve over `swing_points` at s = S - 1.
  """

  swing_points: np.ndarray
  """Shape (12, 2): swing control points (x, y) in metres."""
  half_stride: float
  """Stance half stride L: touch-down at x = L, lift-off at x = -L."""
  stance_depth: float
  """Stance height at mid-stance; <= 0 presses below the neutral line."""


def _check_k(k: float) -> float:
  try:
    value = float(k)
  except (TypeError, ValueError):
    value = math.nan
  if isinstance(k, bool) or not (math.isfinite(value) and value > 0):
    raise ValueError(
      f'k must be a positive finite length in metres, got {k!r}.'
    )
  return value


def _check_choice(value: str, name: str, allowed: tuple[str, ...]) -> str:
  if value not in allowed:
    raise ValueError(
      f'Unknown {name} {value!r}; allowed: {", ".join(allowed)}.'
    )
  return value


def parameter_map(
  convention: str = 'authors',
  k: float = DEFAULT_K,
  stance_depth_scale: float = 1.0,
) -> ParameterMap:
  """The affine map action -> parameters of a range convention (see top).

  `stance_depth_scale` multiplies the stance depth p11 (a11's whole range,
  so the template's depth too): a lever of its own beside k, which scales
  every parameter (issue 33). At 1 the map is the convention's, bit for bit.
  """
  _check_choice(convention, 'convention', CONVENTIONS)
  k = _check_k(k)
  depth_scale = validation.positive(stance_depth_scale, 'stance_depth_scale')
  if convention in ('authors', 'authors_clipped'):
    offset, slope = k * AUTHORS_TEMPLATE_IN_K, k * AUTHORS_SLOPE_IN_K
  else:
    low, high = TABLE_II_RANGES_IN_K[:, 0], TABLE_II_RANGES_IN_K[:, 1]
    offset, slope = k * (low + high) / 2.0, k * (high - low) / 2.0
  if depth_scale != 1.0:
    offset[11] *= depth_scale  # a11: the stance depth.
    slope[11] *= depth_scale
  return ParameterMap(offset, slope)


def action_bounds(convention: str = 'authors') -> np.ndarray:
  """(12, 2) (low, high) of each action component that the convention uses:
  [-1, 1] but for 'authors_clipped', where it is the part of [-1, 1] that
  the authors' map sends into Table II's range (independent of k)."""
  _check_choice(convention, 'convention', CONVENTIONS)
  bounds = np.tile([-1.0, 1.0], (ACTION_SIZE, 1))
  if convention == 'authors_clipped':
    table = (
      TABLE_II_RANGES_IN_K - AUTHORS_TEMPLATE_IN_K[:, None]
    ) / AUTHORS_SLOPE_IN_K[:, None]
    bounds = np.clip(table, -1.0, 1.0)
  return bounds


def parameter_ranges(
  convention: str = 'authors',
  k: float = DEFAULT_K,
  stance_depth_scale: float = 1.0,
) -> np.ndarray:
  """(12, 2) (min, max) of each parameter over actions in [-1, 1], metres."""
  offset, slope = parameter_map(convention, k, stance_depth_scale)
  low, high = action_bounds(convention).T
  return np.stack([offset + slope * low, offset + slope * high], axis=-1)


def action_to_parameters(action, mapping: ParameterMap) -> np.ndarray:
  """Gait parameters p (12,) in metres for an action (12,)."""
  return mapping.offset + mapping.slope * np.asarray(action, dtype=np.float64)


def parameters_to_action(parameters, mapping: ParameterMap) -> np.ndarray:
  """The action that gives `parameters` (the inverse of the affine map)."""
  return (
    np.asarray(parameters, dtype=np.float64) - mapping.offset
  ) / mapping.slope


def template_parameters(k: float = DEFAULT_K) -> np.ndarray:
  """The authors' template parameters (their a = 0), metres."""
  return _check_k(k) * AUTHORS_TEMPLATE_IN_K


def paper_control_points(parameters, continuity: str = 'none') -> np.ndarray:
  """Swing control points (12, 2) of Table I from the 12 gait parameters."""
  _check_choice(continuity, 'continuity', CONTINUITY_OPTIONS)
  parameters = np.asarray(parameters, dtype=np.float64)
  if parameters.shape != (ACTION_SIZE,):
    raise ValueError(
      f'Expected {ACTION_SIZE} gait parameters, got shape {parameters.shape}.'
    )
  # 'at_lift_off' holds a whole curve through a swing (the task does that):
  # any one curve is the 'none' curve.
  padded = np.append(parameters, 0.0)  # Index -1 reads the 0 of Table I.
  points = np.stack(
    [padded[_CONTROL_POINT_X], padded[_CONTROL_POINT_Y]], axis=-1
  )
  if continuity == 'tie_swing_ends':
    points[0, 0] = -parameters[10]
    points[-1, 0] = parameters[10]
  return points


def paper_curve(parameters, continuity: str = 'none') -> FootCurve:
  """The paper's foot curve from its 12 gait parameters (metres)."""
  parameters = np.asarray(parameters, dtype=np.float64)
  return FootCurve(
    paper_control_points(parameters, continuity),
    float(parameters[10]),
    float(parameters[11]),
  )


def hyun_control_points(half_stride: float, clearance: float) -> np.ndarray:
  """Hyun et al.'s swing control points (12, 2) for half stride L, height h."""
  return np.stack([half_stride * HYUN_X_IN_L, clearance * HYUN_Y_IN_H], axis=-1)


def hyun_curve(
  half_stride: float, clearance: float, stance_depth: float
) -> FootCurve:
  """Hyun's swing curve with a matching stance of the same half stride."""
  return FootCurve(
    hyun_control_points(half_stride, clearance),
    float(half_stride),
    float(stance_depth),
  )


def swing_apex_height(swing_points, samples: int = 2001) -> float:
  """Highest y of the swing curve (sampled: a design figure, not per step)."""
  s = np.linspace(0.0, 1.0, samples)
  return float(bezier.bezier_curve(swing_points, s)[:, 1].max())


def foot_reach(
  convention: str = 'authors',
  k: float = DEFAULT_K,
  stance_depth_scale: float = 1.0,
) -> tuple[float, float]:
  """(highest swing apex, deepest stance) over every action, in metres.

  Each swing height is a non-negative (Bernstein) blend of the y control
  points, so no action, however it changes from step to step, lifts a foot
  above the curve whose every y point is at the top of its range; the
  stance presses at most to a11's lowest value. The pair bounds the
  obstacles a foot can step over (docs/trajectory_generator.md).
  """
  ranges = parameter_ranges(convention, k, stance_depth_scale)
  apex = swing_apex_height(paper_control_points(ranges[:, 1]))
  return apex, float(ranges[11, 0])  # a11: the stance depth.


RAHME_BASE_CLEARANCE_IN_K = 0.3524091207569321
"""h0 / k of Rahme et al.'s zero action, as `rahme_base_clearance_in_k`
derives it (they agree to 1e-15, tests/test_control_generators.py). A
constant, so that the default config is the same number on every machine
and in every release of the sampled derivation: it is the value every
committed Rahme et al. run was trained with (its config.json)."""


@functools.cache
def rahme_base_clearance_in_k() -> float:
  """h0 / k such that Hyun's curve at a = 0 has the authors' template apex.

  Hyun's heights (0.9h, 1.1h) cannot match the template's (0.3k, 0.4k) point
  by point, so the 10-D baseline's zero action is matched to the 12-D one by
  the swing apex, the figure that decides obstacle clearance: h0 = 0.3524 k
  (h0 = k/3 would match P2..P6 instead, with an apex 5.4 % lower).
  """
  template = paper_control_points(AUTHORS_TEMPLATE_IN_K)
  return swing_apex_height(template) / swing_apex_height(
    hyun_control_points(1.0, 1.0)
  )


def rahme_curve(
  action, k: float, base_clearance: float, stance_depth: float
) -> FootCurve:
  """Rahme et al.'s curve from action[0:2]: L = k (1 + a0), h = h0 (1 + a1)."""
  half_stride = _check_k(k) * (1.0 + float(action[0]))
  clearance = base_clearance * (1.0 + float(action[1]))
  return hyun_curve(half_stride, clearance, stance_depth)


def rahme_residuals(action, residual_scale: float) -> np.ndarray:
  """Per-leg foot offsets (4, 2): action[2:10] = (x, y) of FL, FR, RL, RR."""
  action = np.asarray(action, dtype=np.float64)
  return residual_scale * action[2:RAHME_ACTION_SIZE].reshape(4, 2)


def foot_offsets(phases, curve: FootCurve) -> np.ndarray:
  """Foot offsets (legs, 2) from the neutral points at the legs' phases.

  Stance curve for S in [0, 1), swing Bezier at s = S - 1 for S in [1, 2).
  The direct (reference) evaluation; `fast_path` gives the same numbers.
  Callers add `rat_constants.NEUTRAL_FOOT_POSITION` (and any residuals).
  """
  phases = np.asarray(phases, dtype=np.float64)
  in_stance = phases < 1.0
  stance = bezier.stance_curve(
    np.where(in_stance, phases, 0.0), curve.half_stride, curve.stance_depth
  )
  swing = bezier.bezier_curve(
    curve.swing_points, np.clip(phases - 1.0, 0.0, 1.0)
  )
  return np.where(in_stance[..., np.newaxis], stance, swing)
