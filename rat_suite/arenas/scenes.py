"""The paper's obstacle scenes (Fig. 4): planks, hills and logs.

Sizes follow the authors' scene files (see `docs/terrains.md`), fitted to
this rat: torso about 5 cm above the ground when standing, hips 0.12 m front
to rear, front feet 0.064 m ahead of the torso origin, feet lifted about
1 cm by the template (zero-action Bezier) gait, which covers about 1.2 m in
10 s on flat ground and drifts about 2 cm sideways. The obstacles are meant
to slow or stop that gait (on the authors' model it went 1.38 m on flat,
0.33 m on planks, 0.99 m on hills, 0.72 m on logs in 10 s).

Every obstacle is a static geom of the world body, uses the arena's
obstacle material and is one of `ground_geoms`. The rat starts at x = 0
facing +x on flat floor; `ground_height(x, y)` is exact for every scene (it
is what a ray cast straight down meets).
"""

from collections.abc import Sequence
import math

from dm_control import mjcf
import numpy as np

from rat_suite import validation
from rat_suite.arenas import floors

# Same friction as the floor: obstacles differ in shape only.
_FRICTION = (1.0, 0.02, 0.01)


class _ObstacleArena(floors.RatArena):
  """A `RatArena` with static obstacles added to `ground_geoms`."""

  def _start_obstacles(self) -> None:
    self._obstacles: list[mjcf.Element] = []

  def _add_obstacle(self, **attributes) -> mjcf.Element:
    geom = self._mjcf_root.worldbody.add(
      'geom', material=self._obstacle_material, friction=_FRICTION, **attributes
    )
    self._obstacles.append(geom)
    return geom

  def _check_fits(self, far_x: float, half_width: float) -> None:
    if far_x > self.length_ahead:
      raise ValueError(
        f'The obstacles reach x = {far_x:g} m, past the floor '
        f'(length_ahead = {self.length_ahead:g} m).'
      )
    if half_width > self._half_width:
      raise ValueError(
        f'The obstacles are {2 * half_width:g} m across, wider '
        f'than the floor (half_width = {self._half_width:g} m).'
      )

  @property
  def ground_geoms(self) -> Sequence[mjcf.Element]:
    return (self._ground_geom,) + tuple(self._obstacles)

  @property
  def obstacle_geoms(self) -> Sequence[mjcf.Element]:
    return tuple(self._obstacles)


class Planks(_ObstacleArena):
  """Scene 2: boards lying across the path.

  Defaults (the authors' scene but wider): three boards, each 0.1 m deep
  along the path, 1.0 m wide across it and 1 cm proud (about the template gait's foot
  lift: a foot swinging forward catches the board's edge, so the template
  gait is blocked or slowed), 0.2 m of floor between one board and the next
  (so 0.3 m centre to centre: the 0.12 m hip base never has both pairs of
  feet on one board, every board must be climbed on and off by the front
  and then the hind legs). The first board's near edge is 0.25 m ahead of
  the torso: 0.19 m ahead of the front feet, so the gait starts on the
  floor, and the hind feet meet it once the torso is at about 0.31 m,
  which is where the authors' template gait stopped (0.33 m: "the front legs
  stride over the first plank, but the rear legs are blocked"). This rat's
  template gait stalls there and at the following boards, turns a little
  at each, and gets 0.9 m in 10 s against 1.23 m on flat.

  Width: 1.0 m, not the authors' 0.4 m. On 0.4 m boards the template gait,
  deflected at every board, ends 0.27 m off its line, past the boards' ends
  (0.2 m): a gait, or a learned policy, can go round them instead of over
  them. Across 1.0 m it cannot in 10 s. `width=0.4` gives the paper's scene.
  """

  # dm_control's pattern: each arena's _build takes its own keywords.
  def _build(  # type: ignore[override]
    self,
    name: str = 'planks',
    num_planks: int = 3,
    depth: float = 0.1,
    width: float = 1.0,
    height: float = 0.01,
    spacing: float = 0.2,
    first_distance: float = 0.25,
    **floor_kwargs,
  ) -> None:
    """Builds the arena.

    Args:
      name: Name of the arena's MJCF model.
      num_planks: Boards along the path (paper: 3).
      depth: Size of a board along the path, metres (0.1).
      width: Size of a board across the path, metres (1.0; the paper's
        scene: 0.4).
      height: How far a board stands proud of the floor, metres (0.01).
      spacing: Floor between one board's far edge and the next board's near
        edge, metres (0.2).
      first_distance: x of the first board's near edge, metres (0.25).
      **floor_kwargs: Settings of `RatArena` (floor size, solver).
    """
    super()._build(name=name, **floor_kwargs)
    self._num_planks = validation.count(num_planks, 'num_planks')
    self._depth = validation.positive(depth, 'depth')
    self._width = validation.positive(width, 'width')
    self._height = validation.positive(height, 'height')
    self._spacing = validation.non_negative(spacing, 'spacing')
    self._first_distance = validation.non_negative(
      first_distance, 'first_distance'
    )
    self._near_edges = self._first_distance + np.arange(self._num_planks) * (
      self._depth + self._spacing
    )
    far = self._near_edges[-1] + self._depth if self._num_planks else 0.0
    self._check_fits(far, self._width / 2)
    self._start_obstacles()
    for i, near in enumerate(self._near_edges):
      self._add_obstacle(
        name=f'plank_{i}',
        type='box',
        size=(self._depth / 2, self._width / 2, self._height / 2),
        pos=(near + self._depth / 2, 0.0, self._height / 2),
      )

  @property
  def plank_near_edges(self) -> np.ndarray:
    """x of each board's near edge, metres."""
    return self._near_edges.copy()

  @property
  def max_ground_height(self) -> float:
    return self._height

  def ground_height(self, x: float, y: float) -> float:
    if abs(y) > self._width / 2:
      return 0.0
    on = (x >= self._near_edges) & (x <= self._near_edges + self._depth)
    return self._height if np.any(on) else 0.0


class Hills(_ObstacleArena):
  """Scene 3: ridges across the path.

  Defaults (the authors' scene): two ridges, each a 10 degree slope up to a
  crest 7 cm high and the same slope down, so each is 2 x 0.07 / tan(10 deg)
  = 0.794 m long; crests 0.8 m apart, so the ridges almost meet (6 mm of
  floor between them). 10 degrees is a climb the template gait manages (the
  authors' template went 0.99 m against 1.38 m on flat; this rat's goes
  1.20 m against 1.23 m, barely slowed; at `slope_deg=15` it goes 0.83 m
  and falls). The 20 degree turn over a crest, spread across the 0.12 m hip
  base, lifts the ground under the trunk by only 1 cm, well under the 2.8 cm
  between the chest and the feet, so the trunk does not ground. The first ridge's foot is
  0.25 m ahead of the torso (0.19 m ahead of the front feet): the rat
  starts on the floor. 1 m across, so the rat cannot walk round them.

  Each slope is an inclined box whose top face is the slope and whose bottom
  lies below the floor: the surface is continuous, planar on each slope,
  and contacts with it are exact box contacts.
  """

  # dm_control's pattern: each arena's _build takes its own keywords.
  def _build(  # type: ignore[override]
    self,
    name: str = 'hills',
    num_hills: int = 2,
    slope_deg: float = 10.0,
    crest_height: float = 0.07,
    crest_spacing: float = 0.8,
    width: float = 1.0,
    first_distance: float = 0.25,
    **floor_kwargs,
  ) -> None:
    """Builds the arena.

    Args:
      name: Name of the arena's MJCF model.
      num_hills: Ridges along the path (paper: 2).
      slope_deg: Slope of both sides of a ridge, degrees (10), in (0, 45).
      crest_height: Height of each crest, metres (0.07).
      crest_spacing: Distance from one crest to the next, metres (0.8); at
        least a ridge's length, 2 crest_height / tan(slope).
      width: Size of the ridges across the path, metres (1.0).
      first_distance: x where the first ridge starts to rise, metres (0.25).
      **floor_kwargs: Settings of `RatArena` (floor size, solver).
    """
    super()._build(name=name, **floor_kwargs)
    self._num_hills = validation.count(num_hills, 'num_hills')
    slope_deg = validation.positive(slope_deg, 'slope_deg')
    if slope_deg >= 45:
      raise ValueError(
        f'slope_deg must be below 45 degrees, got {slope_deg!r}.'
      )
    self._slope = math.radians(slope_deg)
    self._crest_height = validation.positive(crest_height, 'crest_height')
    self._half_base = self._crest_height / math.tan(self._slope)
    self._crest_spacing = validation.positive(crest_spacing, 'crest_spacing')
    if self._num_hills > 1 and self._crest_spacing < 2 * self._half_base - 1e-9:
      raise ValueError(
        f'crest_spacing ({self._crest_spacing:g} m) must be at least a '
        f"ridge's length (2 crest_height / tan(slope) = "
        f'{2 * self._half_base:g} m), or the ridges overlap.'
      )
    self._width = validation.positive(width, 'width')
    self._first_distance = validation.non_negative(
      first_distance, 'first_distance'
    )
    self._crests = (
      self._first_distance
      + self._half_base
      + np.arange(self._num_hills) * self._crest_spacing
    )
    far = self._crests[-1] + self._half_base if self._num_hills else 0.0
    self._check_fits(far, self._width / 2)

    self._start_obstacles()
    slope_length = self._crest_height / math.sin(self._slope)
    # Thick enough that the slab's underside is below the floor everywhere.
    thickness = self._crest_height / math.cos(self._slope) + 0.01
    sin, cos = math.sin(self._slope), math.cos(self._slope)
    for i, crest in enumerate(self._crests):
      for side, sign in (('up', 1.0), ('down', -1.0)):
        # Middle of the slope's top face, then half the thickness inward.
        mid_x = crest - sign * self._half_base / 2
        mid_z = self._crest_height / 2
        normal = np.array([-sign * sin, 0.0, cos])
        centre = np.array([mid_x, 0.0, mid_z]) - thickness / 2 * normal
        # A rotation of -sign * slope about y turns +x up (sign 1) or down.
        self._add_obstacle(
          name=f'hill_{i}_{side}',
          type='box',
          size=(slope_length / 2, self._width / 2, thickness / 2),
          pos=centre,
          euler=(0.0, -sign * self._slope, 0.0),
        )

  @property
  def crest_positions(self) -> np.ndarray:
    """x of each crest, metres."""
    return self._crests.copy()

  @property
  def max_ground_height(self) -> float:
    return self._crest_height if self._num_hills else 0.0

  def ground_height(self, x: float, y: float) -> float:
    if abs(y) > self._width / 2 or not self._num_hills:
      return 0.0
    rise = self._crest_height - np.abs(x - self._crests) * math.tan(self._slope)
    return float(max(0.0, np.max(rise)))


class Logs(_ObstacleArena):
  """Scene 4: logs lying across the path, mostly buried.

  Defaults (the authors' scene): cylinders of radius 0.1 m, axes across the
  path, 0.15 m apart centre to centre; the first three stand 1 cm proud of
  the floor (a bump 8.7 cm long at the floor, about the template gait's foot
  lift), the next four 3 cm proud (14.3 cm long, three times the foot lift,
  their flanks meeting the floor at 46 degrees: they stop the template
  gait's feet). Between two 3 cm logs the floor shows for only 7 mm. The
  first log's axis is 0.3 m ahead of the torso (its bump begins 0.256 m
  ahead, 0.19 m ahead of the front feet), so the rat starts on the floor and
  meets the first 3 cm log with its front feet when the torso is at about
  0.61 m. How far the template gait and the trained policies get is
  measured in docs/results.md ("The 3 cm logs"). The logs are 1 m long, so
  the rat cannot walk round them.
  """

  OBSTACLE_HEIGHT_LIMIT_SETTING = 'max_proud_height'

  # dm_control's pattern: each arena's _build takes its own keywords.
  def _build(  # type: ignore[override]
    self,
    name: str = 'logs',
    radius: float = 0.1,
    proud_heights: Sequence[float] = (0.01,) * 3 + (0.03,) * 4,
    spacing: float = 0.15,
    length: float = 1.0,
    first_distance: float = 0.3,
    max_proud_height: float | None = None,
    **floor_kwargs,
  ) -> None:
    """Builds the arena.

    Args:
      name: Name of the arena's MJCF model.
      radius: Radius of every log, metres (0.1).
      proud_heights: How far each log's top stands above the floor, metres,
        in order along the path (three at 0.01, then four at 0.03). Each in
        (0, radius].
      spacing: Distance between neighbouring log axes, metres (0.15).
      length: Length of the logs (across the path), metres (1.0).
      first_distance: x of the first log's axis, metres (0.3).
      max_proud_height: The tallest `obstacle_height` (the proud height of
        the tallest logs, a curriculum's top level) an episode may set, in
        [max(proud_heights), radius]; None: max(proud_heights), no higher.
        The tallest logs are built this proud and lowered at each episode:
        MuJoCo's collision test keeps the volumes a geom was compiled in.
      **floor_kwargs: Settings of `RatArena` (floor size, solver).
    """
    super()._build(name=name, **floor_kwargs)
    self._radius = validation.positive(radius, 'radius')
    proud = np.asarray(proud_heights, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(proud) & (proud > 0) & (proud <= self._radius)):
      raise ValueError(
        'proud_heights must each be in (0, radius = '
        f'{self._radius:g}], got {list(proud_heights)!r}.'
      )
    self._proud = proud
    self._spacing = validation.positive(spacing, 'spacing')
    self._length = validation.positive(length, 'length')
    self._first_distance = validation.non_negative(
      first_distance, 'first_distance'
    )
    self._axes_x = self._first_distance + np.arange(len(proud)) * self._spacing
    self._axes_z = proud - self._radius
    tallest = float(max(proud, default=0.0))
    # The logs an obstacle height raises or lowers: the scene's tallest.
    self._tall = proud == tallest if len(proud) else np.zeros(0, bool)
    if max_proud_height is None:
      self._height_limit = tallest
    else:
      limit = validation.positive(max_proud_height, 'max_proud_height')
      if not tallest <= limit <= self._radius:
        raise ValueError(
          f'max_proud_height must be in [max(proud_heights) = {tallest:g}, '
          f'radius = {self._radius:g}], got {max_proud_height!r}.'
        )
      self._height_limit = float(limit)
    self._obstacle_height_limit = self._height_limit
    built = np.where(self._tall, self._height_limit, proud)
    self._ground = _LogsGround(
      self._axes_x, built - self._radius, self._radius, self._length / 2
    )
    far = (self._axes_x[-1] + self._radius) if len(proud) else 0.0
    self._check_fits(far, self._length / 2)
    self._start_obstacles()
    for i, (x, z) in enumerate(zip(self._axes_x, self._ground.axes_z)):
      self._add_obstacle(
        name=f'log_{i}',
        type='cylinder',
        size=(self._radius, self._length / 2),
        pos=(x, 0.0, z),
        quat=(math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0),
      )

  @property
  def log_positions(self) -> np.ndarray:
    """x of each log's axis, metres."""
    return self._axes_x.copy()

  @property
  def proud_heights(self) -> np.ndarray:
    return self._proud.copy()

  @property
  def bump_ends(self) -> np.ndarray:
    """x where each log's bump meets the floor again beyond its axis,
    metres: the axis plus half the chord the floor cuts, sqrt(r^2 - (r -
    proud)^2)."""
    return self._axes_x + np.sqrt(self._radius**2 - self._axes_z**2)

  @property
  def max_ground_height(self) -> float:
    return self._height_limit

  def episode_proud_heights(self) -> np.ndarray:
    """Every log's proud height in the coming episodes."""
    if self._obstacle_height is None:
      return self._proud.copy()
    return np.where(self._tall, self._obstacle_height, self._proud)

  def regenerate_terrain(self, physics, random_state) -> None:
    """Moves the tallest logs to this episode's proud height, when it is
    not where they stand (no recompile; nothing is drawn)."""
    del random_state
    axes_z = self.episode_proud_heights() - self._radius
    binding = physics.bind(self._obstacles)
    pos = np.array(binding.pos)
    if len(pos) and np.array_equal(pos[:, 2], axes_z):
      self._ground = _LogsGround(
        self._axes_x, axes_z, self._radius, self._length / 2
      )
      return
    pos[:, 2] = axes_z
    binding.pos = pos
    self._ground = _LogsGround(
      self._axes_x, axes_z, self._radius, self._length / 2
    )
    floors.update_static_poses(physics)

  def episode_ground(self):
    # Frozen per episode: replaced, never changed, at the next one.
    return self._ground

  def ground_height(self, x: float, y: float) -> float:
    return self._ground(x, y)


class _LogsGround:
  """The ground height over one episode's logs (axes at `axes_z`)."""

  def __init__(
    self,
    axes_x: np.ndarray,
    axes_z: np.ndarray,
    radius: float,
    half_length: float,
  ) -> None:
    self.axes_x = np.array(axes_x, dtype=np.float64)
    self.axes_z = np.array(axes_z, dtype=np.float64)
    self._radius = float(radius)
    self._half_length = float(half_length)

  def __call__(self, x: float, y: float) -> float:
    if abs(y) > self._half_length or not len(self.axes_x):
      return 0.0
    dx = np.abs(x - self.axes_x)
    inside = dx <= self._radius
    if not np.any(inside):
      return 0.0
    tops = self.axes_z[inside] + np.sqrt(self._radius**2 - dx[inside] ** 2)
    return float(max(0.0, np.max(tops)))
