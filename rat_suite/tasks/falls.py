"""When the rat counts as fallen: pure tests on quantities the task reads."""

import math

import numpy as np


def max_tilt_to_min_up_z(max_tilt_deg: float) -> float:
  """The smallest world-z component of the torso's up axis still upright."""
  if not 0 < max_tilt_deg <= 180:
    raise ValueError(f'max_tilt_deg must lie in (0, 180], got {max_tilt_deg!r}.')
  return math.cos(math.radians(max_tilt_deg))


def has_fallen(torso_up_z: float, body_touches_ground: bool,
               min_up_z: float, body_contact_is_fall: bool = True) -> bool:
  """The rat has fallen when its torso is tipped over or lies on the ground.

  Args:
    torso_up_z: World z component of the torso's up axis (1 upright, -1 on
      its back).
    body_touches_ground: Whether a trunk or head geom touches the ground or an
      obstacle (the legs collapsed, or the rat rolled over).
    min_up_z: Tipped over below this (see `max_tilt_to_min_up_z`).
    body_contact_is_fall: Whether trunk contact alone counts as a fall.
  """
  return torso_up_z < min_up_z or (body_contact_is_fall and body_touches_ground)


def contacts_touch_any(contact_geom_pairs: np.ndarray,
                       geom_mask: np.ndarray) -> bool:
  """Whether any contact involves a geom marked in `geom_mask`.

  Args:
    contact_geom_pairs: (ncon, 2) geom ids of the active contacts.
    geom_mask: (ngeom,) bool, True for the geoms of interest. A lookup table
      rather than a list of ids: it runs every step, and indexing is several
      times cheaper than `np.isin`.
  """
  if contact_geom_pairs.size == 0:
    return False
  return bool(geom_mask[contact_geom_pairs].any())
