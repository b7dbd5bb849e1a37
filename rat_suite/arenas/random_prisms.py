"""The 'random' arena: the paper's environment randomisation (Section IV-B).

The rat's path ahead of its start is tiled with non-overlapping rectangular
prisms of a fixed footprint (length x width) whose heights are drawn from
U(0, h_max) at every episode. The defaults are the authors' experiments: a
grid of 45 tiles along the path by 10 across, each 0.1 m x 0.1 m (1.0 m x
4.5 m in all), h_max = 0.01 m (the template gait lifts its feet about 1 cm).

Two parts, as in MuJoCo Playground's pure randomisers:

- `prism_layout(random_state_or_seed, config)` is a pure function (no
  simulator) from a seed and a `PrismConfig` to a `PrismLayout`: tile centres,
  half sizes and heights. It is tested alone and shared by every path that
  needs a terrain.
- `RandomPrisms`, the arena, builds a fixed set of box geoms once (one per
  tile, each `h_max` tall) and lowers them in the compiled model at each
  episode so that each box's top stands at its drawn height (a box
  whose top is at 0 is flush with the floor). Nothing is recompiled, so a
  reset costs little more than on flat ground.

Why the boxes are built with their tops at h_max and only ever moved down:
MuJoCo builds a bounding-volume hierarchy of the world body's geoms when it
compiles the model, and its mid-phase collision test uses those compile-time
boxes. A geom moved outside the volume it was compiled in silently stops
colliding. A box built spanning [0, h_max] and lowered to span
[h - h_max, h] keeps all of its part above the floor inside the compiled
volume, so every contact above the floor is still found. (One body per tile
would avoid the issue but made `mj_step` 4x slower than world geoms.)
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses

from dm_control import mjcf
from dm_control.composer import variation
from dm_control.composer.variation import base as variation_base
import numpy as np

from rat_suite import validation
from rat_suite.arenas import floors

DEFAULT_TILE_LENGTH = 0.1
DEFAULT_TILE_WIDTH = 0.1
DEFAULT_MAX_HEIGHT = 0.01
DEFAULT_TILES_ALONG = 45
DEFAULT_TILES_ACROSS = 10
DEFAULT_GAP = 0.0
DEFAULT_START_DISTANCE = 0.15

# A box needs a positive height even when h_max is 0: tiles are then this
# thick and stay flush with the floor.
_MIN_BOX_HEIGHT = 0.001

# Tile colours: low tiles dark, tall tiles light (visual only), so that the
# drawn heights read in an image.
_LOW_RGBA = np.array([0.42, 0.29, 0.18, 1.0])
_HIGH_RGBA = np.array([0.86, 0.70, 0.46, 1.0])


@dataclasses.dataclass(frozen=True)
class PrismConfig:
  """Where the tiles are and how tall they may be; all lengths in metres.

  The grid is `tiles_along` tiles along +x (the rat's heading) by
  `tiles_across` across, centred on y = `centre_y`. The first row's near
  edge is `start_distance` ahead of the rat's start (the torso origin,
  x = 0): the rat's front feet stand at x = 0.064 m (hips 0.06 m ahead of
  the torso, feet below the hips, radius 4 mm), so 0.15 m leaves 8.6 cm of
  flat ground in front of them, more than one template stride (6 cm): the
  rat settles and starts its gait on the floor, and its first steps onto
  the tiles are already part of the walk.
  """

  tile_length: float = DEFAULT_TILE_LENGTH
  """Footprint of a tile along the path (x)."""
  tile_width: float = DEFAULT_TILE_WIDTH
  """Footprint of a tile across the path (y)."""
  max_height: float = DEFAULT_MAX_HEIGHT
  """h_max: each tile's top is at a height drawn from U(0, h_max)."""
  tiles_along: int = DEFAULT_TILES_ALONG
  tiles_across: int = DEFAULT_TILES_ACROSS
  gap: float = DEFAULT_GAP
  """Floor left between neighbouring tiles (0: the tiles touch)."""
  start_distance: float = DEFAULT_START_DISTANCE
  """x of the near edge of the first row."""
  centre_y: float = 0.0
  """y of the middle of the grid (the rat starts at y = 0)."""

  def __post_init__(self):
    validation.positive(self.tile_length, 'tile_length')
    validation.positive(self.tile_width, 'tile_width')
    validation.non_negative(self.max_height, 'max_height')
    validation.count(self.tiles_along, 'tiles_along', minimum=1)
    validation.count(self.tiles_across, 'tiles_across', minimum=1)
    validation.non_negative(self.gap, 'gap')
    validation.non_negative(self.start_distance, 'start_distance')
    if isinstance(self.centre_y, bool) or not np.isfinite(self.centre_y):
      raise ValueError(
        f'centre_y must be a finite number, got {self.centre_y!r}.'
      )

  @property
  def num_tiles(self) -> int:
    return self.tiles_along * self.tiles_across

  @property
  def extent_along(self) -> float:
    """Length of the tiled area along x, gaps included."""
    return (
      self.tiles_along * self.tile_length + (self.tiles_along - 1) * self.gap
    )

  @property
  def extent_across(self) -> float:
    """Width of the tiled area across the path, gaps included."""
    return (
      self.tiles_across * self.tile_width + (self.tiles_across - 1) * self.gap
    )

  def tile_centres(self) -> np.ndarray:
    """(n, 2) tile centres, row by row along x, across y within a row."""
    along = (
      self.start_distance
      + self.tile_length / 2
      + np.arange(self.tiles_along) * (self.tile_length + self.gap)
    )
    across = (
      self.centre_y
      - self.extent_across / 2
      + self.tile_width / 2
      + np.arange(self.tiles_across) * (self.tile_width + self.gap)
    )
    xx, yy = np.meshgrid(along, across, indexing='ij')
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class PrismLayout:
  """One terrain: n tiles with their footprints and heights.

  Attributes:
    centres: (n, 2) tile centres (x, y) in metres.
    half_sizes: (n, 2) half the footprint (along x, across y) of each tile.
    heights: (n,) height of each tile's top above the floor, in metres.
  """

  centres: np.ndarray
  half_sizes: np.ndarray
  heights: np.ndarray

  def __post_init__(self):
    for field in ('centres', 'half_sizes', 'heights'):
      array = np.array(getattr(self, field), dtype=np.float64)
      array.setflags(write=False)
      object.__setattr__(self, field, array)
    n = len(self.heights)
    if (
      self.heights.shape != (n,)
      or self.centres.shape != (n, 2)
      or self.half_sizes.shape != (n, 2)
    ):
      raise ValueError(
        'A layout needs centres (n, 2), half_sizes (n, 2) and heights (n,); '
        f'got {self.centres.shape}, {self.half_sizes.shape}, '
        f'{self.heights.shape}.'
      )
    if not np.all(self.half_sizes > 0):
      raise ValueError('half_sizes must be positive.')
    if not np.all(self.heights >= 0):
      raise ValueError('heights must be >= 0.')

  @property
  def num_tiles(self) -> int:
    return len(self.heights)

  def height_at(self, x: float, y: float) -> float:
    """Top of the terrain at (x, y): the tallest tile there, else the floor.

    A point on the shared edge of two tiles gets the taller one (what a
    ray cast down from above meets), within 1 nm.
    """
    inside = np.all(
      np.abs(self.centres - (x, y)) <= self.half_sizes + 1e-9, axis=1
    )
    if not np.any(inside):
      return 0.0
    return float(np.max(self.heights[inside]))

  def __eq__(self, other) -> bool:
    if not isinstance(other, PrismLayout):
      return NotImplemented
    return (
      np.array_equal(self.centres, other.centres)
      and np.array_equal(self.half_sizes, other.half_sizes)
      and np.array_equal(self.heights, other.heights)
    )

  # Unhashable, as __eq__ compares arrays (typeshed's idiom).
  __hash__ = None  # type: ignore[assignment]


def _as_random_state(random_state_or_seed):
  if isinstance(
    random_state_or_seed, (np.random.RandomState, np.random.Generator)
  ):
    return random_state_or_seed
  if isinstance(random_state_or_seed, bool) or not isinstance(
    random_state_or_seed, (int, np.integer)
  ):
    raise TypeError(
      'Expected an integer seed or a numpy RandomState or '
      f'Generator, got {type(random_state_or_seed).__name__}.'
    )
  return np.random.RandomState(int(random_state_or_seed))


def prism_layout(
  random_state_or_seed, config: PrismConfig = PrismConfig()
) -> PrismLayout:
  """Draws one terrain: the grid of `config` with heights U(0, max_height).

  Pure: no simulator. The same seed (or a RandomState in the same state)
  gives the same layout. Draws exactly `config.num_tiles` uniforms.

  Args:
    random_state_or_seed: An integer seed, or a `np.random.RandomState` (or
      `Generator`) to draw from; a given state advances.
    config: The grid and h_max.

  Returns:
    The `PrismLayout`, tiles in the order of `config.tile_centres()`.
  """
  random_state = _as_random_state(random_state_or_seed)
  heights = random_state.uniform(0.0, config.max_height, size=config.num_tiles)
  half_sizes = np.tile(
    [config.tile_length / 2, config.tile_width / 2], (config.num_tiles, 1)
  )
  return PrismLayout(
    centres=config.tile_centres(), half_sizes=half_sizes, heights=heights
  )


def flat_layout(config: PrismConfig = PrismConfig()) -> PrismLayout:
  """The grid of `config` with every tile flush with the floor."""
  return PrismLayout(
    centres=config.tile_centres(),
    half_sizes=np.tile(
      [config.tile_length / 2, config.tile_width / 2], (config.num_tiles, 1)
    ),
    heights=np.zeros(config.num_tiles),
  )


class RandomPrisms(floors.RatArena):
  """The paper's random terrain: a grid of tiles of random height.

  A new terrain is drawn at the start of every episode from the
  environment's random state, so seeding `env.random_state` before
  `env.reset()` fixes the terrain. `apply_seed(physics, seed)` and
  `set_terrain(physics, layout)` set a terrain explicitly (for example the
  same one for the + and - rollouts of an ARS direction); call them before
  the rat is placed, or the rat stands on a terrain that changed under it.
  """

  OBSTACLE_HEIGHT_LIMIT_SETTING = 'max_height_limit'

  # dm_control's pattern: each arena's _build takes its own keywords.
  def _build(  # type: ignore[override]
    self,
    name: str = 'random',
    tile_length: float = DEFAULT_TILE_LENGTH,
    tile_width: float = DEFAULT_TILE_WIDTH,
    max_height=DEFAULT_MAX_HEIGHT,
    tiles_along: int = DEFAULT_TILES_ALONG,
    tiles_across: int = DEFAULT_TILES_ACROSS,
    gap: float = DEFAULT_GAP,
    start_distance: float = DEFAULT_START_DISTANCE,
    max_height_limit: float | None = None,
    **floor_kwargs,
  ) -> None:
    """Builds the arena.

    Args:
      name: Name of the arena's MJCF model.
      tile_length: Tile footprint along the path, metres (authors: 0.1).
      tile_width: Tile footprint across the path, metres (authors: 0.1).
      max_height: h_max in metres (authors: 0.01, about the template gait's
        foot lift). A number, or a `composer.variation` distribution sampled
        at every episode (then `max_height_limit` is required).
      tiles_along: Tiles along the path (authors: 45, so 4.5 m: more than
        the 3.5 m a rat capped at 0.35 m/s covers in a 10 s episode).
      tiles_across: Tiles across the path (authors: 10, so 1.0 m: on this
        terrain the template gait drifts up to 0.36 m sideways in 10 s).
      gap: Floor between neighbouring tiles, metres (authors: 0).
      start_distance: x of the first row's near edge (see `PrismConfig`).
      max_height_limit: The tallest h_max a `max_height` distribution may
        give; the boxes are built this tall. Defaults to `max_height` when
        that is a number. A sampled h_max above it raises ValueError.
      **floor_kwargs: Settings of `RatArena` (floor size, solver).
    """
    super()._build(name=name, **floor_kwargs)
    if isinstance(max_height, variation_base.Variation):
      if max_height_limit is None:
        raise ValueError(
          'max_height_limit must be given when max_height is '
          'a variation: the boxes are built that tall.'
        )
      limit = validation.non_negative(max_height_limit, 'max_height_limit')
      nominal = limit
    else:
      nominal = validation.non_negative(max_height, 'max_height')
      limit = (
        nominal
        if max_height_limit is None
        else validation.non_negative(max_height_limit, 'max_height_limit')
      )
      if nominal > limit:
        raise ValueError(
          f'max_height ({nominal}) must not exceed max_height_limit ({limit}).'
        )
    self._max_height = max_height
    self._height_limit = limit
    self._obstacle_height_limit = limit
    # Validates every size (ValueError naming the field).
    self._config = PrismConfig(
      tile_length=tile_length,
      tile_width=tile_width,
      max_height=nominal,
      tiles_along=tiles_along,
      tiles_across=tiles_across,
      gap=gap,
      start_distance=start_distance,
    )
    far_x = self._config.start_distance + self._config.extent_along
    if far_x > self.length_ahead:
      raise ValueError(
        f'The tiles reach x = {far_x:g} m, past the floor '
        f'(length_ahead = {self.length_ahead:g} m).'
      )
    if self._config.extent_across / 2 > self._half_width:
      raise ValueError(
        f'The tiles are {self._config.extent_across:g} m across, wider than '
        f'the floor (half_width = {self._half_width:g} m).'
      )

    self._box_height = max(limit, _MIN_BOX_HEIGHT)
    half_length = self._config.tile_length / 2
    half_width = self._config.tile_width / 2
    self._tiles = []
    for i, (x, y) in enumerate(self._config.tile_centres()):
      # Built with the top at the limit: see the module docstring.
      self._tiles.append(
        self._mjcf_root.worldbody.add(
          'geom',
          name=f'tile_{i}',
          type='box',
          size=(half_length, half_width, self._box_height / 2),
          pos=(x, y, limit - self._box_height / 2),
          material=self._obstacle_material,
          rgba=_HIGH_RGBA,
          friction=(1.0, 0.02, 0.01),
        )
      )
    self._layout = PrismLayout(
      centres=self._config.tile_centres(),
      half_sizes=np.tile(
        [half_length, half_width], (self._config.num_tiles, 1)
      ),
      heights=np.full(self._config.num_tiles, limit),
    )

  @property
  def ground_geoms(self) -> Sequence[mjcf.Element]:
    return (self._ground_geom,) + tuple(self._tiles)

  @property
  def tile_geoms(self) -> Sequence[mjcf.Element]:
    """The box geoms, in the order of the layout's tiles."""
    return tuple(self._tiles)

  @property
  def config(self) -> PrismConfig:
    """The grid, with h_max at its nominal value (the limit for a variation)."""
    return self._config

  @property
  def layout(self) -> PrismLayout:
    """The terrain of the current episode (all tiles at the limit before the
    first episode, as compiled)."""
    return self._layout

  @property
  def max_ground_height(self) -> float:
    return self._height_limit

  def ground_height(self, x: float, y: float) -> float:
    return self._layout.height_at(x, y)

  def episode_ground(self) -> Callable[[float, float], float]:
    # The layout is frozen and replaced, never changed, at a new episode.
    return self._layout.height_at

  def draw_layout(self, random_state) -> PrismLayout:
    """A terrain drawn from `random_state`: h_max (when it varies), then the
    tile heights. Pure apart from advancing `random_state`. A set
    `obstacle_height` is h_max, and nothing is drawn for it."""
    random_state = _as_random_state(random_state)
    config = self._config
    if self._obstacle_height is not None:
      config = dataclasses.replace(config, max_height=self._obstacle_height)
    elif isinstance(self._max_height, variation_base.Variation):
      h_max = float(
        variation.evaluate(self._max_height, random_state=random_state)
      )
      if not (np.isfinite(h_max) and 0 <= h_max <= self._height_limit):
        raise ValueError(
          f'max_height drew {h_max!r}, outside '
          f'[0, max_height_limit = {self._height_limit}].'
        )
      config = dataclasses.replace(config, max_height=h_max)
    return prism_layout(random_state, config)

  def set_terrain(self, physics, layout: PrismLayout) -> None:
    """Moves the boxes of the compiled model to `layout` (no recompile).

    The layout must have this arena's tiles (same centres and sizes) and
    heights within [0, max_height_limit]. Also used by `ground_height`.
    """
    if (
      layout.num_tiles != self._config.num_tiles
      or not np.allclose(layout.centres, self._layout.centres, atol=1e-9)
      or not np.allclose(layout.half_sizes, self._layout.half_sizes, atol=1e-9)
    ):
      raise ValueError(
        "The layout does not match this arena's tiles: make it "
        'with prism_layout(seed, arena.config) or '
        'arena.draw_layout(seed).'
      )
    if np.any(layout.heights > self._height_limit + 1e-12):
      raise ValueError(
        f'Tile heights reach {layout.heights.max():g} m, above '
        f'max_height_limit = {self._height_limit:g} m.'
      )
    binding = physics.bind(self._tiles)
    pos = binding.pos
    pos[:, 2] = layout.heights - self._box_height / 2
    binding.pos = pos
    fraction = (
      layout.heights / self._height_limit
      if self._height_limit > 0
      else np.zeros_like(layout.heights)
    )
    binding.rgba = _LOW_RGBA + fraction[:, None] * (_HIGH_RGBA - _LOW_RGBA)
    self._layout = layout
    floors.update_static_poses(physics)

  def apply_seed(self, physics, seed: int) -> PrismLayout:
    """Sets the terrain that `seed` gives (same seed, same terrain)."""
    layout = self.draw_layout(np.random.RandomState(seed))
    self.set_terrain(physics, layout)
    return layout

  def regenerate_terrain(self, physics, random_state) -> None:
    """Draws this episode's terrain from the environment's random state.

    The locomotion task calls this before it places the rat, so the rat
    settles on the terrain it will walk on. Use `apply_seed` or
    `set_terrain` to choose a terrain explicitly.
    """
    self.set_terrain(physics, self.draw_layout(random_state))
