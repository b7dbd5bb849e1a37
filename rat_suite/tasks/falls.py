"""When the rat counts as fallen: pure tests on quantities the task reads.

A fall is the rat tipped over or lying stuck, not a belly that brushes an
obstacle while the feet still carry the rat (`FallRule`, `fall_update`). A
rule where any trunk or head contact is a fall is available for comparison
(`CONTACT_RULE`, with `contacts_touch_any`). The figures behind the defaults
and the calls a task makes are in `docs/twin.md`.
"""

import dataclasses
import math

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class FallRule:
  """When the rat counts as fallen.

  Tipped over: the torso's up axis more than `max_tilt_deg` from the world's
  vertical (on its side is 90 degrees, on its back 180). Stuck: the torso
  origin less than `min_height_m` above the terrain below it for at least
  `stuck_time_s`. With `body_contact`, any trunk or head contact is a fall
  as well (`CONTACT_RULE`, for comparison).

  Attributes:
    max_tilt_deg: Largest tilt still upright, in (0, 180].
    min_height_m: Height of the torso origin above the terrain below which it
      counts as low; None: never low. Standing, it is 0.049 m; lying on its
      chest, 0.021 m. The default 0.03 m is 61 % of standing height, with the
      chest 9 mm from the ground.
    stuck_time_s: How long the torso must stay low to be stuck; 0: at once.
    body_contact: A trunk or head contact is a fall.
  """

  max_tilt_deg: float = 60.0
  min_height_m: float | None = 0.03
  stuck_time_s: float = 1.0
  body_contact: bool = False

  def __post_init__(self):
    if not 0 < self.max_tilt_deg <= 180:
      raise ValueError(
        f'max_tilt_deg must lie in (0, 180], got {self.max_tilt_deg!r}.'
      )
    if self.min_height_m is not None and not np.isfinite(self.min_height_m):
      raise ValueError(
        f'min_height_m must be finite or None, got {self.min_height_m!r}.'
      )
    if not (np.isfinite(self.stuck_time_s) and self.stuck_time_s >= 0):
      raise ValueError(f'stuck_time_s must be >= 0, got {self.stuck_time_s!r}.')

  @property
  def min_up_z(self) -> float:
    """The smallest world-z component of the torso's up axis still upright."""
    return max_tilt_to_min_up_z(self.max_tilt_deg)

  def stuck_steps(self, control_timestep: float) -> int:
    """Consecutive low steps that make the rat stuck (at least 1)."""
    if not control_timestep > 0:
      raise ValueError(
        f'control_timestep must be positive, got {control_timestep!r}.'
      )
    # The tolerance keeps 1.0 s / 0.002 s at 500 steps, not 501.
    return max(1, math.ceil(self.stuck_time_s / control_timestep - 1e-9))


DEFAULT_RULE = FallRule()
"""Tipped past 60 degrees, or the torso origin below 3 cm for 1 s."""

CONTACT_RULE = FallRule(min_height_m=None, body_contact=True)
"""Tipped past 60 degrees, or any trunk or head contact (for comparison)."""

RULES = {'tipped_or_stuck': DEFAULT_RULE, 'body_contact': CONTACT_RULE}
"""Named rules, for settings given as strings."""


def fall_update(
  torso_up_z: float,
  height_above_ground: float,
  low_steps: int,
  min_up_z: float,
  min_height_m: float,
  stuck_steps: int,
) -> tuple[bool, int]:
  """One rat's fall test after a step: the one rule, plain numbers.

  Compiled as it stands for the per-step batch kernels (`step_rule`).
  `min_height_m` NaN means never low (the rule's None).

  Returns:
    (fallen, the count of consecutive low steps including this one).
  """
  low = height_above_ground < min_height_m  # False for NaN.
  new_low_steps = low_steps + 1 if low else 0
  return (torso_up_z < min_up_z or new_low_steps >= stuck_steps, new_low_steps)


def rule_numbers(
  rule: FallRule, control_timestep: float
) -> tuple[float, float, int]:
  """(min_up_z, min_height_m or NaN, stuck_steps) of a rule, for kernels."""
  return (
    rule.min_up_z,
    math.nan if rule.min_height_m is None else float(rule.min_height_m),
    rule.stuck_steps(control_timestep),
  )


def height_above_terrain(
  model: mujoco.MjModel,
  data: mujoco.MjData,
  point: np.ndarray,
  exclude_geoms: np.ndarray,
  max_hits: int = 16,
) -> float:
  """Height of `point` above the first surface straight below it.

  A vertical ray from `point` that passes through the geoms marked in
  `exclude_geoms` (the rat's own: the torso origin lies inside its trunk and
  spine cover, and a ray from inside a geom stops where it leaves it), so
  that it stops on the floor or an obstacle.

  Args:
    model: The compiled model.
    data: Its data, after the step (geom poses current).
    point: (3,) world position, e.g. the torso origin `data.xpos[torso]`.
    exclude_geoms: (ngeom,) bool, True for geoms the ray passes through.
    max_hits: Most excluded geoms the ray goes through before giving up.

  Returns:
    The height in metres; inf where nothing lies below.
  """
  start = np.array(point, dtype=np.float64)
  down = np.array([0.0, 0.0, -1.0])
  geom_id = np.zeros(1, dtype=np.int32)
  travelled = 0.0
  for _ in range(max_hits):
    distance = mujoco.mj_ray(model, data, start, down, None, 1, -1, geom_id)
    if geom_id[0] < 0:
      return math.inf
    if not exclude_geoms[geom_id[0]]:
      return travelled + distance
    # Past the excluded geom's surface, by a margin well below a millimetre.
    step = distance + 1e-6
    travelled += step
    start[2] -= step
  return math.inf


def max_tilt_to_min_up_z(max_tilt_deg: float) -> float:
  """The smallest world-z component of the torso's up axis still upright."""
  if not 0 < max_tilt_deg <= 180:
    raise ValueError(
      f'max_tilt_deg must lie in (0, 180], got {max_tilt_deg!r}.'
    )
  return math.cos(math.radians(max_tilt_deg))


def contacts_touch_any(
  contact_geom_pairs: np.ndarray, geom_mask: np.ndarray
) -> bool:
  """Whether any contact involves a geom marked in `geom_mask`.

  Args:
    contact_geom_pairs: (ncon, 2) geom ids of the active contacts.
    geom_mask: (ngeom,) bool, True for the geoms of interest. A lookup table
      rather than a list of ids: it runs every step, and a table lookup is
      cheaper than a search (`np.isin`).
  """
  if contact_geom_pairs.size == 0:
    return False
  return bool(geom_mask[contact_geom_pairs].any())
