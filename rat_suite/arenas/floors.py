"""The flat arena and the base every rat_suite scene is built on.

Shaped like dm_control's `locomotion.arenas.floors.Floor`: a ground plane with
a checker texture, a sky, lights; scenes with obstacles subclass `RatArena`
and add their geoms in `_build` (and move them in `regenerate_terrain` when
the terrain varies, so that no episode needs an MJCF recompile).
"""

from collections.abc import Callable
from collections.abc import Sequence

from dm_control import composer
from dm_control import mjcf
import mujoco
import numpy as np

from rat_suite import validation

# The rat is about 0.25 m long: a 0.1 m checker makes its progress easy to read.
_CHECKER_SQUARE = 0.1
_DISTANCE_MARK_SPACING = 0.5


_SHADOW_CLIP = 14.0
"""The sun's shadow half-extent, in units of the model extent (see
`RatArena.after_compile`)."""


def update_static_poses(physics) -> None:
  """Recomputes every geom's world pose, the sleeping ones included.

  With MuJoCo's sleeping on (the task's default) the world body is at rest
  and its geoms' world poses are never recomputed: geoms moved in the
  compiled model would collide where they were. Call after moving them.
  """
  options = physics.model.opt
  flags = int(options.enableflags)
  options.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
  mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
  options.enableflags = flags


class RatArena(composer.Arena):
  """A long floor for the rat, with the look and solver settings all scenes share.

  The rat starts at `start_position` facing +x; the floor reaches
  `length_behind` metres behind it and `length_ahead` ahead.
  """

  OBSTACLE_HEIGHT_LIMIT_SETTING: str | None = None
  """The build setting that bounds `obstacle_height` (None: the arena takes
  none): a curriculum's top level is built in through it."""

  def _build(
    self,
    name: str = 'flat',
    length_ahead: float = 10.0,
    length_behind: float = 2.0,
    half_width: float = 2.0,
    noslip_iterations: int = 0,
    distance_marks: bool = True,
  ) -> None:
    """Builds the arena.

    Args:
      name: Name of the arena's MJCF model.
      length_ahead: Floor length ahead of the start, in metres. Evaluation
        runs 10 s at up to 0.35 m/s (3.5 m); the default leaves room for more.
      length_behind: Floor length behind the start, in metres.
      half_width: Half the floor's width, in metres.
      noslip_iterations: MuJoCo's noslip solver iterations. The paper's code
        used 5; 0 (the default) is about 13 % faster and the elliptic cone
        with impratio 3 already keeps the feet from creeping.
      distance_marks: Draw a thin line across the path every 0.5 m (visual
        only: no collision, no effect on the physics).
    """
    super()._build(name=name)
    validation.positive(length_ahead, 'length_ahead')
    validation.positive(length_behind, 'length_behind')
    validation.positive(half_width, 'half_width')
    validation.count(noslip_iterations, 'noslip_iterations')
    self._length_ahead = float(length_ahead)
    self._length_behind = float(length_behind)
    self._half_width = float(half_width)

    root = self._mjcf_root
    root.option.timestep = 0.002
    root.option.noslip_iterations = int(noslip_iterations)
    root.option.impratio = 3
    root.option.integrator = 'implicitfast'
    root.visual.headlight.set_attributes(
      ambient=(0.35, 0.35, 0.35),
      diffuse=(0.6, 0.6, 0.6),
      specular=(0.1, 0.1, 0.1),
    )
    root.visual.quality.shadowsize = 4096
    root.visual.map.zfar = 50
    # The free camera of dm_control's viewer frames the model statistic: aim
    # it at the rat's start, not at the middle of a 12 m floor.
    root.statistic.center = (0.4, 0.0, 0.05)
    root.statistic.extent = 0.8

    root.asset.add(
      'texture',
      name='sky',
      type='skybox',
      builtin='gradient',
      rgb1=(0.45, 0.62, 0.82),
      rgb2=(0.9, 0.93, 0.97),
      width=512,
      height=512,
    )
    ground_texture = root.asset.add(
      'texture',
      name='ground',
      type='2d',
      builtin='checker',
      rgb1=(0.78, 0.74, 0.66),
      rgb2=(0.7, 0.66, 0.58),
      width=300,
      height=300,
      mark='edge',
      markrgb=(0.62, 0.58, 0.5),
    )
    ground_material = root.asset.add(
      'material',
      name='ground',
      texture=ground_texture,
      texuniform=True,
      texrepeat=(1 / (2 * _CHECKER_SQUARE), 1 / (2 * _CHECKER_SQUARE)),
      reflectance=0.05,
    )
    self._obstacle_material = root.asset.add(
      'material',
      name='obstacle',
      rgba=(0.58, 0.42, 0.28, 1),
      specular=0.2,
      shininess=0.2,
    )
    self._mark_material = root.asset.add(
      'material', name='distance_mark', rgba=(0.95, 0.95, 0.95, 1)
    )

    root.worldbody.add(
      'light',
      name='sun',
      directional=True,
      # Its axis meets the floor at (1.5, 0, 0), the middle of the course.
      pos=(0, -2, 5),
      dir=(0.3, 0.4, -1),
      castshadow=True,
      diffuse=(0.6, 0.6, 0.6),
    )
    center_x = (self._length_ahead - self._length_behind) / 2
    half_length = (self._length_ahead + self._length_behind) / 2
    self._ground_geom = root.worldbody.add(
      'geom',
      name='ground',
      type='plane',
      material=ground_material,
      pos=(center_x, 0, 0),
      size=(half_length, self._half_width, 0.25),
      friction=(1.0, 0.02, 0.01),
    )
    if distance_marks:
      for i in range(1, int(self._length_ahead / _DISTANCE_MARK_SPACING) + 1):
        root.worldbody.add(
          'geom',
          name=f'mark_{i}',
          type='box',
          contype=0,
          conaffinity=0,
          group=2,
          material=self._mark_material,
          pos=(i * _DISTANCE_MARK_SPACING, 0, 0.0002),
          size=(0.004, 0.3, 0.0002),
        )
    self._top_camera = root.worldbody.add(
      'camera',
      name='overview',
      pos=(1.2, -2.0, 1.3),
      xyaxes=(0.85, 0.53, 0, -0.25, 0.4, 0.88),
    )

  def after_compile(self, physics, random_state) -> None:
    """Sets the sun's shadow extent on the compiled model, before any
    renderer reads it.

    A directional light's shadow map covers a square of half-side
    `vis.map.shadowclip` * extent (0.8 m) about the light's axis. At the
    default 1 it missed the rat (no shadow) and left acne where the map ended;
    14 (11.2 m: the whole floor, -2 to 10 m) draws the rat's shadow and,
    with its coarser texels, a depth offset large enough for no acne on the
    floor. Set here rather than in the MJCF because the walker's MJCF, which
    the twin fingerprint hashes, carries the model's <visual> element; this
    changes only what a camera draws.
    """
    del random_state  # Unused.
    physics.model.vis.map.shadowclip = _SHADOW_CLIP

  @property
  def ground_geoms(self) -> Sequence[mjcf.Element]:
    """Geoms the rat walks on (the plane and, in scenes, the obstacles)."""
    return (self._ground_geom,)

  @property
  def start_position(self) -> np.ndarray:
    """Where the rat's torso starts, (x, y) in metres."""
    return np.zeros(2)

  @property
  def max_ground_height(self) -> float:
    """The highest the ground gets anywhere, in any episode (metres): above
    it plus the fall rule's height no torso can be low (`step_rule`)."""
    return 0.0

  def episode_ground(self) -> Callable[[float, float], float]:
    """The current episode's `ground_height`, still answering for this
    episode after the arena moves on to others (the batched environment
    keeps one per rat: its rats share the arena). A static scene's ground
    never changes."""
    return self.ground_height

  def ground_height(self, x: float, y: float) -> float:
    """Height of the ground surface at (x, y) in the current episode.

    Used to place the rat on the ground at the start. The flat floor is at 0.
    """
    del x, y
    return 0.0

  # Set in `_build` by the scenes that take an obstacle height.
  _obstacle_height: float | None = None
  _obstacle_height_limit: float | None = None

  @property
  def obstacle_height(self) -> float | None:
    """The height of the scene's tallest obstacles in the coming episodes,
    metres; None: the scene as designed. A terrain curriculum's level
    (docs/training.md): on 'logs' the tallest logs' proud height, on
    'random' the prisms' h_max (in place of `max_height`, drawn or not).
    Scenes without obstacles to raise take only None
    (`obstacle_height_limit`)."""
    return self._obstacle_height

  @obstacle_height.setter
  def obstacle_height(self, height: float | None) -> None:
    if height is not None and self._obstacle_height_limit is None:
      raise ValueError(
        f'The {type(self).__name__} arena has no obstacle height to set '
        "(scenes that take one: 'logs', 'random')."
      )
    self._obstacle_height = self._checked_obstacle_height(height)

  @property
  def obstacle_height_limit(self) -> float | None:
    """The tallest `obstacle_height` this arena was built for; None: it
    takes none."""
    return self._obstacle_height_limit

  def _checked_obstacle_height(self, height) -> float | None:
    """`height` as a float in [0, obstacle_height_limit], or None."""
    if height is None:
      return None
    limit = self.obstacle_height_limit
    assert limit is not None  # Only arenas with a limit call this.
    if isinstance(height, bool) or not (
      isinstance(height, (int, float, np.floating))
      and np.isfinite(height)
      and 0 <= height <= limit + 1e-12
    ):
      raise ValueError(
        f'obstacle_height must be None or in [0, {limit:g}] m (the limit '
        f'this {type(self).__name__} arena was built for), got {height!r}.'
      )
    return float(height)

  def regenerate(self, random_state: np.random.RandomState) -> None:
    """Changes the MJCF before an episode; the flat arena never changes."""
    del random_state

  def regenerate_terrain(
    self, physics, random_state: np.random.RandomState
  ) -> None:
    """Changes the compiled terrain for a new episode (no recompile).

    The locomotion task calls this at the start of its `initialize_episode`,
    before it places the rat. It is not composer's `initialize_episode`
    hook, which composer runs for every entity after the task's hook, that
    is after the rat has settled. Static scenes do nothing.
    """
    del physics, random_state

  @property
  def length_ahead(self) -> float:
    return self._length_ahead


class Flat(RatArena):
  """The paper's scene 1: flat ground."""

  # dm_control's pattern: each arena's _build takes its own keywords.
  def _build(self, name: str = 'flat', **kwargs) -> None:  # type: ignore[override]
    super()._build(name=name, **kwargs)
