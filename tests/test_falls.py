"""Falls that are falls: the rule on hand-worked cases, the terrain probe."""

import math

from dm_control import mjcf
import numpy as np
import pytest

import rat_suite
from rat_suite import evaluation
from rat_suite.common import seeding
from rat_suite.experiments import measure
from rat_suite.tasks import falls
from rat_suite.walkers import rat

_DT = 0.002
_RULE = falls.FallRule(max_tilt_deg=60.0, min_height_m=0.03, stuck_time_s=1.0)


def _fall_step(
  rule: falls.FallRule,
  torso_up_z: np.ndarray,
  height_above_ground: np.ndarray,
  low_steps: np.ndarray,
  control_timestep: float,
  body_touches: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
  """Whether each rat has fallen after this step, and its new low count:
  the rule on rows of rats, as the step rule's kernels apply it.

  `fall_update` row by row: row i depends only on row i, whatever the batch
  size. Call once per control step, after the physics has stepped, with the
  counts this returned at the previous step (zeros at an episode's start).

  Args:
    rule: The rule.
    torso_up_z: (B,) world z component of each torso's up axis (1 upright,
      0 on its side, -1 on its back).
    height_above_ground: (B,) height of each torso origin above the terrain
      below it, in metres (see `height_above_terrain`).
    low_steps: (B,) integer count of consecutive steps each torso has been
      low, up to the previous step.
    control_timestep: Seconds per step.
    body_touches: (B,) bool, a trunk or head geom in contact; needed only
      when `rule.body_contact`.

  Returns:
    (fallen, low_steps): (B,) bool and the (B,) counts including this step.
  """
  min_up_z, min_height, stuck = falls.rule_numbers(rule, control_timestep)
  pairs = [
    falls.fall_update(float(z), float(h), int(n), min_up_z, min_height, stuck)
    for z, h, n in zip(
      np.ravel(torso_up_z), np.ravel(height_above_ground), np.ravel(low_steps)
    )
  ]
  fallen = np.array([p[0] for p in pairs], dtype=bool)
  new_low_steps = np.array([p[1] for p in pairs], dtype=np.int64)
  if rule.body_contact:
    if body_touches is None:
      raise ValueError('This rule counts body contacts: give body_touches.')
    fallen = fallen | np.asarray(body_touches, dtype=bool)
  return fallen, new_low_steps


def _up_z(tilt_deg):
  return math.cos(math.radians(tilt_deg))


def _one(rule, up_z, height, low_steps=0, body_touches=None, dt=_DT):
  touches = None if body_touches is None else np.array([body_touches])
  fallen, count = _fall_step(
    rule,
    np.array([up_z]),
    np.array([height]),
    np.array([low_steps]),
    dt,
    touches,
  )
  return bool(fallen[0]), int(count[0])


@pytest.mark.parametrize(
  'tilt_deg, fallen',
  [
    (0.0, False),
    (30.0, False),
    (59.0, False),
    (61.0, True),
    (90.0, True),  # On its side.
    (180.0, True),  # On its back.
  ],
)
def test_tilt(tilt_deg, fallen):
  assert _one(_RULE, _up_z(tilt_deg), height=0.05) == (fallen, 0)


def test_tilt_threshold_is_exclusive():
  rule = falls.FallRule(max_tilt_deg=90.0)
  assert abs(rule.min_up_z) < 1e-15
  assert not _one(rule, rule.min_up_z, 0.05)[0]  # On the limit: upright.
  assert _one(rule, -1e-9, 0.05)[0]
  assert falls.FallRule(max_tilt_deg=45.0).min_up_z == pytest.approx(
    math.sqrt(0.5)
  )


def test_low_for_exactly_the_stuck_time_is_a_fall():
  steps = _RULE.stuck_steps(_DT)
  assert steps == 500  # 1 s at 2 ms, not 501 by rounding.
  fallen, count = _one(_RULE, 1.0, 0.02, low_steps=steps - 2)
  assert (fallen, count) == (False, steps - 1)  # 0.998 s low.
  fallen, count = _one(_RULE, 1.0, 0.02, low_steps=count)
  assert (fallen, count) == (True, steps)  # 1.000 s low.


def test_stuck_counted_over_an_episode():
  """A belly on an obstacle for 0.6 s, up again, then down for good."""
  heights = np.r_[
    np.full(100, 0.05),
    np.full(300, 0.02),  # 0.6 s low.
    np.full(100, 0.05),
    np.full(600, 0.021),
  ]
  low = np.zeros(1, dtype=np.int64)
  fallen_at = None
  for i, height in enumerate(heights):
    fallen, low = _fall_step(_RULE, np.ones(1), np.array([height]), low, _DT)
    if fallen[0] and fallen_at is None:
      fallen_at = i
  # Down for good from step 500: the 500th low step (index 999) is the fall.
  assert fallen_at == 500 + 500 - 1


def test_a_climb_with_the_belly_on_a_log_is_not_a_fall():
  # Upright, chest resting on the log, for a moment: not a fall any more...
  assert _one(_RULE, _up_z(20.0), 0.021, body_touches=True) == (False, 1)
  # ...but it is under the first rule, which is kept for comparison.
  assert _one(falls.CONTACT_RULE, _up_z(20.0), 0.021, body_touches=True) == (
    True,
    0,
  )
  assert _one(falls.CONTACT_RULE, 1.0, 0.05, body_touches=False) == (False, 0)
  with pytest.raises(ValueError, match='body_touches'):
    _one(falls.CONTACT_RULE, 1.0, 0.05)


def test_stuck_time_zero_and_no_height_rule():
  assert _one(falls.FallRule(stuck_time_s=0.0), 1.0, 0.02) == (True, 1)
  assert _one(falls.FallRule(min_height_m=None), 1.0, -1.0) == (False, 0)
  # A coarser control step needs fewer steps for the same time.
  assert _RULE.stuck_steps(0.01) == 100
  assert _RULE.stuck_steps(0.3) == 4  # Rounded up: 1.2 s.


def test_rows_do_not_depend_on_the_batch():
  rng = np.random.default_rng(0)
  size = 64
  up_z = rng.uniform(-1, 1, size)
  height = rng.uniform(0.0, 0.06, size)
  low = rng.integers(0, 600, size)
  touches = rng.random(size) < 0.5
  for rule in (_RULE, falls.CONTACT_RULE):
    fallen, count = _fall_step(rule, up_z, height, low, _DT, touches)
    for i in (0, 17, 63):
      alone = _fall_step(
        rule,
        up_z[i : i + 1],
        height[i : i + 1],
        low[i : i + 1],
        _DT,
        touches[i : i + 1],
      )
      assert (alone[0][0], alone[1][0]) == (fallen[i], count[i])
    expected = (up_z < 0.5) | (count >= 500)
    if rule.body_contact:
      expected |= touches
    np.testing.assert_array_equal(fallen, expected)


def test_bad_rules():
  with pytest.raises(ValueError, match='max_tilt_deg'):
    falls.FallRule(max_tilt_deg=0)
  with pytest.raises(ValueError, match='stuck_time_s'):
    falls.FallRule(stuck_time_s=-1)
  with pytest.raises(ValueError, match='control_timestep'):
    _RULE.stuck_steps(0.0)
  assert set(falls.RULES) == {'tipped_or_stuck', 'body_contact'}


def _rat_over_a_box(box_height):
  """A free rat above a floor with a box (top at `box_height`) under it."""
  arena = mjcf.RootElement()
  arena.worldbody.add('geom', type='plane', size=(1, 1, 0.1))
  arena.worldbody.add(
    'geom',
    type='box',
    pos=(0.3, 0, box_height / 2),
    size=(0.05, 0.05, box_height / 2),
  )
  walker = rat.Rat()
  arena.attach(walker.mjcf_model).add('freejoint')
  physics = mjcf.Physics.from_mjcf_model(arena)
  exclude = np.zeros(physics.model.ngeom, dtype=bool)
  exclude[physics.bind(walker.mjcf_model.find_all('geom')).element_id] = True
  return physics, walker, exclude


@pytest.mark.parametrize('x, ground', [(0.0, 0.0), (0.3, 0.03)])
def test_height_above_terrain_sees_through_the_rat(x, ground):
  physics, walker, exclude = _rat_over_a_box(0.03)
  torso = physics.bind(walker.root_body)
  physics.data.qpos[:3] = (x, 0, ground + 0.049)
  physics.forward()
  height = falls.height_above_terrain(
    physics.model.ptr, physics.data.ptr, torso.xpos, exclude
  )
  # The torso origin lies inside the rear trunk capsule and the spine cover:
  # the probe goes through both to the floor or the box.
  assert height == pytest.approx(0.049, abs=1e-5)
  # Without the rat's geoms excluded it would stop inside the rat.
  assert (
    falls.height_above_terrain(
      physics.model.ptr, physics.data.ptr, torso.xpos, np.zeros_like(exclude)
    )
    < 0.02
  )


def test_height_above_nothing_is_infinite():
  physics, walker, exclude = _rat_over_a_box(0.03)
  physics.data.qpos[:3] = (0, 0, -0.5)  # Below the floor plane.
  physics.forward()
  assert (
    falls.height_above_terrain(
      physics.model.ptr,
      physics.data.ptr,
      physics.bind(walker.root_body).xpos,
      exclude,
    )
    == math.inf
  )


def test_tilt_limit_and_contact_helper():
  assert falls.max_tilt_to_min_up_z(60.0) == pytest.approx(0.5)
  mask = np.array([False, True, False])
  assert falls.contacts_touch_any(np.array([[0, 1]]), mask)
  assert not falls.contacts_touch_any(np.zeros((0, 2), dtype=int), mask)


def test_tilt_limit_bounds_and_messages():
  # (0, 180] is allowed, ends and fractions included: half a degree, and
  # on its back (180 degrees: up_z -1, so nothing short of upside down).
  assert falls.FallRule(max_tilt_deg=0.5).max_tilt_deg == 0.5
  assert falls.FallRule(max_tilt_deg=180.0).min_up_z == -1.0
  assert falls.max_tilt_to_min_up_z(0.5) == pytest.approx(
    math.cos(math.radians(0.5))
  )
  assert falls.max_tilt_to_min_up_z(180.0) == -1.0
  for bad in (0.0, -1.0, 180.5, float('nan')):
    message = rf'max_tilt_deg must lie in \(0, 180\], got {bad!r}\.'
    with pytest.raises(ValueError, match=message):
      falls.FallRule(max_tilt_deg=bad)
    with pytest.raises(ValueError, match=message):
      falls.max_tilt_to_min_up_z(bad)


def test_bad_rule_messages_name_the_rule():
  with pytest.raises(
    ValueError, match=r'min_height_m must be finite or None, got nan\.'
  ):
    falls.FallRule(min_height_m=float('nan'))
  with pytest.raises(ValueError, match=r'stuck_time_s must be >= 0, got -1\.'):
    falls.FallRule(stuck_time_s=-1)
  with pytest.raises(
    ValueError, match=r'control_timestep must be positive, got 0\.0\.'
  ):
    _RULE.stuck_steps(0.0)
  with pytest.raises(
    ValueError,
    match=r'^This rule counts body contacts: give body_touches\.$',
  ):
    _one(falls.CONTACT_RULE, 1.0, 0.05)


def test_exactly_at_the_height_limit_is_not_low():
  # Low means strictly below min_height_m (0.03 m): 0.03 itself is not.
  assert _one(_RULE, 1.0, 0.03, low_steps=499) == (False, 0)
  assert _one(_RULE, 1.0, 0.0299, low_steps=499) == (True, 500)


def test_body_touches_given_as_numbers_still_give_bool_falls():
  fallen, count = _fall_step(
    falls.CONTACT_RULE,
    np.ones(3),
    np.full(3, 0.05),
    np.zeros(3, dtype=np.int64),
    _DT,
    np.array([0, 1, 2]),  # Counts of touching geoms: 0 is no touch.
  )
  assert fallen.dtype == bool and count.dtype == np.int64
  np.testing.assert_array_equal(fallen, [False, True, True])


def _probe_scene(excluded_layers=0, obstacle_in_a_body=False):
  """A floor, a 10 cm box over x, y >= 0 and a stack of thin plates.

  The plates (each 1 mm thick, 1 mm apart, from z = 0.3 up) lie above the
  box; they are the geoms the probe is told to pass through.
  """
  arena = mjcf.RootElement()
  arena.worldbody.add('geom', type='plane', size=(1, 1, 0.1))
  parent = arena.worldbody
  if obstacle_in_a_body:
    parent = arena.worldbody.add('body', pos=(0, 0, 0))
  parent.add('geom', type='box', pos=(0.5, 0.5, 0.05), size=(0.5, 0.5, 0.05))
  for layer in range(excluded_layers):
    arena.worldbody.add(
      'geom',
      type='box',
      pos=(0, 0, 0.3 + 0.002 * layer),
      size=(2, 2, 0.0005),
    )
  physics = mjcf.Physics.from_mjcf_model(arena)
  exclude = np.zeros(physics.model.ngeom, dtype=bool)
  exclude[2:] = True  # The plates; geoms 0 and 1 are the floor and box.
  return physics.model.ptr, physics.data.ptr, exclude


def test_probe_goes_straight_down():
  # 1 cm off the box's -x side, then its -y side, 0.2 m up: straight down is
  # the floor, 0.2 m below. A ray leaning towards the box (+x, then +y)
  # would hit its top, 0.1 m up.
  model, data, exclude = _probe_scene()
  for point in ([-0.01, 0.5, 0.2], [0.5, -0.01, 0.2]):
    assert falls.height_above_terrain(
      model, data, np.array(point), exclude
    ) == pytest.approx(0.2)
  assert falls.height_above_terrain(
    model, data, np.array([0.01, 0.01, 0.2]), exclude
  ) == pytest.approx(0.1)


def test_probe_stops_on_an_obstacle_in_a_body_of_its_own():
  # Obstacles need not be world geoms: the box in body 1 still counts.
  model, data, exclude = _probe_scene(obstacle_in_a_body=True)
  assert falls.height_above_terrain(
    model, data, np.array([0.5, 0.5, 0.2]), exclude
  ) == pytest.approx(0.1)


def test_probe_from_integer_coordinates_through_excluded_geoms():
  # Start 1 m up at (-1, -1), through 3 plates to the floor: 1 m, whether the
  # point is given in floats or in ints.
  model, data, exclude = _probe_scene(excluded_layers=3)
  for point in ([-1, -1, 1], np.array([-1.0, -1.0, 1.0])):
    assert falls.height_above_terrain(
      model, data, point, exclude
    ) == pytest.approx(1.0, abs=1e-5)


def test_probe_gives_up_after_max_hits_excluded_geoms():
  # A ray from inside a plate stops where it leaves it, so each of 8 plates
  # costs 2 hits: the default 16 end below the last plate with nothing
  # found yet; one more reaches the floor 1 m below.
  model, data, exclude = _probe_scene(excluded_layers=8)
  point = np.array([-0.5, -0.5, 1.0])
  assert falls.height_above_terrain(model, data, point, exclude) == math.inf
  assert falls.height_above_terrain(
    model, data, point, exclude, max_hits=17
  ) == pytest.approx(1.0, abs=1e-4)


def test_fell_is_a_fall_at_any_step_in_both_environments():
  # One meaning of "fell" in every result: the episode had a fall at some
  # step, whether or not its last step is one. With the torso's limit just
  # under its standing height and no stuck time, the rat counts as fallen
  # for its first steps while it settles and is up again by the end.
  rule = falls.FallRule(min_height_m=0.049, stuck_time_s=0.0)
  settings = dict(fall_rule=rule, terminate_on_fall=False, episode_steps=100)
  env = rat_suite.load('flat', seed=0, **settings)
  time_step = env.reset()
  fallen = []
  while not time_step.last():
    time_step = env.step(np.zeros(env.action_spec().shape))
    fallen.append(env.task.fallen)
  assert any(fallen) and not fallen[-1]
  assert env.task.fell
  policy = evaluation.fixed_policy('zero', task_kwargs=settings)
  (tested,) = evaluation.evaluate(policy, 'flat', episodes=1)
  traced = measure.trace_episode(policy, 'flat', seeding.test_seed(0, 0))
  assert tested.fell and traced.fell
