"""The experiment tables layer by value: pooled cells, verdicts and every
table's exact Markdown for small hand-made results, worked out on paper."""

import json
import math
import re
import warnings

import numpy as np
import pytest

from rat_suite.experiments import paper as paper_lib
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import results_page
from rat_suite.experiments import runs
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables
from rat_suite.experiments import verdicts

OURS = 'Ours (ARS + Bezier)'  # methods.METHODS['ours'].label
RAHME = 'Rahme et al.'


def _outcome(label, std=0.1, seeds=3, falls=0, deviations=0, episodes=30):
  """A table cell as `statistics.outcome` gives it."""
  return {
    'label': label,
    'mean': label if not isinstance(label, str) else None,
    'std_over_seeds': std,
    'seeds': seeds,
    'falls': falls,
    'deviations': deviations,
    'episodes': episodes,
  }


# ----------------------------------------------------------- statistics --
def test_gait_and_accelerometer_measures_are_read_by_name():
  episodes = [
    {'gait': {'foot_slip_m': 0.02}, 'accelerometer_std': [1.0, 2.0, 4.0]},
    {'gait': None, 'accelerometer_std': [3.0, 6.0, 8.0]},  # No gait: left out.
    {'gait': {'foot_slip_m': 0.04}, 'accelerometer_std': [5.0, 1.0, 0.0]},
  ]
  # Slip (0.02 + 0.04) / 2 = 0.03; x (1 + 3 + 5) / 3 = 3, y 9 / 3 = 3,
  # z 12 / 3 = 4.
  assert statistics.seed_mean(episodes, 'gait.foot_slip_m') == pytest.approx(
    0.03
  )
  assert statistics.seed_mean(episodes, 'accelerometer_std_x') == 3.0
  assert statistics.seed_mean(episodes, 'accelerometer_std_y') == 3.0
  assert statistics.seed_mean(episodes, 'accelerometer_std_z') == 4.0
  # A gait field no episode has.
  assert statistics.seed_mean(episodes, 'gait.peak_speed_ratio') is None


def test_an_outcome_has_every_field_by_hand():
  def episode(advance, fell=False, deviated=False):
    return {'advance_distance': advance, 'fell': fell, 'deviated': deviated}

  got = statistics.outcome(
    [
      [episode(1.0), episode(3.0, deviated=True)],  # Seed mean 2.
      [episode(4.0, fell=True)],  # Seed mean 4.
    ],
    'advance_distance',
  )
  # Mean (2 + 4) / 2 = 3, sample std over seeds sqrt((1 + 1) / 1); 1 of 3
  # fell and 1 of 3 deviated: under half, so the label is the mean.
  assert got == {
    'episodes': 3,
    'falls': 1,
    'deviations': 1,
    'mean': 3.0,
    'std_over_seeds': pytest.approx(math.sqrt(2)),
    'seeds': 2,
    'label': 3.0,
  }


def test_a_label_needs_more_than_half_of_the_episodes():
  def episodes(n, **flags):
    return [
      {'advance_distance': 1.0, **{k: i < v for k, v in flags.items()}}
      for i in range(n)
    ]

  def label(**flags):
    return statistics.outcome([episodes(5, **flags)], 'advance_distance')[
      'label'
    ]

  # 2 of 5 (more than a third, less than half) and exactly half (2 of 4):
  # the mean stays; 3 of 5 is more than half.
  assert label(fell=2) == 1.0 and label(deviated=2) == 1.0
  half_fell = statistics.outcome([episodes(4, fell=2)], 'advance_distance')
  half_dev = statistics.outcome([episodes(4, deviated=2)], 'advance_distance')
  assert half_fell['label'] == 1.0 and half_dev['label'] == 1.0
  assert label(fell=3) == statistics.FALL
  assert label(deviated=3) == statistics.DEVIATION
  # Falls come first when both are over half.
  assert label(fell=3, deviated=4) == statistics.FALL


def test_an_outcome_without_the_measure_has_no_mean_and_no_std():
  got = statistics.outcome(
    [[{'max_obstacle_clearance': None}], [{'max_obstacle_clearance': None}]],
    'max_obstacle_clearance',
  )
  assert got['mean'] is None and got['std_over_seeds'] is None
  assert got['seeds'] == 0 and got['label'] is None


def test_an_infinite_mean_has_a_nan_spread_without_a_warning():
  # A cost of transport with no advance is inf: the mean is inf and the
  # spread NaN, given directly, not by numpy's inf - inf (which warns).
  with warnings.catch_warnings():
    warnings.simplefilter('error')
    got = statistics.outcome(
      [[{'cost': math.inf}], [{'cost': 2.0}]],
      'cost',
    )
  assert got['mean'] == math.inf and math.isnan(got['std_over_seeds'])


def test_curves_over_seeds_by_hand():
  # Points (1, 3) and (2, 6): means 2 and 4; sample stds (ddof 1):
  # sqrt(2 / 1) and sqrt(8 / 1).
  mean, std = statistics.over_seeds([[1.0, 2.0], [3.0, 6.0]])
  np.testing.assert_array_equal(mean, [2.0, 4.0])
  np.testing.assert_allclose(std, [math.sqrt(2), math.sqrt(8)])
  # One seed: its curve, a band of no width.
  mean, std = statistics.over_seeds([[1.0, 2.0]])
  np.testing.assert_array_equal(std, [0.0, 0.0])
  # NaN points left out: (1, 3) -> 2 +- sqrt 2; (NaN, 4) -> 4 +- 0; all NaN.
  nan = float('nan')
  with warnings.catch_warnings():
    warnings.simplefilter('error')  # The all-NaN point is expected: quiet.
    mean, std = statistics.nan_over_seeds([[1.0, nan, nan], [3.0, 4.0, nan]])
  np.testing.assert_array_equal(mean, [2.0, 4.0, nan])
  np.testing.assert_allclose(std, [math.sqrt(2), 0.0, nan])


def test_on_step_grid_before_the_first_value():
  # The first iteration has no value: NaN until the second, 2 at 200; the
  # last value (3) must not wrap round to the first.
  got = statistics.on_step_grid(
    [100, 200, 300], [float('nan'), 2.0, 3.0], [100, 150, 200, 300]
  )
  np.testing.assert_array_equal(got, [np.nan, np.nan, 2.0, 3.0])


# ------------------------------------------------------------- verdicts --
def test_rule_bounds():
  # Two seeds and a margin of 0 or of half a standard error are allowed.
  assert verdicts.Rule(seeds=2).seeds == 2
  assert verdicts.Rule(margin=0.0).margin == 0.0
  assert verdicts.Rule(margin=0.5).margin == 0.5
  assert verdicts.Rule(confidence=0.99).confidence == 0.99
  with pytest.raises(ValueError) as error:
    verdicts.Rule(min_difference=-0.5)
  assert str(error.value) == 'Rule.min_difference must be >= 0, got -0.5.'
  with pytest.raises(ValueError) as error:
    verdicts.Rule(margin=-0.5)
  assert str(error.value) == (
    'Rule.margin must be None (the Welch test) or >= 0, got -0.5.'
  )
  for confidence in (0.5, 1.0, float('nan')):
    with pytest.raises(ValueError, match='strictly between 0.5 and 1'):
      verdicts.Rule(confidence=confidence)


def test_rule_describe():
  assert verdicts.Rule().describe() == (
    'confirmed (refuted) when the difference of the means over seeds in '
    "(against) the claim's favour exceeds Student's t quantile at 0.95 "
    '(Welch-Satterthwaite degrees of freedom) times the standard error of '
    'the difference: a one-sided Welch test at 95 % (sample std over '
    'seeds); not separable otherwise; pending until each side has 3 '
    'finished seeds'
  )
  assert verdicts.Rule(seeds=5, margin=1.5, min_difference=0.05).describe() == (
    'confirmed (refuted) when the difference of the means over seeds in '
    "(against) the claim's favour exceeds 1.5 standard errors of the "
    "difference (sample std over seeds) and 0.05 in the measure's unit; not "
    'separable otherwise; pending until each side has 5 finished seeds'
  )


def test_spread_of_none_and_of_two():
  assert verdicts.spread([]) == {
    'n': 0,
    'mean': None,
    'std': None,
    'min': None,
    'max': None,
  }
  # 1 and 3: mean 2, squares 1 + 1 over n - 1 = 1: std sqrt(2).
  two = verdicts.spread([3.0, 1.0])
  assert two['std'] == pytest.approx(math.sqrt(2.0))
  assert (two['min'], two['max']) == (1.0, 3.0)


def test_ahead_with_one_seed_a_side_has_no_standard_error():
  v = verdicts.ahead([1.0], [1.0, 2.0])
  assert v['verdict'] == verdicts.PENDING
  assert v['text'] == 'pending (1 of 3 seeds)'
  assert v['standard_error'] is None and v['difference'] == -0.5


def test_ahead_on_the_threshold_is_not_separable():
  # Ours -1, 3, 3, 3: mean 2, deviations -3, 1, 1, 1, squares 12 / 3 = 4,
  # s^2 / n = 1; theirs four 0s, no spread: se = 1, d = 2 = 2 se exactly.
  rule = verdicts.Rule(seeds=4, margin=2.0)
  ours, theirs = [-1.0, 3.0, 3.0, 3.0], [0.0] * 4
  v = verdicts.ahead(ours, theirs, rule=rule)
  assert (v['difference'], v['standard_error']) == (2.0, 1.0)
  assert v['verdict'] == verdicts.NOT_SEPARABLE
  assert v['text'] == 'not separable by 4 seeds'
  assert verdicts.ahead(theirs, ours, rule=rule)['verdict'] == (
    verdicts.NOT_SEPARABLE
  )
  # Identical seeds (se 0), d = 0.5 = the minimum difference exactly.
  floor = verdicts.Rule(min_difference=0.5)
  assert verdicts.ahead([1.5] * 3, [1.0] * 3, rule=floor)['verdict'] == (
    verdicts.NOT_SEPARABLE
  )
  assert verdicts.ahead([1.0] * 3, [1.5] * 3, rule=floor)['verdict'] == (
    verdicts.NOT_SEPARABLE
  )


def test_ahead_behind_within_the_spread_is_not_refuted():
  # The other side ahead by 0.15 < 2.13 se = 0.174 at 4 df
  # (test_campaign_report's not-separable case, turned round): over the
  # floor of 0, under the threshold.
  v = verdicts.ahead([1.0, 1.1, 1.2], [1.15, 1.25, 1.35])
  assert v['difference'] == pytest.approx(-0.15)
  assert v['verdict'] == verdicts.NOT_SEPARABLE


# --------------------------------------------------------------- tables --
def test_a_cell_as_text_in_every_case():
  cell = tables.cell
  assert cell(_outcome('deviation', falls=1, deviations=6, episodes=10)) == (
    'deviation (6/10)'
  )
  assert cell(_outcome('fall down', falls=7, deviations=2, episodes=10)) == (
    'fall down (7/10)'
  )
  assert cell(_outcome(1.0)) == '1.000 ± 0.100'  # No falls, no notes.
  assert cell(_outcome(1.0, falls=1, deviations=2, episodes=10)) == (
    '1.000 ± 0.100 (1/10 fell, 2/10 deviated)'
  )
  assert cell(_outcome(1.0, deviations=3, episodes=10)) == (
    '1.000 ± 0.100 (3/10 deviated)'
  )
  # One seed has no spread to show; two have.
  assert cell(_outcome(0.95, std=0.0, seeds=1)) == '0.950'
  assert cell(_outcome(0.95, std=0.05, seeds=2)) == '0.950 ± 0.050'
  assert cell(_outcome(0.95, std=None, seeds=2)) == '0.950'
  # A clearance in cm: 0.0123 m -> 1.2, 0.0062 m -> 0.6.
  assert cell(_outcome(0.0123, std=0.0062), 1, 100.0) == '1.2 ± 0.6'
  assert cell(_outcome(None, std=None, seeds=0)) == '-'


def test_load_reads_the_experiment_file(tmp_path):
  assert tables.load(str(tmp_path), 'tiny', 'table4') is None
  folder = tmp_path / 'tiny' / 'table4'
  folder.mkdir(parents=True)
  (folder / 'table4.json').write_text('{"rows": [1, 2]}')
  assert tables.load(str(tmp_path), 'tiny', 'table4') == {'rows': [1, 2]}


_PROTOCOL = {
  'name': 'tiny',
  'num_epochs': 2,
  'seeds': [0, 1],
  'validation_episodes': 3,
  'test_episodes': 4,
  'trace_episodes': 1,
  'start_noise': 0.05,
  'evaluation_seed': 0,
  'episode_steps': 30,
  'settle_steps': None,
  'num_directions': None,
  'top_directions': None,
  'ppo_episodes': None,
  'streams': {'test': 'seeding.test_seed(0, i), i < 4'},  # Not a field.
}
_SUMMARY = (
  "protocol 'tiny': 2 epochs, run seeds 0, 1, best of 3 validation "
  'episodes, test episodes test_seed(0, 0..3), start noise 0.05 rad'
)


def test_caption_names_the_command_protocol_and_training_time():
  data = {
    'command': 'python -m x',
    'protocol': _PROTOCOL,
    'training_wall_time_s': 5400.0,  # 1.5 h.
    'seed_spread': statistics.SEED_SPREAD,
  }
  tail = (
    "Means over run seeds (± sample std over seeds) of each seed's mean "
    'over its test episodes; measures as defined in docs/reproduce.md._'
  )
  # Results that do not record their spread were made with the population
  # std.
  older = {k: v for k, v in data.items() if k != 'seed_spread'}
  assert '(± population std over seeds)' in tables.caption(older)
  assert tables.caption(data) == (
    f'_Made by `python -m x`: {_SUMMARY}. Training time of its runs: '
    f'1.5 h. Twin: no runs. {tail}'
  )
  del data['training_wall_time_s']  # Older results: none recorded.
  data['runs'] = [{'run': 'ours/flat/seed_0', 'twin_fingerprint': 'twin-ab'}]
  assert tables.caption(data) == (
    f'_Made by `python -m x`: {_SUMMARY}. Training time of its runs: '
    f'0 s. Twin: `twin-ab`. {tail}'
  )


def test_twin_line_of_the_runs():
  def runs(*fingerprints):
    return {'runs': [{'twin_fingerprint': f} for f in fingerprints]}

  assert tables.twin_line({}) == 'Twin: no runs.'
  assert tables.twin_line(runs('twin-a', 'twin-a')) == 'Twin: `twin-a`.'
  # Runs made before the fingerprint have none (or an empty one).
  assert tables.twin_line({'runs': [{}, {'twin_fingerprint': ''}]}) == (
    'Twin: not recorded (runs trained before the twin fingerprint).'
  )
  assert tables.twin_line(runs('twin-b', 'twin-a', '')) == (
    'Twins (mixed): `not recorded`, `twin-a`, `twin-b`.'
  )


def test_fig5_end_points_by_hand():
  def end(method, task, mean, std, advance, seeds=3):
    return {
      'method': method,
      'task': task,
      'final_max_advance_mean': mean,
      'final_max_advance_std': std,
      'test_advance': advance,
      'seeds': seeds,
    }

  data = {
    'end_points': [
      end('ours', 'flat', 1.5, 0.05, _outcome(1.25, std=0.12)),
      # One seed: no spread on either side of the '/'.
      end('ours', 'planks', 0.8, 0.0, _outcome(0.6, std=0.0, seeds=1), 1),
      end('mystery', 'planks', 1.0, 0.0, _outcome('fall down', falls=20)),
    ],
    'baseline': {
      'method': 'pure_bezier',
      'by_task': {
        'flat': _outcome(0.95, std=0.0, seeds=1),
        'planks': _outcome(0.5, std=0.0, seeds=1, falls=3, episodes=10),
      },
    },
  }
  # 'mystery' has no label (its name stands) and no run on flat: '-', and
  # its planks cell still follows.
  assert tables.fig5(data) == (
    'Fig. 5 end points: max advance in the last epoch (m, over seeds) / '
    'final advance of the validation-best policy on test episodes of its '
    'own scene (m).\n\n'
    '| method | flat | planks |\n'
    '| --- | --- | --- |\n'
    f'| {OURS} | 1.500 ± 0.050 / 1.250 ± 0.120 | 0.800 / 0.600 |\n'
    '| mystery | - | 1.000 ± 0.000 / fall down (20/30) |\n'
    '| Pure Bezier | - / 0.950 | - / 0.500 (3/10 fell) |'
  )
  # The paper's end points for ours: Table IV's diagonal, where it has one.
  data['paper_ours_final_advance'] = {'flat': 2.637}
  assert tables.fig5(data).splitlines()[-1] == (
    f'| {OURS} in the paper (Table IV; Fig. 5 prints no numbers) | '
    '- / 2.637 | - |'
  )


def test_fig5_gait_by_hand():
  """How each Fig. 5 method walks: from the episodes' gait, seeds pooled."""

  def seed(*gaits):  # One seed's test episodes, each with its gait.
    return [{'advance_distance': 1.0, 'gait': g} for g in gaits]

  def gait(frequency, airborne, slip):
    return {
      'dominant_frequency_hz': frequency,
      'airborne_fraction': airborne,
      'peak_speed_ratio': 1.2,
      'foot_slip_m': slip,
      'mean_power_w': 1.5,
      'cost_of_transport': 2.0,
    }

  spec = runs.RunSpec
  protocol = protocol_lib.PROTOCOLS['paper']
  ours = [spec('ours', 'flat', 0), spec('ours', 'flat', 1)]
  scores = scores_lib.Scores(protocol, {s: None for s in ours})
  # Seed 0: frequency (1.25 + 1.25) / 2, airborne (0.1 + 0.3) / 2 = 0.2;
  # seed 1: 2.5 and 0.4 (one episode without a gait is left out).
  scores.measured[scores_lib.Need(ours[0], 'flat')] = seed(
    gait(1.25, 0.1, 0.02), gait(1.25, 0.3, 0.04)
  )
  scores.measured[scores_lib.Need(ours[1], 'flat')] = seed(
    gait(2.5, 0.4, 0.06), None
  )
  row = paper_lib.fig5_gait(scores, 'ours', ours, 'flat')
  assert (row['method'], row['task'], row['seeds']) == ('ours', 'flat', 2)
  assert set(row) - {'method', 'task', 'seeds'} == set(
    paper_lib.FIG5_GAIT_MEASURES
  )
  assert row['dominant_frequency_hz']['mean'] == pytest.approx(1.875)
  assert row['airborne_fraction']['mean'] == pytest.approx(0.3)
  assert row['airborne_fraction']['std_over_seeds'] == pytest.approx(
    np.std([0.2, 0.4], ddof=1)
  )
  assert row['foot_slip_m']['mean'] == pytest.approx(0.045)  # (0.03 + 0.06) / 2

  # The table: one row a method and scene; a mean even where most fell.
  fell = _outcome('fall down', seeds=1, falls=8, episodes=10) | {'mean': 2.0}
  data = {
    'end_points': [],
    'baseline': {'method': 'pure_bezier', 'by_task': {}},
    'gait': [
      {'method': 'pure_bezier', 'task': 'flat', 'seeds': 1}
      | {
        m: _outcome(1.25, std=None, seeds=1)
        for m in paper_lib.FIG5_GAIT_MEASURES
      },
      row,
      {'method': 'mystery', 'task': 'logs', 'seeds': 1}
      | {m: fell for m in paper_lib.FIG5_GAIT_MEASURES},
    ],
  }
  text = tables.fig5_gait(data)
  assert text.startswith('How each walks, on the same test episodes')
  assert text.splitlines()[-5:] == [
    '| scene | method | seeds | gait cycle (Hz) | no foot down (%) | '
    'peak joint speed / limit | foot slip (cm) | mean power (W) | '
    'cost of transport |',
    '| --- | --- | --- | --- | --- | --- | --- | --- | --- |',
    '| flat | Pure Bezier | 1 | 1.25 | 125 | 1.25 | 125.0 | 1.25 | 1.25 |',
    f'| flat | {OURS} | 2 | 1.88 ± 0.88 | 30 ± 14 | 1.20 ± 0.00 | '
    '4.5 ± 2.1 | 1.50 ± 0.00 | 2.00 ± 0.00 |',
    '| logs | mystery | 1 | 2.00 | 200 | 2.00 | 200.0 | 2.00 | 2.00 |',
  ]
  # Below the end points; results from before it have no gait table.
  assert tables.fig5(data).endswith(text)
  assert tables.fig5_gait({'end_points': []}) == ''


def test_table4_by_hand():
  def row(trained, tested, label, paper):
    return {
      'trained_on': trained,
      'tested_on': tested,
      'paper': paper,
      **_outcome(label),
    }

  data = {
    'rows': [
      row('flat', 'flat', 1.5, 2.637),
      row('flat', 'planks', 0.5, None),
      row('random', 'planks', 1.25, 1.1),
      row('random', 'flat', 1.75, 2.0),
    ]
  }
  # Columns in the order the scenes first appear; the paper's in brackets
  # with 3 digits, '-' where it has none.
  assert tables.table4(data) == (
    "Table IV: ours, final advance (m) on each scene; the paper's in "
    'brackets.\n\n'
    '|  | tested on flat | tested on planks |\n'
    '| --- | --- | --- |\n'
    '| trained on flat | 1.500 ± 0.100 [2.637] | 0.500 ± 0.100 [-] |\n'
    '| trained on random | 1.750 ± 0.100 [2.000] | 1.250 ± 0.100 [1.100] |'
  )


def _ours_on_planks():
  """A Table V row: ours on planks, with its clearance."""
  return {
    'tested_on': 'planks',
    'method': 'ours',
    'max_advance': _outcome(1.2),
    'paper_max_advance': 1.344,
    'max_obstacle_clearance': _outcome(0.0312, std=0.0041),
    'paper_max_clearance': 2.5,
  }


def test_table5_by_hand():
  data = {
    'rows': [
      _ours_on_planks(),
      {
        'tested_on': 'planks',
        'method': 'rahme',
        'max_advance': _outcome(0.9, falls=4),
        'paper_max_advance': 1.116,
        'max_obstacle_clearance': None,
        'paper_max_clearance': None,
      },
    ]
  }
  # Clearance 0.0312 m -> 3.1 cm, 0.0041 m -> 0.4 cm; the paper's stay
  # as they are, with 3 digits.
  assert tables.table5(data) == (
    "Table V: trained on random; the paper's in brackets (its clearance "
    'has no stated unit).\n\n'
    f'| scene | max advance (m), {OURS} | max advance (m), {RAHME} | '
    f'max clearance (cm), {OURS} | max clearance (cm), {RAHME} |\n'
    '| --- | --- | --- | --- | --- |\n'
    '| planks | 1.200 ± 0.100 [1.344] | 0.900 ± 0.100 (4/30 fell) [1.116] | '
    '3.1 ± 0.4 [2.500] | - [-] |'
  )


def test_table6_by_hand():
  def row(trained, method, offset, x, y, z):
    out = {'trained_on': trained, 'method': method}
    for measure, value, paper in (
      ('max_lateral_offset', offset, 0.181),
      ('accelerometer_std_x', x, 7.5),
      ('accelerometer_std_y', y, None),
      ('accelerometer_std_z', z, 9.0),
    ):
      out[measure] = _outcome(value)
      out['paper_' + measure] = paper
    return out

  data = {
    'rows': [
      row('flat', 'ours', 0.2, 8.0, 5.0, 9.5),
      row('random', 'rahme', 0.3, 7.0, 6.0, 'deviation'),
    ]
  }
  assert tables.table6(data) == (
    "Table VI: stability on flat (m; m/s^2); the paper's in brackets.\n\n"
    f'| on flat | {OURS}, trained on flat | {RAHME}, trained on random |\n'
    '| --- | --- | --- |\n'
    '| max lateral offset | 0.200 ± 0.100 [0.181] | 0.300 ± 0.100 [0.181] |\n'
    '| accelerometer std x | 8.000 ± 0.100 [7.500] | 7.000 ± 0.100 [7.500] |\n'
    '| accelerometer std y | 5.000 ± 0.100 [-] | 6.000 ± 0.100 [-] |\n'
    '| accelerometer std z | 9.500 ± 0.100 [9.000] | deviation (0/30) '
    '[9.000] |'
  )


_PPO_HEADER = (
  '| method | trained and tested on | final advance (m) | steps a run | '
  'wall time a run | steps/s |\n'
  '| --- | --- | --- | --- | --- | --- |\n'
)


def _ppo_cells():
  return [
    {
      'method': 'ours',
      'task': 'flat',
      'test_advance': _outcome(1.5),
      'steps_per_run': 2_500_000.0,
      'wall_time_s_per_run': 58.2,
      'steps_per_second': 42955.3,
    },
    {
      'method': 'ppo_end',
      'task': 'random',
      'test_advance': _outcome(0.25, std=0.05, deviations=1),
      'steps_per_run': 1_235_001.0,
      'wall_time_s_per_run': 7200.0,
      'steps_per_second': 171.4,
    },
  ]


def test_ppo_at_equal_steps_by_hand():
  # 2.5e6 steps -> 2.50 M, 58.2 s -> 58 s, 42955.3/s -> 42,955; 1235001
  # steps -> 1.24 M (just over the half: the unit is 1e6 exactly), 7200 s
  # -> 2.0 h, 171.4/s -> 171. No protocol: equal steps.
  rows = (
    f'| {OURS} | flat | 1.500 ± 0.100 | 2.50 M | 58 s | 42,955 |\n'
    '| PPO-end | random | 0.250 ± 0.050 (1/30 deviated) | 1.24 M | 2.0 h | '
    '171 |'
  )
  caption = (
    'PPO against ours at equal environment steps: final advance (m) of '
    "each run's policy (ARS: the validation-best; PPO: the last) on test "
    'episodes of the scene it trained on, and the cost of a run (PPO in '
    "one process; ARS with the runner's serial backend, one core).\n\n"
  )
  assert tables.ppo({'cells': _ppo_cells()}) == caption + _PPO_HEADER + rows
  at_steps = {'cells': _ppo_cells(), 'protocol': {'ppo_episodes': None}}
  assert tables.ppo(at_steps) == caption + _PPO_HEADER + rows


def test_ppo_at_the_paper_s_budgets():
  data = {
    'cells': _ppo_cells()[:1],
    'protocol': {'ppo_episodes': 200, 'num_epochs': 500},
  }
  assert tables.ppo(data) == (
    'PPO (200 episodes a run) against ours (ARS, 500 epochs a run): final '
    "advance (m) of each run's policy (ARS: the validation-best; PPO: the "
    'last) on test episodes of the scene it trained on, and the cost of a '
    'run as it was trained (PPO in one process; ARS on the workers of its '
    'run).\n\n'
    + _PPO_HEADER
    + f'| {OURS} | flat | 1.500 ± 0.100 | 2.50 M | 58 s | 42,955 |'
  )


def test_ppo_names_its_resumed_runs():
  # A resumed PPO run is not bit for bit an unbroken one: the table says
  # which, and after which updates; runs never resumed are not named.
  runs = [
    {'run': 'ppo_end/flat/seed_0', 'resumed_after_updates': [27, 140]},
    {'run': 'ppo_end/flat/seed_1'},
    {'run': 'ours/flat/seed_0', 'resumed_after_updates': []},
  ]
  data = {'cells': _ppo_cells()[:1], 'runs': runs}
  assert tables.ppo(data).endswith(
    f'| {OURS} | flat | 1.500 ± 0.100 | 2.50 M | 58 s | 42,955 |\n\n'
    'Resumed PPO runs (not bit for bit an unbroken run; docs/ppo.md): '
    'ppo_end/flat/seed_0 after updates 27, 140.'
  )
  assert tables.ppo({'cells': _ppo_cells()[:1], 'runs': runs[1:]}).endswith(
    '| 42,955 |'
  )


def test_ablation_by_hand():
  def row(factor, method, reading, random, flat, gait):
    out = {
      'factor': factor,
      'method': method,
      'reading': reading,
      'advance_random': random,
      'advance_flat': flat,
    }
    for key, value in zip(
      ('peak_speed_ratio', 'airborne_fraction', 'foot_slip_m'), gait
    ):
      out[key] = None if value is None else _outcome(value)
    out['cost_of_transport'] = _outcome(3.456)
    return out

  data = {
    # The JSON's keys are sorted; the tables follow the study's order
    # (range convention before continuity), then factors it does not know.
    'factors': {
      'aardvark': 'x.y',
      'continuity': 'controller_config.continuity',
      'range convention': 'controller_config.convention',
    },
    'rows': [
      row(
        'continuity',
        'ours',
        'C1',
        _outcome(1.234, std=0.056),
        _outcome(1.5),
        (1.3566, 0.0829, 0.0613),
      ),
      row(
        'range convention',
        'rahme',
        'authors',
        _outcome('fall down', falls=16),
        _outcome(0.5),
        (None, None, None),
      ),
      row(
        'aardvark',
        'ours_k_0.04',
        'k',
        _outcome(0.8, std=0.0, seeds=1),
        _outcome(0.9, deviations=2),
        (1.0, 0.5, 0.0),
      ),
    ],
  }
  # Advance with 2 digits; peak speed 2 digits, no foot down in % with 0
  # (8.29 -> 8), slip in cm with 1 (6.13 -> 6.1), cost of transport 2.
  header = (
    '| run | reading | advance on random (m) | advance on flat (m) | '
    'peak joint speed / limit | no foot down (%) | foot slip (cm) | cost of '
    'transport |\n'
    '| --- | --- | --- | --- | --- | --- | --- | --- |\n'
  )
  assert tables.ablation(data) == (
    "Ablation, trained on 'random': final advance on the test episodes of "
    'each scene (mean ± std over seeds; falls and deviations counted), and '
    "the gait on the 'random' test episodes. `ours` and `rahme` are the "
    'baselines in every table.\n\n'
    '**range convention** (`controller_config.convention`)\n\n'
    + header
    + '| `rahme` | authors | fall down (16/30) | 0.50 ± 0.10 | - | - | - | '
    '3.46 |\n\n'
    '**continuity** (`controller_config.continuity`)\n\n'
    + header
    + '| `ours` | C1 | 1.23 ± 0.06 | 1.50 ± 0.10 | 1.36 | 8 | 6.1 | 3.46 |'
    '\n\n'
    '**aardvark** (`x.y`)\n\n'
    + header
    + '| `ours_k_0.04` | k | 0.80 | 0.90 ± 0.10 (2/30 deviated) | 1.00 | 50 | '
    '0.0 | 3.46 |'
  )


def test_ablation_tests_only_the_scenes_it_has():
  data = {
    'factors': {'continuity': 'c'},
    'rows': [
      {
        'factor': 'continuity',
        'method': 'ours',
        'reading': 'C1',
        'advance_planks': _outcome(1.0),
        'peak_speed_ratio': None,
        'airborne_fraction': None,
        'foot_slip_m': None,
        'cost_of_transport': None,
      }
    ],
  }
  assert tables.ablation(data).endswith(
    '**continuity** (`c`)\n\n'
    '| run | reading | advance on planks (m) | peak joint speed / limit | '
    'no foot down (%) | foot slip (cm) | cost of transport |\n'
    '| --- | --- | --- | --- | --- | --- | --- |\n'
    '| `ours` | C1 | 1.00 ± 0.10 | - | - | - | - |'
  )


def test_fig6_and_fig7_summaries_by_hand():
  rows = [
    {
      'method': 'pure_bezier',
      'run': None,
      'advance_distance': 0.3207,
      'fell': False,
      'front_left_max_clearance': 0.0313,
    },
    {
      'method': 'ours',
      'run': 'ours/planks/seed_1',
      'advance_distance': 1.2346,
      'fell': True,
      'front_left_max_clearance': None,
    },
  ]
  # A fixed policy has no run; clearance 0.0313 m -> 3.1 cm.
  assert tables.fig6({'rows': rows}) == (
    'Fig. 6: planks, test episode 0.\n\n'
    '| method | run (best validation seed) | advance (m) | fell |\n'
    '| --- | --- | --- | --- |\n'
    '| Pure Bezier | (fixed) | 0.321 | False |\n'
    f'| {OURS} | ours/planks/seed_1 | 1.235 | True |'
  )
  assert tables.fig7({'summary': rows}) == (
    'Fig. 7: planks, test episode 0.\n\n'
    '| method | run (best validation seed) | advance (m) | fell | '
    'front-left max clearance (cm) |\n'
    '| --- | --- | --- | --- | --- |\n'
    '| Pure Bezier | (fixed) | 0.321 | False | 3.1 |\n'
    f'| {OURS} | ours/planks/seed_1 | 1.235 | True | - |'
  )


def test_methods_without_a_label_keep_their_names():
  # Names not in methods.METHODS stand as they are, in every table.
  fig5 = tables.fig5(
    {
      'end_points': [],
      'baseline': {'method': 'base_x', 'by_task': {}},
    }
  )
  assert fig5.endswith('| method |\n| --- |\n| base_x |')
  table5 = tables.table5(
    {
      'rows': [
        {
          'tested_on': 'flat',
          'method': 'new_y',
          'max_advance': None,
          'paper_max_advance': None,
          'max_obstacle_clearance': None,
          'paper_max_clearance': None,
        }
      ]
    }
  )
  assert '| scene | max advance (m), new_y | max clearance (cm), new_y |' in (
    table5
  )
  ppo = tables.ppo(
    {
      'cells': [
        {
          'method': 'new_y',
          'task': 'flat',
          'test_advance': None,
          'steps_per_run': 1e6,
          'wall_time_s_per_run': 1.0,
          'steps_per_second': 1.0,
        }
      ]
    }
  )
  assert ppo.endswith('| new_y | flat | - | 1.00 M | 1 s | 1 |')
  fig6 = tables.fig6(
    {
      'rows': [
        {'method': 'new_y', 'run': 'r', 'advance_distance': 1.0, 'fell': 0}
      ]
    }
  )
  assert fig6.endswith('| new_y | r | 1.000 | 0 |')


def test_table6_columns_of_one_method_trained_twice():
  # Two columns of 'ours' and one of 'new_y' trained on flat: each column
  # takes the row of its own (trained on, method).
  def row(trained, method, value):
    out = {'trained_on': trained, 'method': method}
    for measure in (
      'max_lateral_offset',
      'accelerometer_std_x',
      'accelerometer_std_y',
      'accelerometer_std_z',
    ):
      out[measure] = _outcome(value, std=None)
      out['paper_' + measure] = None
    return out

  text = tables.table6(
    {
      'rows': [
        row('flat', 'ours', 1.0),
        row('random', 'ours', 2.0),
        row('flat', 'new_y', 3.0),
      ]
    }
  )
  assert (
    f'| on flat | {OURS}, trained on flat | {OURS}, trained on random | '
    'new_y, trained on flat |\n'
  ) in text
  assert text.endswith(
    '| accelerometer std z | 1.000 [-] | 2.000 [-] | 3.000 [-] |'
  )


def _write(root, experiment, data):
  folder = root / 'tiny' / experiment
  folder.mkdir(parents=True)
  data = {'command': f'make {experiment}', 'protocol': _PROTOCOL, **data}
  (folder / f'{experiment}.json').write_text(json.dumps(data))


def _table6_row():
  out = {'trained_on': 'flat', 'method': 'ours'}
  for measure, value in (
    ('max_lateral_offset', 0.2),
    ('accelerometer_std_x', 8.0),
    ('accelerometer_std_y', 5.0),
    ('accelerometer_std_z', 9.5),
  ):
    out[measure] = _outcome(value)
    out['paper_' + measure] = value + 1.0
  return out


def test_paper_vs_ours_by_hand(tmp_path):
  assert tables.paper_vs_ours(str(tmp_path), 'tiny') == (
    "_No results of protocol 'tiny' yet._"
  )
  _write(
    tmp_path,
    'table4',
    {
      'rows': [
        {
          'trained_on': 'flat',
          'tested_on': 'planks',
          'paper': 2.5,
          **_outcome(1.5),
        }
      ],
      'runs': [{'run': 'ours/flat/seed_0', 'twin_fingerprint': 'twin-b'}],
    },
  )
  _write(
    tmp_path,
    'table5',
    {
      # Regenerated on another twin than Table IV: the caption says so.
      'runs': [
        {'run': 'ours/random/seed_0', 'twin_fingerprint': 'twin-a'},
        {'run': 'rahme/random/seed_0', 'twin_fingerprint': 'twin-a'},
      ],
      'rows': [
        _ours_on_planks(),
        {
          'tested_on': 'random',
          'method': 'rahme',
          'max_advance': _outcome(0.9),
          'paper_max_advance': 1.116,
          'max_obstacle_clearance': None,  # No row for it.
          'paper_max_clearance': None,
        },
      ],
    },
  )
  _write(tmp_path, 'table6', {'rows': [_table6_row()]})
  assert tables.paper_vs_ours(str(tmp_path), 'tiny') == (
    "_The paper's numbers beside ours, from `make table4`, `make table5`, "
    f'`make table6`; {_SUMMARY}. Twins (mixed): `twin-a`, `twin-b`._\n\n'
    '| table, case | measure | paper | ours |\n'
    '| --- | --- | --- | --- |\n'
    '| IV: trained flat, tested planks | final advance (m) | 2.500 | '
    '1.500 ± 0.100 |\n'
    '| V: ours, tested planks | max advance (m) | 1.344 | 1.200 ± 0.100 |\n'
    '| V: ours, tested planks | max clearance (ours cm, paper unit '
    'unstated) | 2.500 | 3.1 ± 0.4 |\n'
    '| V: rahme, tested random | max advance (m) | 1.116 | 0.900 ± 0.100 |\n'
    '| VI: ours, trained flat | max lateral offset | 1.200 | 0.200 ± 0.100 |\n'
    '| VI: ours, trained flat | accelerometer std x | 9.000 | 8.000 ± 0.100 |'
    '\n'
    '| VI: ours, trained flat | accelerometer std y | 6.000 | 5.000 ± 0.100 |'
    '\n'
    '| VI: ours, trained flat | accelerometer std z | 10.500 | 9.500 ± 0.100 |'
  )


def test_paper_vs_ours_of_table6_alone(tmp_path):
  # The caption names the files found, and the protocol of the first.
  _write(tmp_path, 'table6', {'rows': [_table6_row()]})
  text = tables.paper_vs_ours(str(tmp_path), 'tiny')
  assert text.startswith(
    "_The paper's numbers beside ours, from `make table6`; "
    f'{_SUMMARY}. Twin: no runs._\n\n| table, case | measure | paper | ours |\n'
  )
  assert text.endswith(
    '| VI: ours, trained flat | accelerometer std z | 10.500 | 9.500 ± 0.100 |'
  )


# --------------------------------------------------------- results page --
def test_render_each_kind_of_block(tmp_path):
  root = str(tmp_path)
  assert results_page.render(root, 'tiny/table4') == (
    '_Not run yet: `python -m rat_suite.scripts.reproduce '
    '--experiment=table4 --protocol=tiny --workdir=runs/reproduce`._'
  )
  assert results_page.render(root, 'paper_report/report') == (
    '_No report yet: `python -m rat_suite.scripts.campaign --report '
    '--report_dir=results/paper_report`._'
  )
  (tmp_path / 'paper_report').mkdir()
  (tmp_path / 'paper_report' / 'summary.md').write_text('# Report\n\nok\n\n')
  assert results_page.render(root, 'paper_report/report') == '# Report\n\nok'
  assert results_page.render(root, 'tiny/paper_vs_ours') == (
    "_No results of protocol 'tiny' yet._"
  )
  row = {'trained_on': 'flat', 'tested_on': 'flat', 'paper': 2.5}
  _write(tmp_path, 'table4', {'rows': [{**row, **_outcome(1.5)}]})
  figure = tmp_path / 'tiny' / 'table4' / 'table4.png'
  table = tables.table4(tables.load(root, 'tiny', 'table4'))
  caption = tables.caption(tables.load(root, 'tiny', 'table4'))
  assert results_page.render(root, 'tiny/table4') == (
    f'{table}\n\n{caption} Figure: `{figure}`.'
  )
  assert table.endswith('| trained on flat | 1.500 ± 0.100 [2.500] |')


def test_a_report_loses_its_trailing_newlines_only(tmp_path):
  (tmp_path / 'r').mkdir()
  summary = tmp_path / 'r' / 'summary.md'
  # Two trailing spaces are a Markdown line break: kept.
  summary.write_text('# Report\n\nline  \n\n')
  assert results_page.render(str(tmp_path), 'r/report') == '# Report\n\nline  '
  summary.write_text('See Table IX\n')
  assert results_page.render(str(tmp_path), 'r/report') == 'See Table IX'


def test_an_unknown_block_names_the_known_ones():
  with pytest.raises(ValueError) as error:
    results_page.render('results', 'tiny/table9')
  message = str(error.value)
  assert message.startswith(
    "Unknown results block 'tiny/table9'; experiments: "
  )
  assert message.endswith(', paper_vs_ours, report, headline.')
  assert re.search(r'experiments: fig5, .*table4, ', message)


def test_a_block_name_is_one_protocol_and_one_experiment(tmp_path):
  # 'a/b/table4' is protocol 'a' and experiment 'b/table4', unknown: not
  # protocol 'a/b', whose folder a page could not name.
  (tmp_path / 'a' / 'b' / 'table4').mkdir(parents=True)
  with pytest.raises(ValueError) as error:
    results_page.render(str(tmp_path), 'a/b/table4')
  assert str(error.value).startswith("Unknown results block 'a/b/table4'")


def test_fill_blocks_rewrites_between_the_comments(tmp_path):
  text = (
    'Intro.\n'
    '<!-- results:tiny/table4 -->\nstale\nlines\n<!-- /results:tiny/table4 -->\n'
    'Between.\n'
    '<!-- results:tiny/paper_vs_ours -->\n<!-- /results:tiny/paper_vs_ours -->'
    '\nEnd.\n'
  )
  new, names = results_page.fill_blocks(text, str(tmp_path))
  assert names == ['tiny/table4', 'tiny/paper_vs_ours']
  assert new == (
    'Intro.\n'
    '<!-- results:tiny/table4 -->\n'
    '_Not run yet: `python -m rat_suite.scripts.reproduce '
    '--experiment=table4 --protocol=tiny --workdir=runs/reproduce`._\n'
    '<!-- /results:tiny/table4 -->\n'
    'Between.\n'
    '<!-- results:tiny/paper_vs_ours -->\n'
    "_No results of protocol 'tiny' yet._\n"
    '<!-- /results:tiny/paper_vs_ours -->\n'
    'End.\n'
  )
  # A block that does not close is left as it is.
  assert results_page.fill_blocks('<!-- results:a/b -->\nx\n', 'r') == (
    '<!-- results:a/b -->\nx\n',
    [],
  )
