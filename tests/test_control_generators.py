"""Parameter maps (Table I / II, both conventions), curves, Rahme's map."""

import itertools

import numpy as np
import pytest

from rat_suite.control import bezier
from rat_suite.control import generators

K = 0.03
_TABLE_II = generators.TABLE_II_RANGES_IN_K


def _corner_and_random_actions(size=12, count=300):
  rng = np.random.default_rng(0)
  corners = rng.choice([-1.0, 1.0], size=(count, size))
  return np.concatenate(
    [
      corners,
      rng.uniform(-1, 1, (count, size)),
      np.zeros((1, size)),
      np.ones((1, size)),
      -np.ones((1, size)),
    ]
  )


def test_table_ii_convention_stays_in_table_ii():
  mapping = generators.parameter_map('table_ii', K)
  for action in _corner_and_random_actions():
    parameters = generators.action_to_parameters(action, mapping)
    assert np.all(parameters >= K * _TABLE_II[:, 0] - 1e-15)
    assert np.all(parameters <= K * _TABLE_II[:, 1] + 1e-15)
  # And reaches both ends of every range: Table II's columns times k = 3 cm.
  np.testing.assert_allclose(
    generators.action_to_parameters(-np.ones(12), mapping),
    [-0.03, -0.042, -0.045, -0.015, 0, 0, 0, 0, 0, 0, 0, -0.006],
    atol=1e-15,
  )
  np.testing.assert_allclose(
    generators.action_to_parameters(np.ones(12), mapping),
    [0, 0, 0, 0.015, 0.045, 0.042, 0.03, 0.009, 0.009, 0.012, 0.03, 0],
    atol=1e-15,
  )
  # a = 0 is the middle of every range, e.g. p0 in [-k, 0] -> -0.5 k.
  np.testing.assert_allclose(
    generators.action_to_parameters(np.zeros(12), mapping),
    [
      -0.015,
      -0.021,
      -0.0225,
      0,
      0.0225,
      0.021,
      0.015,
      0.0045,
      0.0045,
      0.006,
      0.015,
      -0.003,
    ],
    atol=1e-15,
  )


def test_authors_convention_hand_worked():
  mapping = generators.parameter_map('authors', K)
  # At a = 0.5, with k = 0.03 m: p0 = k (a - 1) = -0.015,
  # p1 = 1.4 k (a - 1) = -0.021, p2 = 1.5 k (a - 1) = -0.0225,
  # p3 = 0.5 k a = 0.0075, p4 = 1.5 k (a + 1) = 0.0675,
  # p5 = 1.4 k (a + 1) = 0.063, p6 = k (a + 1) = 0.045,
  # p7 = p8 = 0.3 k (a + 1) = 0.0135, p9 = 0.4 k (a + 1) = 0.018,
  # p10 = k (a + 1) = 0.045, p11 = 0.2 k (a - 1) = -0.003.
  np.testing.assert_allclose(
    generators.action_to_parameters(np.full(12, 0.5), mapping),
    [
      -0.015,
      -0.021,
      -0.0225,
      0.0075,
      0.0675,
      0.063,
      0.045,
      0.0135,
      0.0135,
      0.018,
      0.045,
      -0.003,
    ],
  )
  # a = -1 collapses p0, p1, p2 to 2 x Table II's low end and p4..p10 to 0:
  # p0 = -2k = -0.06, p3 = -0.5k = -0.015, p11 = -0.4k = -0.012.
  np.testing.assert_allclose(
    generators.action_to_parameters(-np.ones(12), mapping),
    [-0.06, -0.084, -0.09, -0.015, 0, 0, 0, 0, 0, 0, 0, -0.012],
    atol=1e-15,
  )


def test_authors_clipped_action_bounds_hand_worked():
  # The authors' p = k (t + s a) lies in Table II's [lo, hi] for
  # a in [(lo - t) / s, (hi - t) / s], cut to [-1, 1].
  #   p0: t = -1, s = 1, [-1, 0] -> [0, 1] (p1, p2 alike: t = lo);
  #   p3: t = 0, s = 0.5, [-0.5, 0.5] -> [-1, 1];
  #   p4: t = 1.5, s = 1.5, [0, 1.5] -> [-1, 0] (p5..p10 alike: t = hi);
  #   p11: t = -0.2, s = 0.2, [-0.2, 0] -> [0, 1].
  bounds = generators.action_bounds('authors_clipped')
  expected = np.array(
    [[0.0, 1.0]] * 3 + [[-1.0, 1.0]] + [[-1.0, 0.0]] * 7 + [[0.0, 1.0]]
  )
  np.testing.assert_allclose(bounds, expected, atol=1e-12)
  np.testing.assert_array_equal(
    generators.action_bounds('authors'), np.tile([-1.0, 1.0], (12, 1))
  )
  # So the clipped convention's ranges are Table II's, in metres.
  np.testing.assert_allclose(
    generators.parameter_ranges('authors_clipped', K)[[0, 3, 4, 11]],
    [[-0.03, 0.0], [-0.015, 0.015], [0.0, 0.045], [-0.006, 0.0]],
    atol=1e-15,
  )


def test_authors_ranges_are_twice_table_ii_except_a3():
  ranges = generators.parameter_ranges('authors', K) / K
  doubled = 2.0 * _TABLE_II
  doubled[3] = _TABLE_II[3]
  np.testing.assert_allclose(ranges, doubled, atol=1e-12)
  mapping = generators.parameter_map('authors', K)
  for action in _corner_and_random_actions():
    parameters = generators.action_to_parameters(action, mapping) / K
    assert np.all(parameters >= doubled[:, 0] - 1e-12)
    assert np.all(parameters <= doubled[:, 1] + 1e-12)


def test_authors_zero_action_is_the_template():
  mapping = generators.parameter_map('authors', K)
  parameters = generators.action_to_parameters(np.zeros(12), mapping)
  points = generators.paper_control_points(parameters)
  hyun = generators.hyun_control_points(K, K / 3)
  # Hyun's x coordinates exactly, at half stride k.
  np.testing.assert_allclose(points[:, 0], hyun[:, 0], atol=1e-15)
  # Heights: Hyun's 0.9h = 0.3k at P0..P6 and P10, P11 ...
  same = [0, 1, 2, 3, 4, 5, 6, 10, 11]
  np.testing.assert_allclose(points[same, 1], hyun[same, 1], atol=1e-15)
  # ... but 0.4k where Hyun has 1.1h = 0.367k (P7..P9): the paper's template
  # is Hyun-like, not Hyun's to the letter.
  np.testing.assert_allclose(points[7:10, 1], 0.4 * K)
  assert parameters[10] == pytest.approx(K)
  assert parameters[11] == pytest.approx(-0.2 * K)


def test_table_i_layout():
  parameters = np.arange(1.0, 13.0)  # p_i = i + 1, easy to spot.
  points = generators.paper_control_points(parameters)
  expected = [
    (1, 0),
    (2, 0),
    (3, 8),
    (3, 8),
    (3, 8),
    (4, 9),
    (4, 9),
    (4, 10),
    (5, 10),
    (5, 10),
    (6, 0),
    (7, 0),
  ]
  np.testing.assert_array_equal(points, expected)


def test_hyun_control_points():
  points = generators.hyun_control_points(2.0, 10.0)
  np.testing.assert_allclose(
    points[:, 0], [-2, -2.8, -3, -3, -3, 0, 0, 0, 3, 3, 2.8, 2]
  )
  np.testing.assert_allclose(
    points[:, 1], [0, 0, 9, 9, 9, 9, 9, 11, 11, 11, 0, 0]
  )


@pytest.mark.parametrize('convention', generators.CONVENTIONS)
def test_swing_ends_on_the_ground_with_zero_vertical_velocity(convention):
  mapping = generators.parameter_map(convention, K)
  for action in _corner_and_random_actions(count=20):
    points = generators.paper_control_points(
      generators.action_to_parameters(action, mapping)
    )
    start, end = bezier.bezier_curve(points, [0.0, 1.0])
    np.testing.assert_allclose(start, points[0])
    np.testing.assert_allclose(end, points[-1])
    assert start[1] == 0.0 and end[1] == 0.0
    velocity = bezier.bezier_derivative(points, [0.0, 1.0])
    np.testing.assert_allclose(velocity[:, 1], 0.0, atol=1e-15)
    # Also by finite difference.
    h = 1e-7
    near = bezier.bezier_curve(points, [h, 1.0 - h])
    assert abs(near[0, 1] - start[1]) / h < 1e-5
    assert abs(near[1, 1] - end[1]) / h < 1e-5


def _jumps(curve):
  """Gaps at lift-off (stance end -> swing start) and touch-down."""
  lift_off = generators.foot_offsets([np.nextafter(1.0, 0.0), 1.0], curve)
  touch_down = generators.foot_offsets([np.nextafter(2.0, 0.0), 0.0], curve)
  return (
    np.linalg.norm(lift_off[1] - lift_off[0]),
    np.linalg.norm(touch_down[1] - touch_down[0]),
  )


def test_continuity_none_jumps_and_tie_swing_ends_does_not():
  mapping = generators.parameter_map('authors', K)
  action = np.array([1, 0, 0, 0, 0, 0, -1, 0, 0, 0, 1, 0], dtype=float)
  parameters = generators.action_to_parameters(action, mapping)
  # p0 = 0, p6 = 0, p10 = 2k: the foot jumps by 2k at both ends.
  jumps = _jumps(generators.paper_curve(parameters, 'none'))
  np.testing.assert_allclose(jumps, 2 * K, rtol=1e-6)
  for action in _corner_and_random_actions(count=50):
    parameters = generators.action_to_parameters(action, mapping)
    jumps = _jumps(generators.paper_curve(parameters, 'tie_swing_ends'))
    np.testing.assert_allclose(jumps, 0.0, atol=1e-12)


def test_template_is_continuous_without_tying():
  curve = generators.paper_curve(generators.template_parameters(K))
  np.testing.assert_allclose(_jumps(curve), 0.0, atol=1e-12)


def test_foot_offsets_follow_stance_and_swing():
  curve = generators.paper_curve(generators.template_parameters(K))
  phases = np.array([0.0, 0.5, 1.0, 1.5])
  offsets = generators.foot_offsets(phases, curve)
  np.testing.assert_allclose(offsets[0], [K, 0.0], atol=1e-15)
  np.testing.assert_allclose(offsets[1], [0.0, -0.2 * K], atol=1e-15)
  np.testing.assert_allclose(offsets[2], [-K, 0.0], atol=1e-15)
  # S = 1.5 is the swing curve at s = 0.5, where the Bernstein weights are
  # (1 11 55 165 330 462 462 330 165 55 11 1) / 2048. The template's
  # x / k = (-1 -1.4 -1.5 -1.5 -1.5 0 0 0 1.5 1.5 1.4 1):
  #   -1 - 15.4 - 1.5 (55 + 165 + 330) + 1.5 (165 + 55) + 15.4 + 1 = -495;
  # y / k = 0.3 at P2..P6 and 0.4 at P7..P9:
  #   0.3 (55 + 165 + 330 + 462 + 462) + 0.4 (330 + 165 + 55) = 662.2.
  # So x = -495 / 2048 k = -0.00725098, y = 662.2 / 2048 k = 0.00970020.
  np.testing.assert_allclose(
    offsets[3], [-495 / 2048 * K, 662.2 / 2048 * K], rtol=1e-12
  )
  # S = 1.25 and 1.75 are s = 0.25 and 0.75: the foot has not yet passed
  # x = 0 at a quarter of the swing and is past it at three quarters.
  quarter, three_quarters = generators.foot_offsets([1.25, 1.75], curve)
  assert quarter[0] < 0 < three_quarters[0]
  assert quarter[1] > 0 and three_quarters[1] > 0


def test_template_swing_apex_is_about_one_centimetre():
  apex = generators.swing_apex_height(
    generators.paper_control_points(generators.template_parameters(K))
  )
  assert apex == pytest.approx(0.0103, abs=1e-4)


def test_the_rahme_clearance_constant_is_the_derived_one():
  assert generators.RAHME_BASE_CLEARANCE_IN_K == pytest.approx(
    generators.rahme_base_clearance_in_k(), rel=0, abs=1e-15
  )


def test_rahme_zero_action_is_hyun_with_the_template_apex():
  h0 = generators.rahme_base_clearance_in_k() * K
  curve = generators.rahme_curve(np.zeros(10), K, h0, -0.2 * K)
  np.testing.assert_allclose(
    curve.swing_points, generators.hyun_control_points(K, h0)
  )
  template_apex = generators.swing_apex_height(
    generators.paper_control_points(generators.template_parameters(K))
  )
  assert generators.swing_apex_height(curve.swing_points) == pytest.approx(
    template_apex, rel=1e-6
  )
  # Bounds by hand: the swing's y is a non-negative combination of the
  # control points' heights. At h = k / 3 Hyun's (0.9 h, 1.1 h) are
  # (0.3 k, 0.367 k), none above the template's (0.3 k, 0.4 k); at
  # h = 0.4 k / 1.1 = 0.364 k they are (0.327 k, 0.4 k), none below. So the
  # apex-matching h0 lies between k / 3 and 0.364 k.
  assert 1 / 3 < h0 / K < 0.4 / 1.1
  assert curve.half_stride == K and curve.stance_depth == -0.2 * K


def test_rahme_map_hand_worked():
  action = np.array([0.5, -0.5, 1, -1, 0, 0, 0.5, 0.5, -1, 1])
  curve = generators.rahme_curve(action, K, 0.01, -0.006)
  # L = k (1 + 0.5) = 0.045, h = 0.01 (1 - 0.5) = 0.005: Hyun's x / L =
  # (-1 -1.4 -1.5 -1.5 -1.5 0 0 0 1.5 1.5 1.4 1), y / h = 0.9 at P2..P6 and
  # 1.1 at P7..P9.
  assert curve.half_stride == pytest.approx(0.045)
  assert curve.stance_depth == -0.006
  np.testing.assert_allclose(
    curve.swing_points[:, 0],
    [-0.045, -0.063, -0.0675, -0.0675, -0.0675, 0, 0, 0]
    + [0.0675, 0.0675, 0.063, 0.045],
    atol=1e-15,
  )
  np.testing.assert_allclose(
    curve.swing_points[:, 1],
    [0, 0, 0.0045, 0.0045, 0.0045, 0.0045, 0.0045]
    + [0.0055, 0.0055, 0.0055, 0, 0],
    atol=1e-15,
  )
  np.testing.assert_allclose(
    generators.rahme_residuals(action, 0.01),
    [[0.01, -0.01], [0, 0], [0.005, 0.005], [-0.01, 0.01]],
  )


def test_parameters_to_action_inverts():
  for convention in generators.CONVENTIONS:
    mapping = generators.parameter_map(convention, K)
    action = np.random.default_rng(3).uniform(-1, 1, 12)
    np.testing.assert_allclose(
      generators.parameters_to_action(
        generators.action_to_parameters(action, mapping), mapping
      ),
      action,
    )


@pytest.mark.parametrize(
  'call, message',
  [
    (
      lambda: generators.parameter_map('paper', K),
      "Unknown convention 'paper'; allowed: authors, table_ii, "
      'authors_clipped.',
    ),
    (lambda: generators.action_bounds('paper'), "Unknown convention 'paper'"),
    (
      lambda: generators.parameter_map('authors', 0.0),
      'k must be a positive finite length in metres, got 0.0.',
    ),
    (
      lambda: generators.parameter_map('authors', 'three'),
      "k must be a positive finite length in metres, got 'three'.",
    ),
    (
      lambda: generators.paper_control_points(np.zeros(12), 'smooth'),
      "Unknown continuity 'smooth'; allowed: none, tie_swing_ends, "
      'at_lift_off.',
    ),
    (lambda: generators.parameter_map('authors', -0.03), 'k must be'),
    (lambda: generators.parameter_map('authors', float('nan')), 'k must be'),
    (lambda: generators.parameter_map('authors', True), 'k must be'),
    (
      lambda: generators.paper_control_points(np.zeros(12), 'smooth'),
      'continuity',
    ),
    (lambda: generators.paper_control_points(np.zeros(10)), '12 gait'),
  ],
)
def test_bad_arguments_raise(call, message):
  with pytest.raises(ValueError, match=message):
    call()


def test_every_corner_of_table_ii_gives_finite_curves():
  mapping = generators.parameter_map('table_ii', K)
  phases = np.linspace(0, 2, 41)[:-1]
  for signs in itertools.islice(
    itertools.product([-1.0, 1.0], repeat=12), 0, 4096, 97
  ):
    curve = generators.paper_curve(
      generators.action_to_parameters(np.array(signs), mapping)
    )
    assert np.all(np.isfinite(generators.foot_offsets(phases, curve)))


def test_the_default_convention_is_the_authors():
  authors = generators.parameter_map('authors', generators.DEFAULT_K)
  default = generators.parameter_map()
  np.testing.assert_array_equal(default.offset, authors.offset)
  np.testing.assert_array_equal(default.slope, authors.slope)
  np.testing.assert_array_equal(
    generators.action_bounds(), np.tile([-1.0, 1.0], (12, 1))
  )
  np.testing.assert_array_equal(
    generators.parameter_ranges(),
    generators.parameter_ranges('authors', generators.DEFAULT_K),
  )


def test_parameter_ranges_scale_with_k():
  # Every range is in units of k: doubling k doubles it. p0's authors' range
  # is k (a - 1) over [-1, 1]: [-2k, 0].
  np.testing.assert_allclose(
    generators.parameter_ranges('authors', 0.06),
    2.0 * generators.parameter_ranges('authors', 0.03),
  )
  np.testing.assert_allclose(
    generators.parameter_ranges('authors', 0.06)[0], [-0.12, 0.0]
  )


def test_swing_apex_is_found_at_mid_swing():
  # y(s) = 4 s (1 - s) (control heights 0, 2, 0) peaks at 1 at s = 0.5,
  # one of the 2001 samples.
  points = [[0.0, 0.0], [0.5, 2.0], [1.0, 0.0]]
  assert generators.swing_apex_height(points) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
  'convention, apex_in_template_apexes, depth_in_k',
  [
    # 'authors': every y range is twice the template's value, so the
    # highest curve is the template's doubled; a11 reaches -0.4k.
    ('authors', 2.0, -0.4),
    # Table II's tops are the template's heights; a11 reaches -0.2k.
    ('table_ii', 1.0, -0.2),
    ('authors_clipped', 1.0, -0.2),
  ],
)
def test_foot_reach_by_hand(convention, apex_in_template_apexes, depth_in_k):
  k = 0.03
  template_apex = generators.swing_apex_height(
    generators.paper_control_points(generators.template_parameters(k))
  )
  assert template_apex == pytest.approx(0.343 * k, abs=1e-3 * k)
  apex, depth = generators.foot_reach(convention, k)
  assert apex == pytest.approx(apex_in_template_apexes * template_apex)
  assert depth == pytest.approx(depth_in_k * k)
  # No action in range lifts a swing point higher (random actions).
  rng = np.random.default_rng(0)
  mapping = generators.parameter_map(convention, k)
  low, high = generators.action_bounds(convention).T
  for action in rng.uniform(low, high, size=(200, 12)):
    parameters = generators.action_to_parameters(action, mapping)
    points = generators.paper_control_points(parameters)
    assert generators.swing_apex_height(points) <= apex + 1e-12
    assert parameters[11] >= depth - 1e-12


def test_foot_reach_scales_with_k_and_refuses_a_bad_one():
  small, large = (
    generators.foot_reach('authors', 0.02),
    generators.foot_reach('authors', 0.04),
  )
  assert large[0] == pytest.approx(2 * small[0])
  assert large[1] == pytest.approx(2 * small[1])
  with pytest.raises(ValueError, match='k must be a positive'):
    generators.foot_reach('authors', -1.0)
  with pytest.raises(ValueError, match='Unknown convention'):
    generators.foot_reach('paper', 0.03)


def test_stance_depth_scale_multiplies_a11_alone_and_is_exact_at_one():
  k = 0.03
  plain = generators.parameter_map('authors', k)
  same = generators.parameter_map('authors', k, stance_depth_scale=1.0)
  np.testing.assert_array_equal(same.offset, plain.offset)
  np.testing.assert_array_equal(same.slope, plain.slope)
  deeper = generators.parameter_map('authors', k, stance_depth_scale=2.0)
  # p11 = 0.2 k (a - 1) becomes 0.4 k (a - 1): offset -0.4k, slope 0.4k.
  assert deeper.offset[11] == pytest.approx(-0.4 * k)
  assert deeper.slope[11] == pytest.approx(0.4 * k)
  np.testing.assert_array_equal(deeper.offset[:11], plain.offset[:11])
  np.testing.assert_array_equal(deeper.slope[:11], plain.slope[:11])
  # The deepest stance doubles (-0.4k -> -0.8k), the apex is untouched.
  apex, depth = generators.foot_reach('authors', k, stance_depth_scale=2.0)
  assert apex == generators.foot_reach('authors', k)[0]
  assert depth == pytest.approx(-0.8 * k)
  # Table II's a11 range [-0.2k, 0] becomes [-0.1k, 0] at a half.
  ranges = generators.parameter_ranges('table_ii', k, stance_depth_scale=0.5)
  np.testing.assert_allclose(ranges[11], [-0.1 * k, 0.0], atol=1e-15)


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan'), True, 'deep'])
def test_stance_depth_scale_refuses_a_bad_one(bad):
  with pytest.raises(ValueError, match='stance_depth_scale must be a positive'):
    generators.parameter_map('authors', 0.03, stance_depth_scale=bad)
