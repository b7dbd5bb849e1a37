"""The campaign runner on a tiny protocol: cell order, progress, resume."""

import dataclasses
import json
import os

import pytest
import test_reproduce

from rat_suite.common import run_files
from rat_suite.experiments import campaign
from rat_suite.experiments import methods
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs

# The runner tests' tiny protocol, one epoch a run.
TINY = dataclasses.replace(test_reproduce.TINY, num_epochs=1)
CELLS = (
  campaign.Cell('first', ('ours',), ('flat',), 'claim A'),
  campaign.Cell('second', ('rahme',), ('flat',), 'claim B'),
)
SERIAL = methods.Execution(backend='serial')


def test_the_campaign_cells_are_the_issue_s():
  names = [(c.name, c.methods, c.tasks) for c in campaign.CELLS]
  assert names == [
    ('compared', ('ours', 'rahme'), ('random', 'flat')),
    ('scenes', ('ours',), ('planks', 'hills', 'logs')),
    ('ppo', ('ppo_end', 'ppo_pos'), ('flat', 'random')),
    ('logs_probe', ('ours_ideal_servo',), ('logs',)),
    ('curriculum', ('ours_curriculum',), ('logs', 'random')),
    ('authors_servo', ('ours_authors_servo',), ('logs', 'flat')),
    (
      'curriculum_levers',
      ('ours_curriculum_k35', 'ours_curriculum_hold', 'ours_curriculum_fine'),
      ('logs',),
    ),
    ('fig5_ars', ('ars_end', 'ars_pos'), ('flat', 'planks', 'hills', 'logs')),
    ('fig5_rahme', ('rahme',), ('planks', 'hills', 'logs')),
    ('fig5_ppo', ('ppo_end', 'ppo_pos'), ('planks', 'hills', 'logs')),
  ]
  assert [c.probe for c in campaign.CELLS] == [False] * 3 + [True] * 4 + [
    False
  ] * 3
  probe = methods.get('ours_ideal_servo')
  assert probe.overrides == (('walker.servo', 'ideal'),)
  config = probe.trainer.config(
    runs.RunSpec(probe.name, 'logs', 0), protocol_lib.get('paper')
  )
  assert config.walker.servo == 'ideal' and config.controller == 'bezier'
  paper = protocol_lib.get('paper')
  assert (paper.num_epochs, paper.seeds, paper.ppo_episodes) == (
    500,
    (0, 1, 2),
    500,
  )
  curriculum = methods.get('ours_curriculum')
  config = curriculum.trainer.config(
    runs.RunSpec(curriculum.name, 'logs', 0), paper
  )
  assert config.curriculum.enabled and config.curriculum.pass_metric == 1.33
  assert tuple(config.curriculum.levels) == (
    0.01,
    0.015,
    0.02,
    0.025,
    0.03,
    0.035,
    0.04,
  )
  authors = methods.get('ours_authors_servo')
  config = authors.trainer.config(runs.RunSpec(authors.name, 'flat', 0), paper)
  assert config.walker.servo == 'authors'
  assert config.arena.noslip_iterations == 5
  hold = methods.get('ours_curriculum_hold')
  config = hold.trainer.config(runs.RunSpec(hold.name, 'logs', 0), paper)
  assert config.curriculum.demote_share == 0.0
  fine = methods.get('ours_curriculum_fine')
  config = fine.trainer.config(runs.RunSpec(fine.name, 'logs', 0), paper)
  assert len(config.curriculum.levels) == 13
  assert config.curriculum.levels[1] == 0.0125
  k35 = methods.get('ours_curriculum_k35')
  config = k35.trainer.config(runs.RunSpec(k35.name, 'logs', 0), paper)
  assert config.controller_config.k == 0.035 and config.curriculum.enabled
  # 21 ARS runs and 12 PPO runs, then the probe's 3; the curriculum's 6,
  # the authors' servo's 6 and the levers' 9; Fig. 5 in full: 24 + 9 ARS
  # runs and 18 PPO runs. PPO at 500 episodes of 5000 steps.
  specs = [s for c in campaign.CELLS for s in c.specs(paper.seeds)]
  assert len(specs) == 108
  assert methods.ppo_budget_steps(paper) == 2_500_000


def test_cells_run_in_order_and_a_rerun_skips_them(tmp_path):
  lines = []
  data = campaign.run(str(tmp_path), TINY, SERIAL, lines.append, CELLS)
  order = [line for line in lines if line.startswith('cell ')]
  assert order == ["cell 'first' (claim A):", "cell 'second' (claim B):"]
  started = [line.split(']')[0] for line in lines if 'training' in line]
  assert started[:2] == ['[1/2 ours/flat/seed_0', '[2/2 ours/flat/seed_1']
  path = tmp_path / 'tiny' / campaign.PROGRESS_NAME
  assert json.loads(path.read_text()) == data
  # The default cells are reported even when only these ran: the first two
  # of 'compared' are not these.
  assert [c['cell'] for c in data['cells']] == [c.name for c in campaign.CELLS]
  assert data['finished'] is False
  assert data['command'] == (
    f'python -m rat_suite.scripts.campaign --workdir={tmp_path} --protocol=tiny'
  )
  ours_flat = [
    r
    for c in data['cells']
    for r in c['runs']
    if r['run'].startswith('ours/flat/')
  ]
  assert [r['epochs_done'] for r in ours_flat] == [1, 1]
  assert all(r['twin_fingerprint'].startswith('twin-') for r in ours_flat)
  assert len(data['twin_fingerprints']) == 1
  again = []
  campaign.run(str(tmp_path), TINY, SERIAL, again.append, CELLS)
  assert sum('skipped' in line for line in again) == 4
  assert not [n for n in os.listdir(path.parent) if n.endswith('.tmp')]


def test_a_second_runner_goes_on_to_the_next_cell_then_takes_over(
  tmp_path,
):
  """Two runners share a cell: ours/flat/seed_0 held by another live
  runner is left to it; this one trains seed_1 (and writes the progress
  file after it), goes on to the next cell rather than wait, then waits
  for seed_0 and takes it over once that runner dies."""
  root = tmp_path / 'tiny'
  busy = os.path.join(root, 'runs', 'ours', 'flat', 'seed_0')
  other = test_reproduce.lock_holding_process(busy)
  lines, seen_progress = [], []

  def log(line):
    lines.append(line)
    if line.startswith('[1/1 ours/flat/seed_0] training'):
      # Taken over; the others' progress was written when each finished.
      data = json.loads((root / campaign.PROGRESS_NAME).read_text())
      seen_progress.append(
        {r['run']: r['epochs_done'] for c in data['cells'] for r in c['runs']}
      )

  def kill_other_while_waiting(line):
    log(line)
    if line.startswith('waiting for the runs other runners hold'):
      other.kill()  # It dies while this runner waits for it.
      other.wait()

  try:
    campaign.run(
      str(tmp_path), TINY, SERIAL, kill_other_while_waiting, CELLS, 0.05
    )
  finally:
    other.kill()
    other.wait()
  starts = [line.split(']')[0] for line in lines if '] training' in line]
  assert lines[1] == (
    f'[1/2 ours/flat/seed_0] being trained by process {other.pid}: left to it.'
  )
  # The next cell looks at the earlier cell's held run first (still held).
  assert (
    f'[1/3 ours/flat/seed_0] being trained by process {other.pid}: left to it.'
  ) in lines
  assert starts == [
    '[2/2 ours/flat/seed_1',
    '[2/3 rahme/flat/seed_0',
    '[3/3 rahme/flat/seed_1',
    '[1/1 ours/flat/seed_0',
  ]
  assert 'waiting for the runs other runners hold: ours/flat/seed_0' in lines
  mine = ('ours/flat/seed_0', 'ours/flat/seed_1')
  mine += ('rahme/flat/seed_0', 'rahme/flat/seed_1')
  assert len(seen_progress) == 1
  assert [seen_progress[0][name] for name in mine] == [0, 1, 1, 1]
  assert all(
    runs.status(str(root), spec, TINY).finished
    for cell in CELLS
    for spec in cell.specs(TINY.seeds)
  )


def test_an_earlier_cell_s_abandoned_run_comes_first_in_the_next_cell(
  tmp_path,
):
  """The runner of ours/flat/seed_0 stops while this one works ahead: the
  next cell starts with that run, not after the last cell."""
  root = tmp_path / 'tiny'
  busy = os.path.join(root, 'runs', 'ours', 'flat', 'seed_0')
  other = test_reproduce.lock_holding_process(busy)
  lines = []

  def log(line):
    lines.append(line)
    if line.startswith("cell 'second'"):
      other.kill()  # Its runner gone as the next cell starts.
      other.wait()

  try:
    campaign.run(str(tmp_path), TINY, SERIAL, log, CELLS, 0.05)
  finally:
    other.kill()
    other.wait()
  starts = [line.split(']')[0] for line in lines if '] training' in line]
  assert starts == [
    '[2/2 ours/flat/seed_1',
    '[1/3 ours/flat/seed_0',
    '[2/3 rahme/flat/seed_0',
    '[3/3 rahme/flat/seed_1',
  ]
  assert not any(line.startswith('waiting for the runs') for line in lines)


def test_a_runner_that_does_not_wait_leaves_the_held_runs_out(tmp_path):
  root = str(tmp_path / 'tiny')
  spec, held = runs.RunSpec('ours', 'flat', 1), runs.RunSpec('ours', 'flat', 0)
  other = test_reproduce.lock_holding_process(runs.run_dir(root, held))
  try:
    statuses = runs.ensure_runs(
      root, [held, spec], TINY, SERIAL, lambda _: None, wait_for_others=False
    )
  finally:
    other.kill()
    other.wait()
  assert [s.spec for s in statuses] == [spec] and statuses[0].finished
  assert runs.status(root, held, TINY).epochs_done == 0


def test_bad_ppo_budget_is_refused():
  with pytest.raises(ValueError, match='ppo_episodes must be None or a pos'):
    protocol_lib.Protocol('x', 1, (0,), ppo_episodes=0)


def test_the_hours_left_of_a_fresh_paper_campaign_by_hand(tmp_path):
  # An ARS epoch of 'paper' (35 rollouts of 5000 steps): 2.7 s x 35 / 33 =
  # 2.8636 s on flat, times the scene's cost (random 1.3, planks 1.1, hills
  # 1.5, logs 1.4). 'compared': 2 methods x 3 seeds x (1.3 + 1.0) x 500
  # epochs = 6,900 flat epochs; 'scenes': 3 seeds x (1.1 + 1.5 + 1.4) x 500 =
  # 6,000; together 12,900 x 2.8636 = 36,941 s. 'ppo': 12 runs of 500
  # episodes x 5000 steps at 4,000 steps/s = 12 x 625 = 7,500 s.
  # 'logs_probe': 3 seeds x 1.4 x 500 = 2,100 flat epochs, 6,013.6 s; so far
  # 50,454.6 s. 'curriculum': 3 x (1.4 + 1.3) x 500 = 4,050 flat epochs;
  # 'authors_servo': 3 x (1.4 + 1.0) x 500 = 3,600; 'curriculum_levers': 3
  # x 3 x 1.4 x 500 = 6,300; 'fig5_ars': 2 x 3 x (1.0 + 1.1 + 1.5 + 1.4) x
  # 500 = 15,000; 'fig5_rahme': 3 x (1.1 + 1.5 + 1.4) x 500 = 6,000;
  # together 34,950 x 2.8636 = 100,084.1 s; 'fig5_ppo': 18 x 625 = 11,250
  # s. In all 161,788.6 s = 44.94 h.
  paper = protocol_lib.get('paper')
  data = campaign.progress(str(tmp_path), paper, 'results')
  assert data['seconds_left_estimate'] == pytest.approx(161_788.6, abs=1)
  assert data['hours_left_estimate'] == 44.94
  assert data['protocol'] == paper.describe()
  assert data['twin_fingerprints'] == [] and data['finished'] is False
  first = data['cells'][0]
  assert first['claims'] == 'Tables V and VI; Fig. 5, flat panel'
  assert first['runs'][0] == {
    'run': 'ours/random/seed_0',
    'epochs_done': 0,
    'num_epochs': 500,
    'finished': False,
    'wall_time_s': 0.0,
    'best_validation_advance': None,
    'twin_fingerprint': None,
  }


def test_a_run_s_row_is_its_checkpoint_s(tmp_path):
  from rat_suite.ars import checkpoint as checkpoint_lib  # pylint: disable=g-import-not-at-top

  campaign.run(str(tmp_path), TINY, SERIAL, lambda _: None, CELLS[:1])
  data = campaign.progress(str(tmp_path / 'tiny'), TINY, str(tmp_path))
  state = checkpoint_lib.load_checkpoint(
    tmp_path / 'tiny/runs/ours/flat/seed_1/checkpoint.npz'
  )
  (row,) = [
    r
    for c in data['cells']
    for r in c['runs']
    if r['run'] == 'ours/flat/seed_1'
  ]
  assert row == {
    'run': 'ours/flat/seed_1',
    'epochs_done': 1,
    'num_epochs': 1,
    'finished': True,
    'wall_time_s': state.wall_time_s,
    'best_validation_advance': state.best_distance,
    'twin_fingerprint': state.twin_fingerprint,
  }
  assert data['twin_fingerprints'] == [state.twin_fingerprint]
  # What is left: every run but the two finished ones, by the estimate
  # (a finished run leaves nothing).
  everything = campaign.progress(str(tmp_path / 'empty'), TINY, '')
  one_run = protocol_lib.estimate_seconds(TINY, [('flat', 1)])
  assert data['seconds_left_estimate'] == pytest.approx(
    everything['seconds_left_estimate'] - 2 * one_run
  )


def test_a_probe_cell_s_twin_is_kept_apart(tmp_path):
  """The probe's runs (another servo) are on a twin of their own: listed in
  their cell, not among the paper cells' twins, which stay one."""
  (probe,) = [c for c in campaign.CELLS if c.name == 'logs_probe']
  assert probe.probe
  campaign.run(str(tmp_path), TINY, SERIAL, lambda _: None, (CELLS[0], probe))
  data = json.loads((tmp_path / 'tiny' / campaign.PROGRESS_NAME).read_text())
  cells = {c['cell']: c for c in data['cells']}
  (ours,) = cells['compared']['twin_fingerprints']
  (ideal,) = cells['logs_probe']['twin_fingerprints']
  assert ours != ideal and cells['logs_probe']['probe']
  assert cells['logs_probe']['finished'] and not cells['compared']['probe']
  assert data['twin_fingerprints'] == [ours]


def test_a_ppo_run_s_time_left_is_its_steps_at_the_ppo_rate():
  status = campaign.runs_lib.RunStatus(
    campaign.runs_lib.RunSpec('ppo_end', 'flat', 0), 125, 500
  )
  # 3/4 of 2.5 M steps at 4,000 steps/s.
  assert campaign.seconds_left(
    status, protocol_lib.get('paper')
  ) == pytest.approx(0.75 * 2_500_000 / 4000)
  ars = campaign.runs_lib.RunStatus(
    campaign.runs_lib.RunSpec('ours', 'hills', 0), 100, 500
  )
  # 400 epochs x 2.8636 s x 1.5 (hills).
  assert campaign.seconds_left(ars, protocol_lib.get('paper')) == (
    pytest.approx(400 * 2.7 * 35 / 33 * 1.5)
  )


def test_a_fixed_policy_has_no_trainer():
  assert methods.trainer_of('ours') is methods.get('ours').trainer
  with pytest.raises(ValueError, match="'pure_bezier' is a fixed policy"):
    methods.trainer_of('pure_bezier')


def test_a_finished_run_s_progress_is_compressed_read_and_resumed(tmp_path):
  campaign.run(str(tmp_path), TINY, SERIAL, lambda _: None, CELLS[:1])
  run_dir = str(tmp_path / 'tiny/runs/ours/flat/seed_0')
  assert 'progress.csv' not in os.listdir(run_dir)
  assert 'progress.csv.gz' in os.listdir(run_dir)
  trainer = methods.trainer_of('ours')
  assert trainer.progress(run_dir)['epoch'].tolist() == [0.0]
  # Two epochs now: the run resumes from its compressed progress, writes the
  # plain CSV while it trains, and is compressed again once finished.
  longer = dataclasses.replace(TINY, num_epochs=2)
  campaign.run(str(tmp_path), longer, SERIAL, lambda _: None, CELLS[:1])
  assert 'progress.csv' not in os.listdir(run_dir)
  assert trainer.progress(run_dir)['epoch'].tolist() == [0.0, 1.0]
  # Nothing plain is left to compress; under a longer protocol the run is
  # unfinished, and an unfinished run is never compressed.
  assert campaign.compress_finished(str(tmp_path / 'tiny'), longer) == 0
  run_files.write_progress(
    os.path.join(run_dir, 'progress.csv'), ('epoch',), [{'epoch': 0}]
  )
  unfinished = dataclasses.replace(TINY, num_epochs=3)
  assert campaign.compress_finished(str(tmp_path / 'tiny'), unfinished) == 0
  assert campaign.compress_finished(str(tmp_path / 'tiny'), longer) == 1
