"""Action interfaces: specs, validation, mappings, factory and config errors."""

import pickle

from dm_env import specs
import ml_collections
import numpy as np
import pytest

from rat_suite.control import bezier
from rat_suite.control import generators
from rat_suite.control import interfaces
from rat_suite.control import kinematics
from rat_suite.walkers import rat_constants as consts

LEGS = consts.LEG_GEOMETRY
"""The rat's legs, for every interface built here."""

K = 0.03
_NEUTRAL = np.asarray(consts.NEUTRAL_FOOT_POSITION)


@pytest.mark.parametrize(
  'name, size',
  [('bezier', 12), ('rahme', 10), ('foot_position', 8), ('joint', 8)],
)
def test_specs(name, size):
  interface = interfaces.make_interface(name, geometry=LEGS)
  spec = interface.action_spec()
  assert isinstance(spec, specs.BoundedArray)
  assert spec.shape == (size,) and interface.action_size == size
  assert spec.dtype == np.float64 and spec.name == 'action'
  np.testing.assert_array_equal(spec.minimum, -1.0)
  np.testing.assert_array_equal(spec.maximum, 1.0)
  assert interface.name == name


@pytest.mark.parametrize('name', interfaces.INTERFACE_NAMES)
def test_every_interface_gives_finite_targets_and_a_clock(name):
  interface = interfaces.make_interface(name, geometry=LEGS)
  rng = np.random.default_rng(0)
  for action in rng.choice([-1.0, 0.0, 1.0], (50, interface.action_size)):
    for time_s in (0.0, 0.123, 0.7):
      targets = interface.joint_targets(action, time_s)
      assert targets.shape == (8,) and np.all(np.isfinite(targets))
      assert interface.foot_targets(action, time_s).shape == (4, 2)
  phases = interface.leg_phases(0.1)
  np.testing.assert_allclose(phases, [0.25, 1.25, 1.25, 0.25])


def test_zero_bezier_action_gives_the_template_foot_path():
  interface = interfaces.make_interface('bezier', geometry=LEGS)
  template = (
    np.array(
      [
        [-1, 0],
        [-1.4, 0],
        [-1.5, 0.3],
        [-1.5, 0.3],
        [-1.5, 0.3],
        [0, 0.3],
        [0, 0.3],
        [0, 0.4],
        [1.5, 0.4],
        [1.5, 0.4],
        [1.4, 0],
        [1, 0],
      ]
    )
    * K
  )
  for time_s in np.arange(0, 400) * 0.002:
    phases = interface.leg_phases(time_s)
    expected = np.empty((4, 2))
    for leg, s in enumerate(phases):
      if s < 1:
        expected[leg] = bezier.stance_curve(s, K, -0.2 * K)
      else:
        expected[leg] = bezier.bezier_curve(template, s - 1)
    np.testing.assert_allclose(
      interface.foot_targets(np.zeros(12), time_s),
      _NEUTRAL + expected,
      atol=1e-12,
    )


def test_template_gait_is_reachable_with_knees_in_range():
  interface = interfaces.make_interface('bezier', geometry=LEGS)
  knee_ranges = np.asarray(consts.KNEE_RANGES)
  for time_s in np.arange(0, 400) * 0.002:
    joints, clamped = interface.joint_targets_and_clamped(np.zeros(12), time_s)
    assert not clamped.any()
    knees = joints[1::2]
    assert np.all(knees >= knee_ranges[:, 0])
    assert np.all(knees <= knee_ranges[:, 1])
    # The hips are not checked against HIP_RANGE: at the back of the swing
    # the template needs -1.525 rad at the fore hips, past -1.4.


def test_foot_position_interface():
  interface = interfaces.make_interface('foot_position', geometry=LEGS)
  action = np.array([1, 0, -1, 0.5, 0, 0, 0.2, -0.5])
  expected = _NEUTRAL + action.reshape(4, 2) * [0.035, 0.02]
  np.testing.assert_allclose(interface.foot_targets(action, 0.3), expected)
  joints = interface.joint_targets(action, 0.3).reshape(4, 2)
  np.testing.assert_allclose(
    kinematics.forward_kinematics(
      joints, consts.THIGH_LENGTH, consts.SHANK_LENGTH
    ),
    expected,
    atol=1e-9,
  )
  # The zero action stands on the neutral points.
  np.testing.assert_allclose(
    kinematics.forward_kinematics(
      interface.joint_targets(np.zeros(8), 0.0).reshape(4, 2),
      consts.THIGH_LENGTH,
      consts.SHANK_LENGTH,
    ),
    _NEUTRAL,
    atol=1e-12,
  )


def test_joint_interface_maps_onto_joint_ranges():
  interface = interfaces.make_interface('joint', geometry=LEGS)
  ranges = np.asarray(consts.JOINT_RANGES)
  np.testing.assert_allclose(
    interface.joint_targets(-np.ones(8), 0.0), ranges[:, 0]
  )
  np.testing.assert_allclose(
    interface.joint_targets(np.ones(8), 0.0), ranges[:, 1]
  )
  np.testing.assert_allclose(
    interface.joint_targets(np.zeros(8), 0.0), ranges.mean(axis=1)
  )
  joints = interface.joint_targets(np.full(8, 0.3), 0.0)
  np.testing.assert_allclose(
    interface.foot_targets(np.full(8, 0.3), 0.0),
    kinematics.forward_kinematics(
      joints.reshape(4, 2), consts.THIGH_LENGTH, consts.SHANK_LENGTH
    ),
  )


def test_rahme_residuals_move_the_feet():
  interface = interfaces.make_interface('rahme', geometry=LEGS)
  action = np.zeros(10)
  action[2:] = [1, 0, 0, -1, 0, 0, 0, 0]
  moved = interface.foot_targets(action, 0.2) - interface.foot_targets(
    np.zeros(10), 0.2
  )
  np.testing.assert_allclose(
    moved, [[0.01, 0], [0, -0.01], [0, 0], [0, 0]], atol=1e-15
  )


# ------------------------------------------------------------ validation --

_SPEC = interfaces.make_action_spec(12)


def test_validate_action_clips_and_converts():
  action = interfaces.validate_action([2.0] + [0.5] * 10 + [-7], _SPEC)
  assert action.dtype == np.float64
  np.testing.assert_array_equal(action, [1.0] + [0.5] * 10 + [-1.0])


def test_validate_action_passes_valid_actions_and_per_element_bounds():
  action = np.linspace(-1, 1, 12)
  np.testing.assert_array_equal(
    interfaces.validate_action(action, _SPEC), action
  )
  spec = specs.BoundedArray(
    (3,), np.float64, [-1.0, 0.0, -2.0], [1.0, 0.5, 2.0], name='action'
  )
  np.testing.assert_array_equal(
    interfaces.validate_action([3.0, 3.0, 3.0], spec), [1.0, 0.5, 2.0]
  )


@pytest.mark.parametrize(
  'action, message',
  [
    (np.zeros(11), 'shape'),
    (np.zeros((12, 1)), 'shape'),
    (np.array([np.nan] + [0.0] * 11), 'non-finite.*\\[0\\]'),
    (np.array([0.0] * 5 + [np.inf] + [0.0] * 6), 'non-finite.*\\[5\\]'),
    ('forward', 'numeric'),
  ],
)
def test_validate_action_errors(action, message):
  with pytest.raises(ValueError, match=message):
    interfaces.validate_action(action, _SPEC)


# --------------------------------------------------------------- factory --


def test_unknown_name_lists_the_valid_ones():
  with pytest.raises(ValueError, match='bezier, rahme, foot_position, joint'):
    interfaces.make_interface('cpg', geometry=LEGS)
  with pytest.raises(ValueError, match='valid names'):
    interfaces.default_config('cpg')


@pytest.mark.parametrize('name', interfaces.INTERFACE_NAMES)
def test_default_config_builds_the_default_interface(name):
  config = interfaces.default_config(name)
  assert config.period_s == 0.8 and config.duty_factor == 0.5
  assert tuple(config.phase_offsets) == (0.0, 1.0, 1.0, 0.0)
  interface = interfaces.make_interface(name, config, geometry=LEGS)
  action = np.linspace(-1, 1, interface.action_size)
  np.testing.assert_array_equal(
    interface.joint_targets(action, 0.3),
    interfaces.make_interface(name, geometry=LEGS).joint_targets(action, 0.3),
  )


def test_stance_depth_scale_deepens_the_template_stance_only():
  template = interfaces.make_interface('bezier', geometry=LEGS)
  deeper = interfaces.make_interface(
    'bezier',
    ml_collections.ConfigDict(dict(stance_depth_scale=2.0)),
    geometry=LEGS,
  )
  action = np.zeros(12)
  # Mid-stance of the fore-left leg (offset 0: S = 0.5 at t = 0.2 s of the
  # 0.8 s period at duty 0.5) presses 2 x 0.2k = 1.2 cm below its neutral
  # point, not 0.6 cm; mid-swing (t = 0.6 s) is the same for both.
  neutral_y = LEGS.neutral_foot_positions[0][1]
  assert template.foot_targets(action, 0.2)[0, 1] == pytest.approx(
    neutral_y - 0.006
  )
  assert deeper.foot_targets(action, 0.2)[0, 1] == pytest.approx(
    neutral_y - 0.012
  )
  np.testing.assert_array_equal(
    deeper.foot_targets(action, 0.6)[0], template.foot_targets(action, 0.6)[0]
  )


def test_config_overrides_are_used():
  config = ml_collections.ConfigDict(
    dict(
      k=0.02, convention='table_ii', continuity='tie_swing_ends', period_s=1.0
    )
  )
  interface = interfaces.make_interface('bezier', config, geometry=LEGS)
  assert interface.convention == 'table_ii'
  assert interface.continuity == 'tie_swing_ends'
  assert interface.clock.period_s == 1.0
  np.testing.assert_allclose(
    interface.parameter_map.offset,
    generators.parameter_map('table_ii', 0.02).offset,
  )


@pytest.mark.parametrize(
  'name, overrides, message',
  [
    ('bezier', dict(k=-0.03), 'config.k must be a positive'),
    ('bezier', dict(k='big'), 'config.k'),
    ('bezier', dict(convention='paper'), 'config.convention.*authors'),
    ('bezier', dict(continuity='smooth'), 'config.continuity.*tie_swing_ends'),
    ('bezier', dict(period_s=0.0), 'period_s'),
    ('bezier', dict(stance_depth_scale=0.0), 'config.stance_depth_scale'),
    ('bezier', dict(duty_factor=1.5), 'duty_factor'),
    ('bezier', dict(phase_offsets=(0.0, 1.0)), 'phase_offsets.*need 4'),
    ('bezier', dict(residual_scale_m=0.01), 'Unknown setting.*residual'),
    ('rahme', dict(residual_scale_m=-0.01), 'config.residual_scale_m'),
    ('rahme', dict(stance_depth_in_k=0.2), 'config.stance_depth_in_k'),
    ('rahme', dict(base_clearance_in_k=0.0), 'config.base_clearance_in_k'),
    (
      'foot_position',
      dict(box_half_extents_m=(0.03,)),
      'config.box_half_extents_m',
    ),
    (
      'foot_position',
      dict(box_half_extents_m=(0.03, -0.01)),
      'config.box_half_extents_m',
    ),
  ],
)
def test_config_errors_name_the_field(name, overrides, message):
  with pytest.raises(ValueError, match=message):
    interfaces.make_interface(
      name, ml_collections.ConfigDict(overrides), geometry=LEGS
    )


@pytest.mark.parametrize('name', interfaces.INTERFACE_NAMES)
def test_interfaces_pickle_for_worker_processes(name):
  interface = interfaces.make_interface(name, geometry=LEGS)
  copy = pickle.loads(pickle.dumps(interface))
  action = np.linspace(-1, 1, interface.action_size)
  np.testing.assert_array_equal(
    copy.joint_targets(action, 0.41), interface.joint_targets(action, 0.41)
  )
  np.testing.assert_array_equal(
    copy.leg_phases(0.41), interface.leg_phases(0.41)
  )


def test_authors_clipped_keeps_the_half_of_each_range_inside_table_ii():
  bounds = generators.action_bounds('authors_clipped')
  # Table II is [Hyun's value, 0] (or [0, Hyun's]); the authors' template
  # is Hyun's value, so only the half of [-1, 1] towards 0 is inside.
  np.testing.assert_array_equal(bounds[[0, 1, 2, 11]], [[0.0, 1.0]] * 4)
  np.testing.assert_array_equal(bounds[4:11], [[-1.0, 0.0]] * 7)
  np.testing.assert_array_equal(bounds[3], [-1.0, 1.0])
  np.testing.assert_allclose(
    generators.parameter_ranges('authors_clipped', 1.0),
    generators.TABLE_II_RANGES_IN_K,
  )
  clipped = interfaces.BezierInterface(LEGS, convention='authors_clipped')
  authors = interfaces.BezierInterface(LEGS, convention='authors')
  action = np.linspace(-1.0, 1.0, 12)
  inside = np.clip(action, bounds[:, 0], bounds[:, 1])
  np.testing.assert_array_equal(
    clipped.joint_targets(action, 0.3), authors.joint_targets(inside, 0.3)
  )
  np.testing.assert_array_equal(
    clipped.curve(action).swing_points, authors.curve(inside).swing_points
  )
  # p0 of a = -1 would be -2k; clipped it is Table II's -k.
  assert clipped.curve(-np.ones(12)).swing_points[0, 0] == pytest.approx(
    -generators.DEFAULT_K
  )


def test_at_lift_off_holds_a_swinging_foot_until_touch_down():
  """The policy changes its action mid-swing: the held leg ignores it until
  its next lift-off; in stance it follows at once."""
  held = interfaces.BezierInterface(LEGS, continuity='at_lift_off')
  free = interfaces.BezierInterface(LEGS, continuity='none')
  assert held.latches_swing and not free.latches_swing
  first, second = np.zeros((1, 12)), np.full((1, 12), 0.5)
  clock = held.clock
  swing_actions = np.zeros((1, 4, 12))
  in_swing = np.zeros((1, 4), dtype=bool)
  period = clock.period_s
  # FL (offset 0) is in stance for the first half period, then swings.
  t_stance, t_lift, t_mid = 0.1 * period, 0.55 * period, 0.8 * period
  for t, action in ((t_stance, first), (t_lift, first), (t_mid, second)):
    got = held.joint_targets_latched_batch(
      action, np.array([t]), swing_actions, in_swing
    )[0]
    phases = clock.phases(t)
    for leg in range(4):
      # A swinging leg follows the action of its lift-off (the first one
      # here: every leg lifted off before the action changed).
      expected_action = first if phases[leg] >= 1.0 else action
      want = free.joint_targets(expected_action[0], t)
      np.testing.assert_array_equal(
        got[2 * leg : 2 * leg + 2], want[2 * leg : 2 * leg + 2]
      )
  assert in_swing[0].tolist() == [bool(p >= 1.0) for p in clock.phases(t_mid)]
  # Next lift-off of FL (after a step in stance) takes the new action.
  held.joint_targets_latched_batch(
    second, np.array([1.2 * period]), swing_actions, in_swing
  )
  assert not in_swing[0, 0]
  t_next = 1.55 * period
  got = held.joint_targets_latched_batch(
    second, np.array([t_next]), swing_actions, in_swing
  )[0]
  np.testing.assert_array_equal(
    got[:2], free.joint_targets(second[0], t_next)[:2]
  )
  np.testing.assert_array_equal(swing_actions[0, 0], second[0])
