"""Tests of the terrains: the pure prism layout, the scenes, the random
arena."""

import itertools
import shutil
import struct
import tempfile
import zlib

from absl.testing import absltest
from absl.testing import parameterized
from dm_control.composer.variation import distributions
import mujoco
import numpy as np

import rat_suite
from rat_suite import twin
from rat_suite.arenas import random_prisms
from rat_suite.arenas import scenes
from rat_suite.scripts import render_scenes
from rat_suite.tasks import layout
from rat_suite.tasks import locomotion
from rat_suite.walkers import rat_constants

_SCENES = ('flat', 'planks', 'hills', 'logs', 'random')
_OBSTACLE_SCENES = ('planks', 'hills', 'logs', 'random')


def _tile_tops(env) -> np.ndarray:
  """Heights of the random arena's tile tops, read from the physics."""
  arena = env.task.arena
  binding = env.physics.bind(arena.tile_geoms)
  return binding.pos[:, 2] + binding.size[:, 2]


def _ray_height(physics, x: float, y: float, top: float = 0.5) -> float:
  """Height at which a ray cast straight down from `top` meets a collision
  geom of group 0 (the floor and the obstacles; the distance marks are
  group 2)."""
  geom_id = np.zeros(1, dtype=np.int32)
  groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
  distance = mujoco.mj_ray(
    physics.model.ptr,
    physics.data.ptr,
    np.array([x, y, top]),
    np.array([0.0, 0.0, -1.0]),
    groups,
    1,
    -1,
    geom_id,
  )
  assert distance >= 0, f'The ray at ({x}, {y}) met nothing.'
  return top - distance


class PrismLayoutTest(parameterized.TestCase):
  @parameterized.parameters(
    dict(config=random_prisms.PrismConfig()),
    dict(
      config=random_prisms.PrismConfig(
        tile_length=0.07,
        tile_width=0.12,
        tiles_along=6,
        tiles_across=4,
        gap=0.02,
        start_distance=0.3,
        max_height=0.03,
      )
    ),
  )
  def test_tiles_never_overlap_and_keep_the_gap(self, config):
    layout = random_prisms.prism_layout(0, config)
    lo = layout.centres - layout.half_sizes
    hi = layout.centres + layout.half_sizes
    for i, j in itertools.combinations(range(layout.num_tiles), 2):
      # Separation along each axis (negative: the intervals overlap).
      separation = np.maximum(lo[i] - hi[j], lo[j] - hi[i])
      self.assertGreaterEqual(
        separation.max(), config.gap - 1e-12, msg=f'tiles {i} and {j} overlap'
      )

  def test_count_extent_and_heights(self):
    config = random_prisms.PrismConfig()
    layout = random_prisms.prism_layout(1, config)
    self.assertEqual(layout.num_tiles, 450)
    self.assertEqual(layout.heights.shape, (450,))
    self.assertEqual(layout.centres.shape, (450, 2))
    np.testing.assert_allclose(layout.half_sizes, 0.05)
    lo = (layout.centres - layout.half_sizes).min(axis=0)
    hi = (layout.centres + layout.half_sizes).max(axis=0)
    np.testing.assert_allclose(lo, [0.15, -0.5], atol=1e-12)
    np.testing.assert_allclose(hi, [0.15 + 4.5, 0.5], atol=1e-12)
    self.assertTrue(np.all(layout.heights >= 0))
    self.assertTrue(np.all(layout.heights <= 0.01))
    # U(0, h_max), not a constant: 450 draws spread over the range.
    self.assertLess(layout.heights.min(), 0.001)
    self.assertGreater(layout.heights.max(), 0.009)

  def test_extent_with_gap(self):
    config = random_prisms.PrismConfig(tiles_along=3, tiles_across=2, gap=0.01)
    self.assertAlmostEqual(config.extent_along, 0.32)
    self.assertAlmostEqual(config.extent_across, 0.21)
    layout = random_prisms.prism_layout(0, config)
    hi = (layout.centres + layout.half_sizes).max(axis=0)
    np.testing.assert_allclose(hi, [0.15 + 0.32, 0.105], atol=1e-12)

  def test_same_seed_same_layout_different_seeds_differ(self):
    config = random_prisms.PrismConfig()
    self.assertEqual(
      random_prisms.prism_layout(3, config),
      random_prisms.prism_layout(3, config),
    )
    self.assertEqual(
      random_prisms.prism_layout(3, config),
      random_prisms.prism_layout(np.random.RandomState(3), config),
    )
    self.assertNotEqual(
      random_prisms.prism_layout(3, config),
      random_prisms.prism_layout(4, config),
    )

  def test_zero_max_height_is_flat(self):
    layout = random_prisms.prism_layout(
      0, random_prisms.PrismConfig(max_height=0.0)
    )
    np.testing.assert_array_equal(layout.heights, 0.0)

  def test_height_at(self):
    config = random_prisms.PrismConfig(tiles_along=2, tiles_across=1)
    layout = random_prisms.prism_layout(0, config)
    self.assertEqual(layout.height_at(0.2, 0.0), layout.heights[0])
    self.assertEqual(layout.height_at(0.3, 0.01), layout.heights[1])
    self.assertEqual(layout.height_at(0.1, 0.0), 0.0)  # Before the tiles.
    self.assertEqual(layout.height_at(0.2, 0.06), 0.0)  # Beside them.
    # On the shared edge: the taller tile.
    self.assertEqual(layout.height_at(0.25, 0.0), layout.heights.max())

  @parameterized.parameters(
    ('tile_length', 0.0),
    ('tile_width', -0.1),
    ('max_height', -0.01),
    ('gap', -0.01),
    ('tiles_along', 0),
    ('tiles_across', 2.5),
    ('start_distance', -1.0),
    ('max_height', float('nan')),
  )
  def test_config_validation_names_the_field(self, field, value):
    with self.assertRaisesRegex(ValueError, field):
      random_prisms.PrismConfig(**{field: value})

  def test_layout_is_read_only(self):
    layout = random_prisms.prism_layout(0)
    with self.assertRaises(ValueError):
      layout.heights[0] = 1.0

  def test_bad_seed_type(self):
    with self.assertRaises(TypeError):
      random_prisms.prism_layout('seven')


class ArenaSettingsTest(parameterized.TestCase):
  @parameterized.parameters(
    (random_prisms.RandomPrisms, dict(gap=-0.1), 'gap'),
    (random_prisms.RandomPrisms, dict(max_height=-0.01), 'max_height'),
    (random_prisms.RandomPrisms, dict(tile_width=0), 'tile_width'),
    (
      random_prisms.RandomPrisms,
      dict(max_height=distributions.Uniform(0.0, 0.02)),
      'max_height_limit',
    ),
    (random_prisms.RandomPrisms, dict(tiles_along=200), 'length_ahead'),
    (scenes.Planks, dict(depth=0.0), 'depth'),
    (scenes.Planks, dict(height=-0.01), 'height'),
    (scenes.Planks, dict(spacing=-0.2), 'spacing'),
    (scenes.Planks, dict(width=5.0), 'half_width'),
    (scenes.Hills, dict(slope_deg=50.0), 'slope_deg'),
    (scenes.Hills, dict(crest_spacing=0.5), 'crest_spacing'),
    (scenes.Hills, dict(crest_height=0.0), 'crest_height'),
    (scenes.Logs, dict(radius=-0.1), 'radius'),
    (scenes.Logs, dict(proud_heights=(0.01, 0.2)), 'proud_heights'),
    (scenes.Logs, dict(spacing=0.0), 'spacing'),
  )
  def test_bad_setting_names_the_field(self, arena_class, kwargs, field):
    with self.assertRaisesRegex(ValueError, field):
      arena_class(**kwargs)

  def test_load_passes_arena_kwargs(self):
    with self.assertRaisesRegex(ValueError, 'gap'):
      rat_suite.load('random', arena_kwargs={'gap': -1.0})
    env = rat_suite.load(
      'planks', arena_kwargs={'num_planks': 2, 'height': 0.02}
    )
    self.assertLen(env.task.arena.obstacle_geoms, 2)
    self.assertEqual(env.task.arena.ground_height(0.3, 0.0), 0.02)

  def test_tags(self):
    self.assertCountEqual(
      rat_suite.names_by_tag('paper_scene'), ('flat', 'planks', 'hills', 'logs')
    )
    self.assertCountEqual(
      rat_suite.names_by_tag('obstacles'), ('planks', 'hills', 'logs', 'random')
    )
    self.assertCountEqual(rat_suite.names_by_tag('randomised'), ('random',))


class SceneEnvironmentTest(parameterized.TestCase):
  @parameterized.parameters(*_SCENES)
  def test_compiles_and_steps(self, name):
    env = rat_suite.load(name, episode_steps=20, seed=0)
    time_step = env.reset()
    self.assertTrue(time_step.first())
    action = np.zeros(env.action_spec().shape)
    for _ in range(20):
      time_step = env.step(action)
      self.assertTrue(np.isfinite(time_step.reward))
    self.assertTrue(time_step.last())

  @parameterized.parameters(*_SCENES)
  def test_the_suns_shadow_covers_the_whole_floor(self, name):
    # The sun's shadow map is a square of half-side shadowclip * extent about
    # its axis; outside it nothing casts a shadow (the rat's was lost at the
    # default shadowclip of 1). Worked by hand: the axis from (0, -2, 5) along
    # (0.3, 0.4, -1) meets the floor at (1.5, 0); the half-side is 14 * 0.8 =
    # 11.2 m; the floor spans x in [-2, 10], y in [-0.5, 0.5] at most.
    env = rat_suite.load(name, seed=0)
    env.reset()
    model = env.physics.model
    self.assertEqual(
      model.light('sun').type, mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    position, direction = model.light('sun').pos, model.light('sun').dir
    axis_on_floor = position - position[2] / direction[2] * direction
    half_side = model.vis.map.shadowclip * model.stat.extent
    np.testing.assert_allclose(axis_on_floor[:2], (1.5, 0.0), atol=1e-6)
    self.assertAlmostEqual(half_side, 11.2, places=5)
    floor = env.physics.bind(env.task.arena.ground_geoms[0])
    low = floor.xpos[:2] - floor.size[:2]
    high = floor.xpos[:2] + floor.size[:2]
    self.assertTrue(np.all(axis_on_floor[:2] - half_side <= low))
    self.assertTrue(np.all(axis_on_floor[:2] + half_side >= high))

  def test_the_shadow_setting_leaves_the_twin_unchanged(self):
    # It is set on the compiled model, not in the MJCF the fingerprint hashes.
    env = rat_suite.load('flat', seed=0)
    env.reset()
    description = twin.twin_description(env.task)
    self.assertNotIn('shadowclip', description['walker_mjcf'])

  @parameterized.parameters(*_SCENES)
  def test_rat_starts_standing_on_the_ground(self, name):
    env = rat_suite.load(name, seed=0)
    env.reset()
    arena = env.task.arena
    index = env.task.index
    feet = env.physics.bind(env.task.walker.ground_contact_geoms).element_id
    ground = env.physics.bind(arena.ground_geoms).element_id
    for seed in (0, 1, 2):
      env.random_state.seed(seed)
      env.reset()
      data = env.physics.data
      start_x, start_y = arena.start_position
      torso_z = data.sensordata[index.reading][
        layout.READING['torso_position']
      ][2]
      self.assertAlmostEqual(
        torso_z - arena.ground_height(start_x, start_y),
        locomotion.standing_height(),
        delta=3e-3,
      )
      self.assertTrue(
        np.all(data.sensordata[index.reading][layout.READING['foot_touch']] > 0)
      )
      self.assertGreater(data.ncon, 0)
      self.assertGreater(data.contact.dist[: data.ncon].min(), -2e-3)
      # Every contact is a foot on the ground: the trunk and legs are clear
      # of every obstacle.
      pairs = data.contact.geom[: data.ncon]
      self.assertTrue(np.all(np.isin(pairs, feet).any(axis=1)))
      self.assertTrue(np.all(np.isin(pairs, ground).any(axis=1)))

  @parameterized.parameters(*_OBSTACLE_SCENES)
  def test_ground_height_matches_a_ray_cast(self, name):
    env = rat_suite.load(name, seed=5)
    env.reset()
    arena = env.task.arena
    xs = np.linspace(0.2, 2.0, 73) + 0.0123  # Off the tile edges.
    points = [(x, y) for x in xs for y in (-0.31, -0.0377, 0.1432, 0.63)]
    checked_obstacle = 0
    for x, y in points:
      expected = arena.ground_height(x, y)
      self.assertAlmostEqual(
        _ray_height(env.physics, x, y),
        expected,
        delta=1e-6,
        msg=f'at ({x:.4f}, {y:.4f})',
      )
      checked_obstacle += expected > 1e-4
    self.assertGreater(checked_obstacle, 10)

  def test_scene_heights(self):
    planks = rat_suite.load('planks').task.arena
    np.testing.assert_allclose(planks.plank_near_edges, [0.25, 0.55, 0.85])
    # Boards 1.0 m across: on a board at y = 0.49, off it at y = 0.51.
    self.assertEqual(planks.ground_height(0.3, 0.49), 0.01)
    self.assertEqual(planks.ground_height(0.3, 0.51), 0.0)
    self.assertEqual(planks.ground_height(0.45, 0.0), 0.0)
    hills = rat_suite.load('hills').task.arena
    crests = hills.crest_positions
    self.assertAlmostEqual(crests[1] - crests[0], 0.8)
    self.assertAlmostEqual(hills.ground_height(crests[0], 0.0), 0.07)
    self.assertAlmostEqual(
      hills.ground_height(crests[1] - 0.1, 0.3),
      0.07 - 0.1 * np.tan(np.radians(10)),
    )
    self.assertEqual(hills.ground_height(0.2, 0.0), 0.0)
    logs = rat_suite.load('logs').task.arena
    tops = [logs.ground_height(x, 0.0) for x in logs.log_positions]
    np.testing.assert_allclose(tops, [0.01] * 3 + [0.03] * 4)
    np.testing.assert_allclose(np.diff(logs.log_positions), 0.15)
    # A log's bump meets the floor again at axis + sqrt(r^2 - (r - h)^2):
    # 0.3 + sqrt(0.1^2 - 0.09^2) for a 1 cm log, 0.75 + sqrt(0.1^2 - 0.07^2)
    # for the first 3 cm one.
    ends = logs.bump_ends
    self.assertAlmostEqual(ends[0], 0.3 + np.sqrt(0.0019), places=12)
    self.assertAlmostEqual(ends[3], 0.75 + np.sqrt(0.0051), places=12)
    for end in ends[[0, 3]]:
      self.assertGreater(logs.ground_height(end - 1e-4, 0.0), 0.0)
      self.assertEqual(logs.ground_height(end + 1e-4, 0.0), 0.0)


class RandomTerrainTest(absltest.TestCase):
  def test_two_episodes_differ(self):
    env = rat_suite.load('random', seed=0)
    env.reset()
    first = _tile_tops(env)
    env.reset()
    second = _tile_tops(env)
    self.assertFalse(np.allclose(first, second))
    for tops in (first, second):
      self.assertTrue(np.all(tops >= -1e-12) and np.all(tops <= 0.01 + 1e-12))

  def test_same_seed_same_terrain(self):
    tops = []
    for _ in range(2):
      env = rat_suite.load('random', seed=3)
      env.reset()
      tops.append(_tile_tops(env))
    np.testing.assert_array_equal(tops[0], tops[1])

  def test_terrain_is_drawn_once_before_the_rat_is_placed(self):
    # The first draw from the environment's random state gives the terrain,
    # and composer's second call of the arena's hook (after the rat has
    # settled) does not redraw it.
    env = rat_suite.load('random', seed=3)
    env.reset()
    arena = env.task.arena
    expected = random_prisms.prism_layout(3, arena.config)
    self.assertEqual(arena.layout, expected)
    np.testing.assert_allclose(_tile_tops(env), expected.heights, atol=1e-12)

  def test_seeding_random_state_before_reset_reproduces_the_terrain(self):
    env = rat_suite.load('random', seed=0)
    env.random_state.seed(11)
    env.reset()
    first = _tile_tops(env)
    env.reset()
    self.assertFalse(np.allclose(_tile_tops(env), first))
    env.random_state.seed(11)
    env.reset()
    np.testing.assert_array_equal(_tile_tops(env), first)

  def test_apply_seed_and_set_terrain(self):
    env = rat_suite.load('random', seed=0)
    env.reset()
    arena = env.task.arena
    layout = arena.apply_seed(env.physics, 21)
    self.assertEqual(layout, random_prisms.prism_layout(21, arena.config))
    np.testing.assert_allclose(_tile_tops(env), layout.heights, atol=1e-12)
    x, y = layout.centres[17]
    self.assertEqual(arena.ground_height(x, y), layout.heights[17])
    flat = random_prisms.flat_layout(arena.config)
    arena.set_terrain(env.physics, flat)
    np.testing.assert_allclose(_tile_tops(env), 0.0, atol=1e-12)
    with self.assertRaisesRegex(ValueError, 'tiles'):
      arena.set_terrain(
        env.physics,
        random_prisms.prism_layout(0, random_prisms.PrismConfig(tiles_along=3)),
      )
    with self.assertRaisesRegex(ValueError, 'max_height_limit'):
      arena.set_terrain(
        env.physics,
        random_prisms.prism_layout(
          0, random_prisms.PrismConfig(max_height=0.05)
        ),
      )

  def test_max_height_variation(self):
    env = rat_suite.load(
      'random',
      seed=0,
      arena_kwargs=dict(
        max_height=distributions.Uniform(0.002, 0.02), max_height_limit=0.02
      ),
    )
    maxima = []
    for _ in range(4):
      env.reset()
      tops = _tile_tops(env)
      self.assertTrue(np.all(tops >= -1e-12) and np.all(tops <= 0.02 + 1e-12))
      maxima.append(tops.max())
    self.assertGreater(np.ptp(maxima), 1e-4)  # h_max itself varies.

  def test_feet_stay_on_top_of_the_tiles(self):
    # Every tile at h_max: the tallest the boxes are ever moved to. The rat
    # walks onto them with the template gait; no foot may sink into a tile
    # (a missed collision would let it). The tiles start 1.2 cm ahead of
    # the front feet, so a few hundred steps take them onto the tiles.
    env = rat_suite.load(
      'random',
      seed=0,
      terminate_on_fall=False,
      arena_kwargs={'start_distance': 0.08},
    )
    env.reset()
    arena = env.task.arena
    config = arena.config
    arena.set_terrain(
      env.physics,
      random_prisms.PrismLayout(
        centres=config.tile_centres(),
        half_sizes=arena.layout.half_sizes,
        heights=np.full(config.num_tiles, config.max_height),
      ),
    )
    feet = env.task.walker.end_effectors
    radius = rat_constants.FOOT_RADIUS
    action = np.zeros(env.action_spec().shape)
    on_tiles = 0
    for _ in range(300):
      env.step(action)
      for x, y, z in env.physics.bind(feet).xpos:
        ground = arena.ground_height(x, y)
        self.assertGreater(z - radius - ground, -2e-3)
        on_tiles += ground > 0 and z - radius - ground < 1e-3
    self.assertGreater(on_tiles, 0)


class RenderScenesTest(absltest.TestCase):
  def test_every_task_has_a_view(self):
    self.assertCountEqual(render_scenes.VIEWS, rat_suite.ALL)

  def test_write_png_round_trip(self):
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 7
    folder = tempfile.mkdtemp()
    self.addCleanup(shutil.rmtree, folder)
    path = f'{folder}/tiny.png'
    render_scenes.write_png(path, image)
    with open(path, 'rb') as f:
      data = f.read()
    self.assertTrue(data.startswith(b'\x89PNG\r\n\x1a\n'))
    width, height = struct.unpack('>II', data[16:24])
    self.assertEqual((width, height), (3, 2))
    start = data.index(b'IDAT') + 4
    length = struct.unpack('>I', data[start - 8 : start - 4])[0]
    rows = np.frombuffer(
      zlib.decompress(data[start : start + length]), np.uint8
    ).reshape(2, 1 + 3 * 3)
    np.testing.assert_array_equal(rows[:, 0], 0)
    np.testing.assert_array_equal(rows[:, 1:].reshape(2, 3, 3), image)

  def test_renders_a_small_picture(self):
    folder = tempfile.mkdtemp()
    self.addCleanup(shutil.rmtree, folder)
    try:
      paths = render_scenes.render_all(
        ['planks'], folder, width=64, height=48, seed=0, walk_steps=0
      )
    except Exception as error:  # pylint: disable=broad-except
      if (
        'OpenGL' in str(error)
        or 'EGL' in str(error)
        or 'GL' in type(error).__name__
      ):
        self.skipTest(f'No headless OpenGL here: {error}')
      raise
    self.assertLen(paths, 2)
    for path in paths:
      self.assertGreater(path.stat().st_size, 100)


if __name__ == '__main__':
  absltest.main()
