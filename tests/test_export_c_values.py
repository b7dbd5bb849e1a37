"""The C export's pieces by value, no compiler needed: literals, wrapped
arrays and comments, the state layout, the settings a training config gives,
the source lines of a checkpoint's policy, and the fields of the header.
"""

import hashlib
import json
import math
import os

import numpy as np
import pytest

from rat_suite import training
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import normalizer
from rat_suite.export import c_policy


@pytest.mark.parametrize(
  'value, precision, text',
  [
    (1.0, 'float', '1.0f'),
    (-2, 'float', '-2.0f'),
    (0.1, 'float', '0.100000001f'),  # float32(0.1), 9 digits.
    (1e-7, 'float', '1.00000001e-07f'),
    (2.0**70, 'float', '1.18059162e+21f'),  # 1180591620717411303424.
    (0.1, 'double', '0.1'),
    (5.0, 'double', '5.0'),
    (1e-7, 'double', '1e-07'),
    (-0.0, 'double', '-0.0'),
  ],
)
def test_literals(value, precision, text):
  assert c_policy._literal(value, precision) == text
  assert c_policy._double(value) == c_policy._literal(value, 'double')


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_is_refused(value):
  with pytest.raises(ValueError) as caught:
    c_policy._literal(value, 'float')
  assert str(caught.value) == f'Cannot export a non-finite value {value!r}.'


def test_arrays_wrap_at_80_columns():
  text = c_policy._array([0.125] * 14, 'double')
  # Each item takes 7 columns after the 4 of the indent: an 11th would end
  # at column 81.
  assert text.split('\n') == [
    '    ' + '0.125, ' * 9 + '0.125,',
    '    0.125, 0.125, 0.125, 0.125',
  ]
  assert all(len(line) <= 80 for line in text.split('\n'))
  assert c_policy._array([1.5], 'float') == '    1.5f'
  assert c_policy._array(np.array([[1.0, 2.0]]), 'double', '  ') == '  1.0, 2.0'


def test_a_matrix_is_one_brace_pair_a_row():
  assert c_policy._matrix([[1.0, 2.0], [3.0, 4.5]], 'double') == (
    '  {1.0, 2.0},\n  {3.0, 4.5}'
  )


def test_comment_lines_wrap_at_the_width():
  assert c_policy._comment_lines(['a bb ccc', '', 'dddd eeee'], width=6) == (
    ' * a bb\n * ccc\n *\n * dddd\n * eeee'
  )
  assert c_policy._comment_lines(['one two'], width=7) == ' * one two'
  assert c_policy._comment_lines(['averyverylongword x']) == (
    ' * averyverylongword x'
  )


def test_the_state_layout():
  layout = c_policy._state_layout(12, False)
  assert [(n, start, size) for n, start, size, _ in layout] == [
    ('PREV_ACTION', 0, 12),
    ('PREV_REWARD', 12, 1),
    ('WORLD_LINVEL', 13, 3),
    ('GYRO', 16, 3),
    ('FRAMEQUAT', 19, 4),
    ('FOOT_TOUCH', 23, 4),
  ]
  with_phases = c_policy._state_layout(8, True)
  assert [(n, start, size) for n, start, size, _ in with_phases][-2:] == [
    ('FOOT_TOUCH', 19, 4),
    ('LEG_PHASES', 23, 4),
  ]
  assert with_phases[-1][3].startswith('the leg phases at time_s')


def _config(**changes):
  config = training.default_config('bezier', 'flat').to_dict()
  for dotted, value in changes.items():
    node = config
    *parents, leaf = dotted.split('.')
    for name in parents:
      node = node[name]
    node[leaf] = value
  return config


def test_settings_from_a_training_config():
  settings = c_policy.settings_from_config(
    _config(
      **{
        'env.goal_direction': (3.0, 4.0),
        'env.include_phases': True,
        'env.control_timestep': 0.004,
        'ars.std_floor': 0.25,
        'reward.velocity_weight': 2.0,
        'reward.velocity_threshold': 0.5,
        'reward.overspeed_penalty': 0.75,
      }
    )
  )
  assert settings.controller == 'bezier'
  assert settings.goal_direction == (0.6, 0.8)
  assert settings.include_phases is True
  assert settings.control_timestep_s == 0.004
  assert settings.std_floor == 0.25
  assert (
    settings.velocity_weight,
    settings.velocity_threshold,
    settings.overspeed_penalty,
  ) == (2.0, 0.5, 0.75)
  # A config from before the setting walks along x.
  assert 'goal_direction' not in _config()['env']
  assert c_policy.settings_from_config(_config()).goal_direction == (1.0, 0.0)


def test_unusable_configs_are_named():
  config = _config()
  del config['reward']
  with pytest.raises(ValueError) as caught:
    c_policy.settings_from_config(config)
  assert str(caught.value) == (
    "The training config is not usable for an export: KeyError('reward')."
  )
  with pytest.raises(ValueError) as caught:
    c_policy.settings_from_config(_config(controller='wings'))
  assert str(caught.value) == (
    "Unknown controller 'wings'; known: bezier, rahme, foot_position, joint."
  )
  with pytest.raises(ValueError) as caught:
    c_policy.settings_from_config(
      _config(
        **{
          'env.action_filter': 0.5,
          'controller_config.convention': 'authors_clipped',
        }
      )
    )
  assert str(caught.value) == (
    'The C export has no env.action_filter, '
    'controller_config.convention=authors_clipped (ablation settings); it '
    'exports the default controller step (action filter 0, continuity none '
    'or tie_swing_ends, convention authors or table_ii).'
  )
  with pytest.raises(ValueError, match='continuity=at_lift_off'):
    c_policy.settings_from_config(
      _config(**{'controller_config.continuity': 'at_lift_off'})
    )


def _checkpoint(tmp_path, best_epoch):
  size = 27
  state = checkpoint_lib.TrainerState(
    epoch=6,
    theta=np.full((size, 12), 0.5),
    stats=normalizer.ObservationStats(3.0, np.zeros(size), np.full(size, 8.0)),
    best_theta=np.full((size, 12), -0.25),
    best_stats=normalizer.ObservationStats(
      5.0, np.ones(size), np.full(size, 16.0)
    ),
    best_distance=1.23456 if best_epoch >= 0 else -math.inf,
    best_epoch=best_epoch,
    config_json=json.dumps(_config(**{'ars.std_floor': 1e-7})),
    task_name='random',
  )
  path = str(tmp_path / f'run_{best_epoch}.npz')
  checkpoint_lib.save_checkpoint(path, state)
  with open(path, 'rb') as handle:
    digest = hashlib.sha256(handle.read()).hexdigest()[:16]
  return path, digest


def test_a_checkpoints_policy_and_where_it_came_from(tmp_path):
  path, digest = _checkpoint(tmp_path, best_epoch=4)
  best = c_policy.policy_from_checkpoint(path)
  assert best.source == (
    f'checkpoint run_4.npz (sha256 {digest}...)',
    "task 'random', best policy: epoch 4, evaluation distance 1.235 m",
  )
  np.testing.assert_array_equal(best.theta, np.full((27, 12), -0.25))
  np.testing.assert_array_equal(best.mean, np.ones(27))
  np.testing.assert_array_equal(best.inv_std, np.full(27, 0.5))  # 16 / 4.
  last = c_policy.policy_from_checkpoint(path, 'last')
  assert last.source[1] == "task 'random', last policy: after epoch 6"
  np.testing.assert_array_equal(last.theta, np.full((27, 12), 0.5))
  np.testing.assert_array_equal(last.inv_std, np.full(27, 1 / math.sqrt(4)))
  fresh, _ = _checkpoint(tmp_path, best_epoch=-1)
  assert c_policy.policy_from_checkpoint(fresh).source[1] == (
    "task 'random', last policy: after epoch 6 (no best yet)"
  )
  with pytest.raises(ValueError, match="'best' or 'last'"):
    c_policy.policy_from_checkpoint(path, 'first')


def _policy(include_phases=False, state_size=27, **settings):
  fields = dict(
    controller='bezier',
    controller_config={'convention': 'authors'},
    std_floor=1e-7,
    include_phases=include_phases,
    control_timestep_s=0.002,
    velocity_weight=4.0,
    velocity_threshold=0.35,
    overspeed_penalty=0.1,
    goal_direction=(0.6, 0.8),
  )
  fields.update(settings)
  return c_policy.PolicyToExport(
    c_policy.ExportSettings(**fields),
    np.zeros((state_size, 12)),
    np.zeros(state_size),
    np.ones(state_size),
    ('line one',),
  )


def test_the_header_fields():
  files = c_policy.render(_policy(), 'double')
  assert sorted(files) == ['rat_policy.c', 'rat_policy.h']
  header = files['rat_policy.h']
  for line in (
    '#define RAT_POLICY_STATE_PREV_ACTION 0',
    '#define RAT_POLICY_STATE_PREV_REWARD 12',
    '#define RAT_POLICY_STATE_FOOT_TOUCH 23',
    '#define RAT_POLICY_JOINT_FL_HIP 0',
    '#define RAT_POLICY_JOINT_RR_KNEE 7',
    ' * line one',
    ' * [0, 12) PREV_ACTION: the action this policy returned at the previous step',
  ):
    assert line in header.split('\n'), line
  assert 'v = 0.6 vx + 0.8 vy; 4 v if v < 0.35 m/s, else -0.1.' in header
  assert 'rat_policy_leg_phases(time_s) before each step' not in header
  phased = c_policy.render(_policy(True, 31), 'float')['rat_policy.h']
  assert '#define RAT_POLICY_STATE_LEG_PHASES 27' in phased.split('\n')
  assert 'rat_policy_leg_phases(time_s) before each step.' in ' '.join(
    line.lstrip(' *') for line in phased.split('\n')
  )


def test_render_refuses_what_does_not_fit():
  with pytest.raises(ValueError) as caught:
    c_policy.render(_policy(), 'half')
  assert str(caught.value) == (
    "precision must be one of ('float', 'double'), got 'half'."
  )
  with pytest.raises(ValueError) as caught:
    c_policy.render(_policy(state_size=31))
  assert str(caught.value) == (
    "theta has shape (31, 12); the 'bezier' controller with "
    'include_phases=False needs (27, 12).'
  )
  bad_mean = _policy()
  bad_mean = c_policy.PolicyToExport(
    bad_mean.settings, bad_mean.theta, np.zeros(26), bad_mean.inv_std
  )
  with pytest.raises(ValueError) as caught:
    c_policy.render(bad_mean)
  assert str(caught.value) == 'mean must have shape (27,).'


def test_write_files_names_and_the_example(tmp_path):
  out = str(tmp_path / 'new' / 'dir')
  paths = c_policy.write_files(_policy(), out, 'double')
  assert paths == [
    os.path.join(out, 'rat_policy.h'),
    os.path.join(out, 'rat_policy.c'),
  ]
  with open(paths[0], encoding='ascii') as handle:
    assert handle.read() == c_policy.render(_policy(), 'double')['rat_policy.h']
  paths = c_policy.write_files(_policy(), out, example=True)
  assert [os.path.basename(p) for p in paths] == [
    'rat_policy.h',
    'rat_policy.c',
    'rat_policy_example.c',
  ]
  assert sorted(os.listdir(out)) == [
    'rat_policy.c',
    'rat_policy.h',
    'rat_policy_example.c',
  ]


def _lines(text):
  return text.split('\n')


def test_every_field_of_the_header_of_a_curve_policy():
  policy = _policy(std_floor=0.25, control_timestep_s=0.004)
  policy = c_policy.PolicyToExport(
    policy.settings, policy.theta, policy.mean, policy.inv_std, ()
  )
  header = _lines(c_policy.render(policy, 'float')['rat_policy.h'])
  for line in (
    ' * (source not recorded)',
    ' *   n = (state - mean) * inv_std          the normaliser (std floor '
    '0.25)',
    ' *   a = tanh(theta^T n)                   the policy, 12 values',
    ' *   foot targets = curve(a, leg phase), 2-link IK -> servo targets',
    ' * float arithmetic, no heap, only <math.h>; nothing keeps state between',
    ' * Controller settings (bezier):',
    ' * continuity = none',
    ' * convention = authors',
    ' * duty_factor = 0.5',
    ' * k = 0.03',
    ' * period_s = 0.8',
    ' * phase_offsets = [0.0, 1.0, 1.0, 0.0]',
    '#define RAT_POLICY_CONTROLLER "bezier"',
    '#define RAT_POLICY_STATE_SIZE 27',
    '#define RAT_POLICY_ACTION_SIZE 12',
    '#define RAT_POLICY_NUM_JOINTS 8',
    '#define RAT_POLICY_NUM_LEGS 4',
    '#define RAT_POLICY_CONTROL_TIMESTEP_S 0.004',
    '#define RAT_POLICY_GAIT_PERIOD_S 0.8',
    '#define RAT_POLICY_DUTY_FACTOR 0.5',
  ):
    assert line in header, line
  start = header.index('#define RAT_POLICY_JOINT_NAMES \\')
  assert header[start + 1 : start + 3] == [
    '  {"fl_hip", "fl_knee", "fr_hip", "fr_knee", \\',
    '   "rl_hip", "rl_knee", "rr_hip", "rr_knee"}',
  ]
  double = _lines(c_policy.render(_policy(), 'double')['rat_policy.h'])
  assert (
    ' * double arithmetic, no heap, only <math.h>; nothing keeps state '
    'between' in double
  )


def test_the_header_of_a_joint_policy_and_of_one_with_phases():
  joint = c_policy.PolicyToExport(
    c_policy.ExportSettings(
      controller='joint',
      controller_config={},
      std_floor=1e-7,
      include_phases=False,
      control_timestep_s=0.002,
      velocity_weight=4.0,
      velocity_threshold=0.35,
      overspeed_penalty=0.1,
    ),
    np.zeros((23, 8)),
    np.zeros(23),
    np.ones(23),
  )
  header = _lines(c_policy.render(joint, 'float')['rat_policy.h'])
  assert ' *   servo targets = joint range mid + half range * a' in header
  assert ' * Controller settings (joint):' in header
  assert '#define RAT_POLICY_CONTROLLER "joint"' in header
  assert '#define RAT_POLICY_ACTION_SIZE 8' in header
  phased = _lines(c_policy.render(_policy(True, 31), 'float')['rat_policy.h'])
  start = phased.index(
    ' * With include_phases, fill LEG_PHASES with rat_policy_leg_phases(time_s)'
  )
  assert phased[start + 1] == ' * before each step.'


def test_the_source_comments_name_the_floor_and_the_curve_layout():
  source = _lines(
    c_policy.render(_policy(std_floor=0.25), 'float')['rat_policy.c']
  )
  assert (
    ' * inv_std is 1 where the training statistics had a std below 0.25. */'
    in source
  )
  # SWING_POINTS = 12 control points: x at [0, 12), y at [12, 24).
  assert (
    ' *   [0, 12) swing control points x, [12, 24) their y (Table I)' in source
  )
  assert ' *   [24] stance half stride L, [25] stance depth (Eq. 5)' in source
  assert (
    " *   [26, 34) (x, y) of each leg's base point: neutral point + residuals */"
    in source
  )


def test_an_array_line_may_reach_column_80_with_its_space():
  # 4 columns of indent and ten '1.125, ' (7 each) make 74; '2.25,' and its
  # space end at column 80 exactly: still on the line (79 once the space
  # is dropped). '3.0,' would end at 85: the next line.
  text = c_policy._array([1.125] * 10 + [2.25, 3.0], 'double')
  assert _lines(text) == ['    ' + '1.125, ' * 10 + '2.25,', '    3.0']


def test_comment_lines_wrap_at_76_columns_by_default():
  words = ' '.join(['abcd'] * 15)  # 74 columns; ' xy' would make 77.
  assert c_policy._comment_lines([f'{words} xy']) == f' * {words}\n * xy'
  assert c_policy._comment_lines([f'{words} x']) == f' * {words} x'


def test_a_state_entry_the_export_does_not_know_is_named(monkeypatch):
  import rat_suite  # pylint: disable=g-import-not-at-top

  monkeypatch.setattr(
    rat_suite, 'STATE_OBSERVABLES', (*rat_suite.STATE_OBSERVABLES, 'wind')
  )
  with pytest.raises(ValueError) as caught:
    c_policy._state_layout(12, False)
  assert str(caught.value) == (
    "The state holds 'wind', which the C export does not know: describe it "
    'in _STATE_ENTRIES.'
  )


class _Clock:
  period_s, duty_factor, offsets = 0.5, 0.25, (0.0, 1.0, 1.0, 0.0)


class _FakeJointInterface:
  """An interface the export knows by name, with joint targets of our own."""

  def __init__(self, name, targets):
    from rat_suite.export.c_policy import LEGS  # pylint: disable=g-import-not-at-top

    self.name, self.geometry, self.action_size = name, LEGS, 2
    self.clock = _Clock()
    self.joint_targets = lambda a, time_s: targets(a)


def test_the_tables_of_an_interface_by_hand():
  tables = c_policy.controller_tables(
    _FakeJointInterface(
      'joint', lambda a: np.array([2 * a[0] + 1, a[1], 0, 0, 0, 0, 0, -a[0]])
    )
  )
  assert tables.name == 'joint' and not tables.uses_curve
  np.testing.assert_array_equal(
    tables.matrix,
    [[2, 0], [0, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0], [-1, 0]],
  )
  np.testing.assert_array_equal(tables.offset, [1, 0, 0, 0, 0, 0, 0, 0])
  assert (tables.period_s, tables.duty_factor) == (0.5, 0.25)
  assert tables.cycle_shifts == (0.0, 0.5, 0.5, 0.0)
  with pytest.raises(ValueError) as caught:
    c_policy.controller_tables(
      _FakeJointInterface('joint', lambda a: np.tanh(a).repeat(4))
    )
  assert str(caught.value) == (
    'The controller is not affine in the action: it cannot be exported as a '
    'table.'
  )
  with pytest.raises(ValueError) as caught:
    c_policy.controller_tables(_FakeJointInterface('wings', lambda a: a))
  assert str(caught.value) == "No C export for controller 'wings'."


def test_a_curve_with_the_wrong_number_of_points_is_named():
  curve = type('Curve', (), {'swing_points': np.zeros((5, 2))})()
  with pytest.raises(ValueError) as caught:
    c_policy._curve_vector(curve, None)
  assert str(caught.value) == (
    'Expected 12 swing control points, got shape (5, 2).'
  )


def test_a_config_from_before_the_action_filter_exports():
  config = _config()
  del config['env']['action_filter']
  assert c_policy.settings_from_config(config).controller == 'bezier'
  with pytest.raises(ValueError) as caught:
    c_policy.settings_from_config(
      _config(**{'controller_config.continuity': 'at_lift_off'})
    )
  assert str(caught.value) == (
    'The C export has no controller_config.continuity=at_lift_off (ablation '
    'settings); it exports the default controller step (action filter 0, '
    'continuity none or tie_swing_ends, convention authors or table_ii).'
  )


def test_from_arrays_floors_the_std_at_the_runs_floor():
  settings = _policy(std_floor=0.5).settings
  stats = normalizer.ObservationStats(
    5.0, np.array([1.0, 2.0]), np.array([0.16, 4.0])
  )
  policy = c_policy.PolicyToExport.from_arrays(
    settings, [[1, 2], [3, 4]], stats, ['a']
  )
  # Sample variances 0.04 and 1 (n - 1 = 4): std 0.2 is under the floor.
  np.testing.assert_array_equal(policy.inv_std, [1.0, 1.0])
  np.testing.assert_array_equal(policy.mean, [1.0, 2.0])
  assert policy.theta.dtype == np.float64 and policy.source == ('a',)
