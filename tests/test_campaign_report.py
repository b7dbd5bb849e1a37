"""The campaign's report: verdicts by hand, and a report on tiny runs, some
finished and some not, that pools the finished ones only."""

import dataclasses
import json
import math
import os
import pathlib

import numpy as np
import pytest
import test_reproduce

from rat_suite import evaluation
from rat_suite import training
from rat_suite.experiments import campaign_report
from rat_suite.experiments import claims
from rat_suite.experiments import measure
from rat_suite.experiments import methods
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import report_text
from rat_suite.experiments import results_page
from rat_suite.experiments import runs
from rat_suite.experiments import verdicts

# The runner tests' tiny protocol: 2 epochs, seeds 0 and 1, 30-step episodes.
TINY = test_reproduce.TINY
SERIAL = methods.Execution(backend='serial')
RULE = verdicts.Rule(seeds=2)


# ------------------------------------------------------------ verdicts --
def test_spread_by_hand():
  s = verdicts.spread([1.0, 2.0, 4.0])
  # Mean 7/3; deviations -4/3, -1/3, 5/3; squares sum 42/9; / 2 = 7/3.
  assert s['n'] == 3 and s['mean'] == pytest.approx(7 / 3)
  assert s['std'] == pytest.approx(math.sqrt(7 / 3))
  assert (s['min'], s['max']) == (1.0, 4.0)
  assert verdicts.spread([2.0])['std'] is None
  assert verdicts.spread([])['mean'] is None


# Student's t quantiles at 0.95 (one-sided), from a printed table.
T95 = {1: 6.3138, 2: 2.9200, 4: 2.1318}


def test_welch_dof_by_hand():
  # Equal spreads, 3 and 3 seeds: 4 degrees of freedom.
  assert verdicts.welch_dof(0.1, 3, 0.1, 3) == pytest.approx(4.0)
  # Std 0.1 and 0.3, 3 seeds each: v = 1/300 and 9/300;
  # (10/300)^2 / ((1/300)^2 / 2 + (9/300)^2 / 2) = 100 / 41 = 2.439.
  assert verdicts.welch_dof(0.1, 3, 0.3, 3) == pytest.approx(100 / 41)
  # One side without spread: the other side's n - 1.
  assert verdicts.welch_dof(0.0, 3, 0.2, 4) == pytest.approx(3.0)
  assert verdicts.welch_dof(0.0, 3, 0.0, 4) == 2.0  # No spread at all.
  assert verdicts.welch_dof(0.1, 3) == 2.0  # A fixed reference.
  for dof, t in T95.items():
    assert verdicts.Rule().multiple(dof) == pytest.approx(t, abs=1e-4)
  assert verdicts.Rule(margin=2.0).multiple(1.0) == 2.0


def test_ahead_confirmed_by_hand():
  # Ours 1.3, 1.4, 1.5 (std 0.1); theirs 1.0, 1.1, 1.2 (std 0.1): d = 0.3,
  # se = sqrt(0.01 / 3 + 0.01 / 3) = 0.0816 at 4 degrees of freedom:
  # threshold 2.1318 se = 0.174 < 0.3.
  v = verdicts.ahead([1.3, 1.4, 1.5], [1.0, 1.1, 1.2])
  assert v['verdict'] == verdicts.CONFIRMED and v['text'] == 'confirmed'
  assert v['difference'] == pytest.approx(0.3)
  assert v['standard_error'] == pytest.approx(math.sqrt(0.02 / 3))
  assert v['degrees_of_freedom'] == pytest.approx(4.0)
  assert v['threshold'] == pytest.approx(T95[4] * math.sqrt(0.02 / 3), 1e-4)
  assert v['ours']['mean'] == pytest.approx(1.4)


def test_ahead_not_separable_by_hand():
  # d = 0.15 < 0.174: within the seeds' spread.
  v = verdicts.ahead([1.15, 1.25, 1.35], [1.0, 1.1, 1.2])
  assert v['verdict'] == verdicts.NOT_SEPARABLE
  assert v['text'] == 'not separable by 3 seeds'
  # A margin of 1 se (0.0816) separates it.
  loose = verdicts.ahead(
    [1.15, 1.25, 1.35], [1.0, 1.1, 1.2], rule=verdicts.Rule(margin=1.0)
  )
  assert loose['verdict'] == verdicts.CONFIRMED
  # ...but not with a minimum difference of 0.2 m.
  small = verdicts.ahead(
    [1.15, 1.25, 1.35],
    [1.0, 1.1, 1.2],
    rule=verdicts.Rule(margin=1.0, min_difference=0.2),
  )
  assert small['verdict'] == verdicts.NOT_SEPARABLE


def test_ahead_refuted_by_hand_and_lower_is_better():
  v = verdicts.ahead([1.0, 1.1, 1.2], [1.3, 1.4, 1.5])
  assert v['verdict'] == verdicts.REFUTED
  assert v['difference'] == pytest.approx(-0.3)
  # Lower is better (accelerometer std): ours 6, 6.1, 6.2 against 8, 8.1,
  # 8.2 is confirmed, d = 8.1 - 6.1 = 2.
  calm = verdicts.ahead(
    [6.0, 6.1, 6.2], [8.0, 8.1, 8.2], higher_is_better=False
  )
  assert calm['verdict'] == verdicts.CONFIRMED
  assert calm['difference'] == pytest.approx(2.0)


def test_ahead_pending_and_degenerate_spreads():
  v = verdicts.ahead([1.5], [])
  assert v['verdict'] == verdicts.PENDING
  assert v['text'] == 'pending (0 of 3 seeds)'
  assert v['difference'] is None and v['ours']['mean'] == 1.5
  two = verdicts.ahead([1.5, 1.6], [1.0, 1.1, 1.2])
  assert two['text'] == 'pending (2 of 3 seeds)'
  assert two['difference'] == pytest.approx(0.45)  # Shown, not judged.
  # Identical seeds: no spread, any difference separates, none does not.
  assert verdicts.ahead([1.0] * 3, [0.9] * 3)['verdict'] == verdicts.CONFIRMED
  assert verdicts.ahead([1.0] * 3, [1.0] * 3)['verdict'] == (
    verdicts.NOT_SEPARABLE
  )
  with pytest.raises(ValueError, match='at least 2'):
    verdicts.Rule(seeds=1)
  with pytest.raises(ValueError, match='>= 0'):
    verdicts.Rule(margin=-1.0)
  with pytest.raises(ValueError, match='between 0.5 and 1, got 0.3'):
    verdicts.Rule(confidence=0.3)
  with pytest.raises(ValueError, match='min_difference must be >= 0'):
    verdicts.Rule(min_difference=-0.1)


def test_ahead_of_a_fixed_reference_by_hand():
  # Ours 1.3, 1.4, 1.5 (std 0.1) against a gait's fixed 1.2: d = 0.2,
  # se = 0.1 / sqrt(3) = 0.0577 at 2 degrees of freedom: threshold
  # 2.92 se = 0.169 < 0.2: confirmed; against two seeds' spread as well
  # (`ahead`, se 0.0816 at 4 df: 0.174) d = 0.15 would not be.
  v = verdicts.ahead_of_reference([1.3, 1.4, 1.5], 1.2)
  assert v['verdict'] == verdicts.CONFIRMED
  assert v['difference'] == pytest.approx(0.2)
  assert v['standard_error'] == pytest.approx(0.1 / math.sqrt(3))
  assert v['degrees_of_freedom'] == 2.0
  assert v['threshold'] == pytest.approx(T95[2] * 0.1 / math.sqrt(3), 1e-4)
  assert v['theirs']['n'] == 1 and v['theirs']['mean'] == 1.2
  assert verdicts.ahead([1.3, 1.4, 1.5], [1.15, 1.25, 1.35])['verdict'] == (
    verdicts.NOT_SEPARABLE
  )
  # d = 0.15 < 0.169: not separable at 2 df, though above 2 se (0.115);
  # ours below by 0.3: refuted.
  assert verdicts.ahead_of_reference([1.3, 1.4, 1.5], 1.25)['verdict'] == (
    verdicts.NOT_SEPARABLE
  )
  assert verdicts.ahead_of_reference(
    [1.3, 1.4, 1.5], 1.25, rule=verdicts.Rule(margin=2.0)
  )['verdict'] == (verdicts.CONFIRMED)
  assert verdicts.ahead_of_reference([1.3, 1.4, 1.5], 1.7)['verdict'] == (
    verdicts.REFUTED
  )
  # Lower is better: ours 6, 6.1, 6.2 against 7 is d = +0.9.
  calm = verdicts.ahead_of_reference([6.0, 6.1, 6.2], 7.0, False)
  assert calm['difference'] == pytest.approx(0.9)
  # Only ours needs the rule's seeds.
  two = verdicts.ahead_of_reference([1.3, 1.4], 1.0)
  assert two['text'] == 'pending (2 of 3 seeds)'
  assert verdicts.ahead_of_reference([1.3, 1.4], 1.0, rule=RULE)['verdict'] == (
    verdicts.CONFIRMED
  )


def test_the_claims_use_campaign_runs_and_the_paper_s_numbers():
  specs = set(campaign_report.campaign_specs((0, 1, 2)))
  for claim in claims.CLAIMS:
    assert not claim.ours.fixed
    for side in (claim.ours, claim.theirs):
      if side.fixed:  # Nothing to train: a fixed policy, no run.
        assert methods.get(side.method).trainer is None
        continue
      assert runs.RunSpec(side.method, side.trained_on, 0) in specs
  for table in campaign_report.TABLES:
    assert set(table.specs((0, 1, 2))) <= specs, table.name
  groups = {c.group for c in claims.CLAIMS}
  assert groups == {
    claims.RAHME_RANDOM,
    claims.RAHME_FLAT,
    claims.RAHME_OBSTACLES,
    claims.PPO,
    claims.TRANSFER,
    claims.STABILITY,
    claims.IN_SCENE,
    claims.BEZIER,
    claims.FIG5,
  }
  # Fig. 5: ours against each of five methods on each of four scenes, each
  # trained and tested there, beside Table IV's diagonal.
  fig5 = [
    (c.ours.describe(), c.theirs.method, c.paper)
    for c in claims.CLAIMS
    if c.group == claims.FIG5
  ]
  assert len(fig5) == 20
  assert fig5[0] == (
    'Ours (ARS + Bezier) (flat -> flat)',
    'rahme',
    (2.637, None),
  )
  assert fig5[-1] == (
    'Ours (ARS + Bezier) (logs -> logs)',
    'ppo_pos',
    (1.932, None),
  )
  # Table IV: each scene's diagonal against the three trained elsewhere.
  in_scene = [
    (c.ours.trained_on, c.theirs.trained_on, c.ours.tested_on, c.paper)
    for c in claims.CLAIMS
    if c.group == claims.IN_SCENE
  ]
  assert len(in_scene) == 12
  assert all(o == t for o, _, t, _ in in_scene)
  assert ('logs', 'flat', 'logs', (1.932, 'fall down')) in in_scene
  assert ('flat', 'hills', 'flat', (2.637, 0.882)) in in_scene
  bezier = [
    (c.ours.describe(), c.theirs.describe())
    for c in claims.CLAIMS
    if c.group == claims.BEZIER
  ]
  assert bezier[-1] == (
    'Ours (ARS + Bezier) (logs -> logs)',
    'Pure Bezier (untrained, on flat)',
  )
  assert len(bezier) == 4
  (random,) = [c for c in claims.CLAIMS if c.group == claims.RAHME_RANDOM]
  assert random.paper == (1.344, 1.116) and random.measure == 'max_advance'
  obstacles = [
    (c.measure, c.ours.tested_on, c.paper, c.higher_is_better)
    for c in claims.CLAIMS
    if c.group == claims.RAHME_OBSTACLES
  ]
  # Where the paper has ours ahead (not logs: Rahme et al. 0.844 m there),
  # and Rahme et al.'s fall on the hills.
  assert obstacles == [
    ('max_advance', 'planks', (0.7291, 0.5545), True),
    ('max_advance', 'hills', (0.8852, 'fall down'), True),
    ('fell', 'hills', (None, 'fall down'), False),
  ]
  stability = [c for c in claims.CLAIMS if c.group == claims.STABILITY]
  assert len(stability) == 8 and not any(c.higher_is_better for c in stability)
  assert stability[0].paper == (0.181, 0.252)  # Trained on flat, offset.


def test_runs_text_groups_seeds():
  specs = [runs.RunSpec('ours', 'flat', s) for s in (0, 1, 2)]
  specs.append(runs.RunSpec('rahme', 'random', 2))
  assert report_text.runs_text(specs) == (
    'ours/flat/seed_{0,1,2}, rahme/random/seed_2'
  )


def test_a_run_counts_when_all_epochs_are_done_and_its_lock_is_free():
  spec = runs.RunSpec('ours', 'flat', 0)
  assert runs.RunStatus(spec, 500, 500).finished
  assert not runs.RunStatus(spec, 499, 500).finished
  held = runs.RunStatus(spec, 500, 500, trained_by=123)
  assert not held.finished
  assert held.describe() == 'ours/flat/seed_0 (500/500 epochs, in training)'
  assert runs.RunStatus(spec, 0, 500).describe() == (
    'ours/flat/seed_0 (not started)'
  )
  # Started: epochs done, or a runner holding it before its first epoch.
  assert not runs.RunStatus(spec, 0, 500).started
  assert runs.RunStatus(spec, 0, 500, trained_by=7).started
  assert runs.RunStatus(spec, 3, 500).started


def test_the_report_command_names_the_rule_where_it_is_not_the_default():
  protocol = protocol_lib.get('paper')
  plain = (
    'python -m rat_suite.scripts.campaign --workdir=w --protocol=paper '
    '--report --report_dir=r'
  )
  assert campaign_report.command('w', protocol, 'r') == plain
  assert campaign_report.command('w', protocol, 'r', verdicts.Rule()) == plain
  rule = verdicts.Rule(confidence=0.9, margin=2.0, min_difference=0.05)
  assert campaign_report.command('w', protocol, 'r', rule) == (
    plain + ' --verdict_confidence=0.9 --verdict_margin=2 '
    '--verdict_min_difference=0.05'
  )


# ------------------------------------------- a report on tiny runs --
def _train(root, spec, epochs=None):
  method = methods.get(spec.method)
  config = method.trainer.config(spec, TINY, SERIAL)
  training.train(
    config,
    runs.run_dir(root, spec),
    log=lambda _: None,
    max_epochs_this_call=epochs,
  )


def _files(folder):
  return {
    p.relative_to(folder).as_posix(): p.stat().st_mtime_ns
    for p in pathlib.Path(folder).rglob('*')
    if p.is_file()
  }


@pytest.fixture(scope='module')
def tiny_report(tmp_path_factory):
  """Ours and Rahme et al. on 'random', both seeds, finished; ours on flat
  seed 0 finished, seed 1 cut off after epoch 1; ours on planks seed 0
  finished but still locked by a live process; nothing else."""
  base = tmp_path_factory.mktemp('campaign_report')
  root = str(base / 'work' / 'tiny')
  for spec in (
    runs.RunSpec('ours', 'random', 0),
    runs.RunSpec('ours', 'random', 1),
    runs.RunSpec('rahme', 'random', 0),
    runs.RunSpec('rahme', 'random', 1),
    runs.RunSpec('ours', 'flat', 0),
    runs.RunSpec('ours', 'planks', 0),
  ):
    _train(root, spec)
  _train(root, runs.RunSpec('ours', 'flat', 1), epochs=1)
  locked = runs.run_dir(root, runs.RunSpec('ours', 'planks', 0))
  other = test_reproduce.lock_holding_process(locked)  # Another runner.
  before = _files(root)
  report_dir = str(base / 'report')
  try:
    data = campaign_report.write_report(
      root, TINY, report_dir, 'the command', RULE, log=lambda _: None
    )
    # The holder lives on through the module's tests (a rerun of the
    # report finds the run still in training).
    yield root, report_dir, data, before
  finally:
    other.kill()
    other.wait()


def test_the_report_pools_finished_runs_only(tiny_report):
  root, report_dir, data, before = tiny_report
  # Nothing written into the runs' folders: the caches are the report's.
  assert _files(root) == before
  assert os.path.isdir(os.path.join(report_dir, 'cache', 'runs'))
  states = {r['run']: r for r in data['runs']}
  assert states['ours/flat/seed_1']['epochs_done'] == 1
  assert not states['ours/flat/seed_1']['finished']
  assert states['ours/planks/seed_0']['in_training']
  assert not states['ours/planks/seed_0']['finished']
  # Table V: all four runs; Table VI: three of eight; Table IV: one of
  # eight (the locked planks run is pending).
  assert data['tables']['table5']['finished'] == [
    'ours/random/seed_0',
    'ours/random/seed_1',
    'rahme/random/seed_0',
    'rahme/random/seed_1',
  ]
  table6 = data['tables']['table6']
  assert table6['finished'] == [
    'ours/flat/seed_0',
    'ours/random/seed_0',
    'ours/random/seed_1',
    'rahme/random/seed_0',
    'rahme/random/seed_1',
  ]
  assert 'ours/flat/seed_1 (1/2 epochs)' in table6['pending']
  assert data['tables']['table4']['finished'] == ['ours/flat/seed_0']
  assert (
    'ours/planks/seed_0 (2/2 epochs, in training)'
    in (data['tables']['table4']['pending'])
  )
  with open(os.path.join(report_dir, 'table6', 'table6.json')) as f:
    t6 = json.load(f)
  (flat,) = [
    r for r in t6['rows'] if r['trained_on'] == 'flat' and r['method'] == 'ours'
  ]
  assert flat['max_lateral_offset']['seeds'] == 1
  assert flat['max_lateral_offset']['episodes'] == TINY.test_episodes
  (rahme_flat,) = [
    r
    for r in t6['rows']
    if r['trained_on'] == 'flat' and r['method'] == 'rahme'
  ]
  assert rahme_flat['max_lateral_offset']['episodes'] == 0
  assert t6['command'] == 'the command'
  # Fig. 5: only ours on flat has a finished run.
  with open(os.path.join(report_dir, 'fig5', 'fig5.json')) as f:
    fig5 = json.load(f)
  assert [(c['method'], c['task']) for c in fig5['curves']] == [
    ('ours', 'flat')
  ]
  assert fig5['end_points'][0]['seeds'] == 1
  assert len(fig5['curves'][0]['mean']) == TINY.num_epochs
  # PPO: ours only so far (the PPO runs are pending).
  with open(os.path.join(report_dir, 'ppo', 'ppo.json')) as f:
    ppo = json.load(f)
  assert {c['method'] for c in ppo['cells']} == {'ours'}
  for name in ('table5', 'table6', 'fig5', 'table4', 'ppo', 'curves'):
    assert os.path.getsize(os.path.join(report_dir, name, f'{name}.png')) > 0


def test_the_claims_of_the_tiny_report(tiny_report):
  root, report_dir, data, _ = tiny_report
  by_case = {(c['claim'], c['ours_side']): c for c in data['claims']}
  on_random = by_case[
    (claims.RAHME_RANDOM, 'Ours (ARS + Bezier) (random -> random)')
  ]
  # Both seeds of both sides: a verdict by the 2-seed rule, from the seeds'
  # own test means.
  assert on_random['verdict'] != verdicts.PENDING
  assert len(on_random['ours_values']) == 2
  assert on_random['paper_ours'] == 1.344
  with open(
    os.path.join(report_dir, 'cache/runs/ours/random/seed_0/test/random.json')
  ) as f:
    cached = json.load(f)
  episodes = cached['value']
  # Chosen on the validation stream, reported on the test stream: the
  # policy measured is the checkpoint's validation-best, on the protocol's
  # test episodes.
  summary = methods.get('ours').trainer.summary(
    runs.run_dir(root, runs.RunSpec('ours', 'random', 0))
  )
  assert json.loads(cached['key']['policy']) == summary
  assert cached['key']['evaluation_seed'] == TINY.evaluation_seed
  assert cached['key']['episodes'] == TINY.test_episodes
  assert on_random['ours_values'][0] == pytest.approx(
    sum(e['max_advance'] for e in episodes) / len(episodes)
  )
  (fell,) = [
    c
    for c in data['claims']
    if c['claim'] == claims.RAHME_OBSTACLES and c['measure'] == 'fell'
  ]
  with open(
    os.path.join(report_dir, 'cache/runs/rahme/random/seed_1/test/hills.json')
  ) as f:
    hills = json.load(f)['value']
  # A seed's share of its test episodes that fell.
  assert fell['theirs_values'][1] == pytest.approx(
    sum(bool(e['fell']) for e in hills) / len(hills)
  )
  assert fell['higher_is_better'] is False
  flat = by_case[(claims.FIG5, 'Ours (ARS + Bezier) (flat -> flat)')]
  assert flat['verdict'] == verdicts.PENDING
  assert flat['text'] == 'pending (0 of 2 seeds)'
  assert flat['ours']['n'] == 1  # Seed 1 is cut off: not pooled.
  assert 'ours/flat/seed_1 (1/2 epochs)' in flat['pending']
  assert sum(data['verdicts'].values()) == len(claims.CLAIMS)
  text = pathlib.Path(report_dir, campaign_report.REPORT_NAME).read_text()
  assert text.startswith('# The paper-length campaign')
  assert '**4 of 4 runs finished.**' in text
  assert 'Under way (not in the numbers): ours/flat/seed_1 (1/2 epochs)' in (
    text
  )
  assert 'ours/planks/seed_0 (2/2 epochs, in training)' in text
  assert 'Not started: rahme/flat/seed_{0,1}' in text
  assert 'pending (0 of 2 seeds)' in text
  assert '| share of test episodes that fell (lower is better) |' in text
  # Each judged row says what its difference had to exceed, at which
  # degrees of freedom.
  threshold = (
    f'(needs {on_random["threshold"]:.3f}; '
    f'{on_random["degrees_of_freedom"]:.1f} df)'
  )
  assert threshold in text
  assert f'**Comparisons** ({len(claims.CLAIMS)}: ' in text
  assert '`compared` (Tables V and VI; Fig. 5, flat panel): 5 of 8' in text
  assert 'the command' in pathlib.Path(report_dir, 'README.md').read_text()
  (twin,) = data['twin_fingerprints']
  assert f'Where the campaign stands (every finished run on twin `{twin}`)' in (
    text
  )
  (csv,) = [p for p in pathlib.Path(report_dir).glob('claims.csv')]
  assert csv.read_text().count('\n') == len(claims.CLAIMS) + 1


def test_a_rerun_measures_nothing_and_the_results_page_shows_it(
  tiny_report, monkeypatch, tmp_path
):
  root, report_dir, data, _ = tiny_report

  def refuse(*args, **kwargs):
    raise AssertionError('measured again')

  monkeypatch.setattr(evaluation, 'evaluate', refuse)
  monkeypatch.setattr(training, 'train', refuse)
  monkeypatch.setattr(measure, 'trace_episode', refuse)
  again = campaign_report.write_report(
    root, TINY, report_dir, 'the command', RULE, log=lambda _: None
  )
  assert again['claims'] == data['claims']
  block = results_page.render(
    str(pathlib.Path(report_dir).parent), 'report/report'
  )
  summary = pathlib.Path(report_dir, campaign_report.SUMMARY_NAME).read_text()
  assert block == summary.rstrip('\n') and block.startswith('_Provisional')
  assert results_page.render(str(tmp_path), 'nothing/report').startswith(
    '_No report yet'
  )


def test_no_finished_run_no_table(tmp_path):
  data = campaign_report.write_report(
    str(tmp_path / 'none'),
    dataclasses.replace(TINY, name='tiny'),
    str(tmp_path / 'report'),
    'cmd',
    RULE,
    log=lambda _: None,
  )
  assert all(v is None for v in data['tables'].values())
  assert data['verdicts'][verdicts.PENDING] == len(claims.CLAIMS)
  text = (tmp_path / 'report' / campaign_report.REPORT_NAME).read_text()
  assert '**0 of 8 runs finished.** Not started: ours/flat/seed_{0,1}' in text
  assert 'Not computed yet.' in text


def test_a_report_with_finished_ppo_runs(tmp_path):
  """PPO runs in a report: once both seeds of PPO-end on flat are trained,
  its claim against ours is judged from its last policy's test episodes,
  the PPO table has its cell, and its curve ends at its own budget."""
  pytest.importorskip(
    'stable_baselines3', reason="needs the 'ppo' extra: pip install -e '.[ppo]'"
  )
  tiny = dataclasses.replace(TINY, ppo_episodes=1)  # 30 steps a PPO run.
  root = str(tmp_path / 'work' / 'tiny')
  specs = [
    runs.RunSpec(m, 'flat', s) for m in ('ours', 'ppo_end') for s in (0, 1)
  ]
  runs.ensure_runs(root, specs, tiny, SERIAL, log=lambda _: None)
  report_dir = str(tmp_path / 'report')
  data = campaign_report.write_report(
    root, tiny, report_dir, 'the command', RULE, log=lambda _: None
  )
  (claim,) = [
    c
    for c in data['claims']
    if c['claim'] == claims.FIG5
    and c['theirs_side'] == 'PPO-end (flat -> flat)'
  ]
  assert claim['verdict'] != verdicts.PENDING
  assert len(claim['theirs_values']) == 2
  ppo_dir = runs.run_dir(root, runs.RunSpec('ppo_end', 'flat', 0))
  cached = os.path.join(
    report_dir,
    'cache',
    'runs',
    'ppo_end',
    'flat',
    'seed_0',
    'test',
    'flat.json',
  )
  with open(cached) as f:
    episodes = json.load(f)['value']
  assert len(episodes) == tiny.test_episodes
  assert claim['theirs_values'][0] == pytest.approx(
    sum(e['advance_distance'] for e in episodes) / len(episodes)
  )
  assert os.path.exists(os.path.join(ppo_dir, 'ppo_checkpoint.zip'))
  # Ours on flat against the pure Bezier gait on flat: the gait's one value
  # is its mean over the same test episodes; only ours' seeds count.
  (bezier,) = [
    c
    for c in data['claims']
    if c['claim'] == claims.BEZIER
    and c['ours_side'] == 'Ours (ARS + Bezier) (flat -> flat)'
  ]
  with open(
    os.path.join(
      report_dir, 'cache', 'fixed', 'pure_bezier', 'test', 'flat.json'
    )
  ) as f:
    gait = json.load(f)['value']
  assert bezier['theirs_values'] == [
    pytest.approx(sum(e['advance_distance'] for e in gait) / len(gait))
  ]
  assert bezier['theirs_fixed'] and bezier['verdict'] != verdicts.PENDING
  ours_flat = bezier['ours_values']
  mean = sum(ours_flat) / 2
  assert bezier['standard_error'] == pytest.approx(
    abs(ours_flat[0] - ours_flat[1]) / math.sqrt(2) / math.sqrt(2)
  )
  assert bezier['difference'] == pytest.approx(
    mean - bezier['theirs_values'][0]
  )
  text = pathlib.Path(report_dir, campaign_report.REPORT_NAME).read_text()
  assert 'Pure Bezier (untrained, on flat): ' in text
  assert '(fixed gait: no seeds)' in text
  with open(os.path.join(report_dir, 'ppo', 'ppo.json')) as f:
    ppo = json.load(f)
  assert {c['method'] for c in ppo['cells']} == {'ours', 'ppo_end'}
  (curve,) = [c for c in ppo['curves'] if c['method'] == 'ppo_end']
  assert curve['steps'][-1] == methods.ppo_budget_steps(tiny) == 30
  (ours_curve,) = [c for c in ppo['curves'] if c['method'] == 'ours']
  assert ours_curve['steps'][-1] == methods.ars_budget_steps(tiny)


def test_the_logs_probe_is_reported_apart(tmp_path):
  """The probe cell's comparison (ours on the ideal servo against ours,
  both trained on logs) has its own block and twin; the paper's verdicts
  and twins do not count it."""
  root = str(tmp_path / 'work' / 'tiny')
  specs = [
    runs.RunSpec(m, 'logs', s)
    for m in ('ours', 'ours_ideal_servo')
    for s in (0, 1)
  ]
  runs.ensure_runs(root, specs, TINY, SERIAL, log=lambda _: None)
  report_dir = str(tmp_path / 'report')
  data = campaign_report.write_report(
    root, TINY, report_dir, 'the command', RULE, log=lambda _: None
  )
  assert sum(data['verdicts'].values()) == len(claims.CLAIMS)
  (paper_twin,) = data['twin_fingerprints']
  (probe_twin,) = data['probe_twin_fingerprints']
  assert paper_twin != probe_twin
  rows = {r['measure']: r for r in data['probe_claims']}
  assert set(rows) == {
    'max_advance',
    claims.PAST_FIRST_3CM_LOG,
    claims.PAST_ALL_3CM_LOGS,
  }
  crossed = rows[claims.PAST_FIRST_3CM_LOG]
  assert crossed['verdict'] != verdicts.PENDING
  assert crossed['ours_side'] == 'Ours, ideal servo (probe) (logs -> logs)'
  with open(
    os.path.join(
      report_dir, 'cache/runs/ours_ideal_servo/logs/seed_1/test/logs.json'
    )
  ) as f:
    episodes = json.load(f)['value']
  # A seed's share of its test episodes whose max advance reached 0.881 m
  # (none, in 30-step episodes), and its max advance as measured.
  assert crossed['ours_values'][1] == pytest.approx(
    sum(e['max_advance'] >= 0.8814 for e in episodes) / len(episodes)
  )
  assert crossed['ours_values'] == [0.0, 0.0]
  assert rows['max_advance']['ours_values'][1] == pytest.approx(
    sum(e['max_advance'] for e in episodes) / len(episodes)
  )
  text = pathlib.Path(report_dir, campaign_report.REPORT_NAME).read_text()
  assert '**Probe: what crossing the 3 cm logs takes**' in text
  assert f'on twin `{probe_twin}`' in text
  assert f'every finished run on twin `{paper_twin}`' in text
  assert (
    'on course (neither fell nor deviated) with all feet past the first '
    '3 cm log (max advance >= 0.88 m)'
  ) in text
  assert 'all feet past the 3 cm logs (max advance >= 1.33 m)' in text


def test_the_cells_beyond_the_paper_are_reported_apart(tmp_path):
  """The curriculum's runs (ours_curriculum, on the paper's twin) and the
  authors' servo's (a twin of its own) have their block; the paper's
  verdicts do not count them."""
  root = str(tmp_path / 'work' / 'tiny')
  specs = [
    runs.RunSpec(m, 'logs', s)
    for m in ('ours', 'ours_curriculum', 'ours_authors_servo')
    for s in (0, 1)
  ]
  runs.ensure_runs(root, specs, TINY, SERIAL, log=lambda _: None)
  report_dir = str(tmp_path / 'report')
  data = campaign_report.write_report(
    root, TINY, report_dir, 'the command', RULE, log=lambda _: None
  )
  assert sum(data['verdicts'].values()) == len(claims.CLAIMS)
  rows = data['beyond_claims']
  assert len(rows) == len(claims.BEYOND_CLAIMS)
  on_logs = [
    r
    for r in rows
    if r['claim'] == claims.CURRICULUM_LOGS
    and r['ours_side'] == 'Ours, terrain curriculum (logs -> logs)'
    and r['theirs_side'] == 'Ours (ARS + Bezier) (logs -> logs)'
  ]
  assert [r['measure'] for r in on_logs] == [
    'advance_distance',
    'max_advance',
    claims.PAST_ALL_3CM_LOGS,
  ]
  assert all(r['verdict'] != verdicts.PENDING for r in on_logs)
  authors = [r for r in rows if r['claim'] == claims.AUTHORS_SERVO]
  assert authors[0]['paper_ours'] == 1.932  # Table IV's logs diagonal.
  assert authors[0]['verdict'] != verdicts.PENDING
  assert authors[1]['verdict'] == verdicts.PENDING  # No flat runs.
  twins = data['beyond_twin_fingerprints']
  (curriculum_twin,) = twins['curriculum']
  (authors_twin,) = twins['authors_servo']
  assert curriculum_twin == data['twin_fingerprints'][0] != authors_twin
  text = pathlib.Path(report_dir, campaign_report.REPORT_NAME).read_text()
  assert '**Beyond the paper**' in text
  assert f'twin `{authors_twin}`' in text
  # The curriculum runs' levels per epoch, from their progress.csv.
  with open(os.path.join(report_dir, 'curriculum', 'curriculum.json')) as f:
    levels = json.load(f)
  assert [(r['task'], r['seed']) for r in levels['runs']] == [
    ('logs', 0),
    ('logs', 1),
  ]
  first = levels['runs'][0]
  assert first['epochs'] == [1, 2] and first['heights'][0] == 0.01
  assert os.path.exists(
    os.path.join(report_dir, 'curriculum', 'curriculum.png')
  )
  assert "**The curriculum runs' levels**" in text
  # Where the climb stops: the pure Bezier gait, then each method trained
  # on logs (here ours and the curriculum), its validation-best seed.
  with open(os.path.join(report_dir, 'climb', 'climb.json')) as f:
    climb = json.load(f)
  assert [r['method'] for r in climb['rows']] == [
    'pure_bezier',
    'ours',
    'ours_curriculum',
  ]
  assert climb['rows'][0]['run'] is None
  assert climb['rows'][1]['run'].startswith('ours/logs/seed_')
  # 30-step episodes: nobody gets near the first 3 cm log (x 0.679 m).
  assert all(r['front_feet_past_logs'] == 0 for r in climb['rows'])
  # The crossings count every test episode of the method, all its seeds.
  episodes = TINY.test_episodes
  assert [r['test_episodes'] for r in climb['rows']] == [
    episodes,
    episodes * len(TINY.seeds),
    episodes * len(TINY.seeds),
  ]
  assert not any(r['crossed_first_on_course'] for r in climb['rows'])
  assert climb['tall_log_bumps_m'][0] == pytest.approx(
    [0.6786, 0.8214], abs=1e-4
  )
  assert os.path.exists(os.path.join(report_dir, 'climb', 'climb.png'))
  assert '**Where the climb stops**' in text


def test_a_crossing_counts_only_on_course():
  # Four episodes past all four 3 cm logs (1.4 m): one clean, one that
  # fell, one that deviated, one both; and one short of the first log.
  episodes = [
    dict(max_advance=1.4, fell=False, deviated=False),
    dict(max_advance=1.4, fell=True, deviated=False),
    dict(max_advance=1.4, fell=False, deviated=True),
    dict(max_advance=1.4, fell=True, deviated=True),
    dict(max_advance=0.8, fell=False, deviated=False),
  ]
  for crossing in (
    claims.PAST_FIRST_3CM_LOG,
    claims.PAST_ALL_3CM_LOGS,
  ):
    assert claims.seed_value(episodes, crossing) == pytest.approx(1 / 5)


def test_the_logs_crossing_threshold_by_hand():
  # The first 3 cm log's bump ends 0.75 + sqrt(0.1^2 - 0.07^2) = 0.8214 m
  # ahead of the start; the hind feet stand under the hind hips, 0.060 m
  # behind the torso: all four feet are past it at 0.8814 m of advance.
  assert claims.logs_cleared_m() == pytest.approx(
    0.75 + np.sqrt(0.1**2 - 0.07**2) + 0.060, abs=1e-9
  )
  # The last one's axis is 1.2 m: 1.2 + 0.0714 + 0.060 = 1.3314 m.
  assert claims.all_logs_cleared_m() == pytest.approx(
    1.2 + np.sqrt(0.1**2 - 0.07**2) + 0.060, abs=1e-9
  )


def test_where_a_climb_stops_by_hand():
  # Two steps; feet FL, FR, RL, RR. The front pair's reach is the lower of
  # its farthest x (0.85 and 0.83: 0.83), the hind pair's 0.70 and 0.72
  # (0.70). Bumps end at 0.82 and 0.97: the front pair is past one.
  feet = np.zeros((3, 4, 3))
  feet[:, :, 0] = [
    [0.07, 0.07, -0.06, -0.06],
    [0.85, 0.60, 0.70, 0.30],
    [0.80, 0.83, 0.65, 0.72],
  ]
  trace = measure.EpisodeTrace(
    seed=0,
    dt=0.01,
    torso=np.array([[0.0, 0.0, 0.05], [0.5, 0.0, 0.062], [0.76, 0.0, 0.055]]),
    feet=feet,
    ground=np.zeros((3, 4)),
    touching=np.ones((3, 4), bool),
    fell=False,
  )
  # The same episode's test metrics say whether it deviated (the task's
  # goal direction) and how far it went to the side.
  metrics = dict(
    steps=2, advance_distance=0.76, deviated=False, max_lateral_offset=0.01
  )
  facts = campaign_report.stall_facts(trace, metrics, np.array([0.82, 0.97]))
  assert facts == pytest.approx(
    dict(
      steps=2,
      fell=False,
      deviated=False,
      torso_max_side_m=0.01,
      advance_distance=0.76,
      torso_end_x=0.76,
      torso_rise_cm=1.2,
      front_feet_reach_x=0.83,
      hind_feet_reach_x=0.70,
      front_feet_past_logs=1,
      hind_feet_past_logs=0,
    )
  )

  # Crossings over every test episode of the method: on course (neither
  # fell nor deviated) and at least 0.881 m (first) or 1.331 m (all four).
  def episode(max_advance, fell=False, deviated=False):
    return dict(max_advance=max_advance, fell=fell, deviated=deviated)

  crossed = campaign_report.crossings(
    [
      [episode(0.9), episode(1.4), episode(1.5, fell=True)],
      [episode(1.35, deviated=True), episode(0.5), episode(0.88)],
    ]
  )
  assert crossed == dict(
    test_episodes=6, crossed_first_on_course=2, crossed_all_on_course=1
  )
  text = report_text.climb_block(
    [dict(method='ours', run='ours/logs/seed_2', **facts, **crossed)],
    [(0.679, 0.821)],
    'climb.png',
  )
  assert 'the bumps span x = 0.679 to 0.821 m' in text
  assert 'past 0.881 m (all four feet past the first 3 cm log)' in text
  assert 'and 1.331 m (past all four)' in text
  assert text.splitlines()[-3] == (
    f'| {methods.get("ours").label} | ours/logs/seed_2 | 0.760 | False | '
    'False | 0.010 | 0.760 | 1.2 | 0.830 | 0.700 | 1 | 0 | 2/6 | 1/6 |'
  )
  # A rat that walked round the logs: its test metrics say it deviated
  # (0.6 m to the side), however far its feet got in x.
  aside = campaign_report.stall_facts(
    trace,
    metrics | dict(deviated=True, max_lateral_offset=0.6),
    np.array([0.82, 0.97]),
  )
  assert aside['deviated'] is True
  assert aside['torso_max_side_m'] == 0.6
  # Metrics of another episode (other steps or advance) are refused.
  for other in (dict(steps=3), dict(advance_distance=0.75)):
    with pytest.raises(ValueError, match='is not the traced one'):
      campaign_report.stall_facts(
        trace, metrics | other, np.array([0.82, 0.97])
      )
  assert text.endswith('Figure: `climb.png`.')
