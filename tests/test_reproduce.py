"""The experiment runner on a tiny protocol: skip and resume, results files,
caches, the composer trace against the batched evaluation, the results
page's tables, the method table, the video writer."""

import dataclasses
import importlib.util
import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest

from rat_suite import evaluation
from rat_suite import training
from rat_suite.ars import checkpoint
from rat_suite.common import seeding
from rat_suite.common import stops
from rat_suite.experiments import ablation
from rat_suite.experiments import campaign_report
from rat_suite.experiments import figures
from rat_suite.experiments import measure
from rat_suite.experiments import methods
from rat_suite.experiments import paper
from rat_suite.experiments import pipeline
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import results_page
from rat_suite.experiments import runs
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import tables
from rat_suite.experiments import video
from rat_suite.experiments import writers

_REPO = pathlib.Path(__file__).resolve().parents[1]

TINY = protocol_lib.Protocol(
  name='tiny',
  num_epochs=2,
  seeds=(0, 1),
  validation_episodes=2,
  test_episodes=2,
  trace_episodes=1,
  episode_steps=30,
  settle_steps=10,
  num_directions=2,
  top_directions=1,
)
SERIAL = methods.Execution(backend='serial')


def _context(root, log=None):
  return pipeline.Context(
    TINY,
    str(root / 'work' / TINY.name),  # As reproduce lays out --workdir.
    str(root / 'results'),
    SERIAL,
    log=(log.append if log is not None else (lambda _: None)),
    camera=measure.Camera(width=64, height=48),
    montage_frames=2,
  )


def test_protocols_have_three_seeds_or_more_and_the_paper_500_epochs():
  assert protocol_lib.get('paper').num_epochs == 500
  assert protocol_lib.get('paper').seeds == (0, 1, 2)
  assert all(len(p.seeds) >= 3 for p in protocol_lib.PROTOCOLS.values())
  with pytest.raises(ValueError, match='Unknown protocol'):
    protocol_lib.get('long')
  with pytest.raises(ValueError, match='trace_episodes'):
    protocol_lib.Protocol('x', 1, (0,), test_episodes=1, trace_episodes=2)
  # The paper's experiments of 'short' fit the 3 h budget by the module's
  # estimate; the PPO comparison and the ablation come on top.
  short = protocol_lib.get('short')
  distinct = set()
  for name in ('fig5', 'table4', 'table5', 'table6', 'fig6', 'fig7'):
    distinct.update(paper.required_runs(name, short.seeds))
  seconds = protocol_lib.estimate_seconds(
    short, [(s.task, short.num_epochs) for s in distinct]
  )
  assert len(distinct) == 18 * 3
  assert 0.5 * 3600 < seconds < 3 * 3600
  extra = set()
  for name in ('ppo', 'ablation'):
    extra.update(paper.required_runs(name, short.seeds))
  # PPO-end and PPO-pos on 2 tasks; 12 ablation variants (their baselines,
  # ours and Rahme et al. on 'random', are Table V's runs).
  assert len(extra - distinct) == (4 + 12) * 3


def test_runs_resume_unfinished_and_skip_finished(tmp_path, monkeypatch):
  root = str(tmp_path)
  spec = runs.RunSpec('ours', 'flat', 0)
  method = methods.get('ours')
  config = method.trainer.config(
    runs.RunSpec(method.name, 'flat', 0), TINY, SERIAL
  )
  # A run killed after its first epoch.
  training.train(
    config, runs.run_dir(root, spec), log=lambda _: None, max_epochs_this_call=1
  )
  assert runs.status(root, spec, TINY).epochs_done == 1
  lines = []
  statuses = runs.ensure_runs(root, [spec, spec], TINY, SERIAL, lines.append)
  assert [s.finished for s in statuses] == [True]  # Listed twice, run once.
  assert any('resuming after epoch 1' in line for line in lines)
  assert any('Resuming' in line and 'after epoch 1' in line for line in lines)

  # A rerun trains nothing: it never calls the trainer.
  def refuse(*args, **kwargs):
    raise AssertionError('a finished run was trained again')

  monkeypatch.setattr(training, 'train', refuse)
  lines = []
  runs.ensure_runs(root, [spec], TINY, SERIAL, lines.append)
  assert lines == ['[1/1 ours/flat/seed_0] finished (2 epochs): skipped.']
  # A run of another protocol in the same folder is refused, not reused.
  other = protocol_lib.Protocol(**{**TINY.__dict__, 'start_noise': 0.1})
  with pytest.raises(
    checkpoint.CheckpointMismatchError, match='initial_joint_noise'
  ):
    runs.ensure_runs(root, [spec], other, SERIAL, lines.append)


def test_run_configs_are_the_config_files_plus_the_protocol():
  for name in ('ours', 'rahme', 'ars_end', 'ars_pos'):
    method = methods.get(name)
    path = _REPO / method.config_file
    module_spec = importlib.util.spec_from_file_location('cfg', path)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    expected = module.get_config('planks')
    config = method.trainer.config(
      runs.RunSpec(method.name, 'planks', 2), TINY, SERIAL
    )
    training.validate_config(config)
    assert config.controller == expected.controller
    assert config.controller_config == expected.controller_config
    assert config.seed == 2 and config.ars.num_epochs == 2
    assert config.ars.validation_episodes == 2
    assert config.env.initial_joint_noise == TINY.start_noise
    assert config.ars.step_size == expected.ars.step_size
  with pytest.raises(ValueError, match='Unknown method'):
    methods.get('ppo_end_to_end')
  with pytest.raises(ValueError, match='exists already'):
    methods.register(
      methods.Method('ours', 'again', 'bezier', fixed_policy='pure_bezier')
    )


def test_the_trace_replays_the_batched_test_episode():
  policy = measure.protocol_policy(evaluation.fixed_policy('pure_bezier'), TINY)
  batched = evaluation.evaluate(policy, 'planks', 2, TINY.evaluation_seed)
  for i in range(2):
    trace = measure.trace_episode(
      policy, 'planks', seeding.test_seed(TINY.evaluation_seed, i)
    )
    assert trace.steps == 30
    assert trace.advance_distance == pytest.approx(
      batched[i].advance_distance, abs=1e-12
    )
    assert trace.feet.shape == (31, 4, 3) and trace.touching.shape == (31, 4)
  # The start noise makes the test episodes on a fixed scene differ.
  assert batched[0].advance_distance != batched[1].advance_distance


@pytest.fixture(scope='module')
def tiny_results(tmp_path_factory):
  """table6, table5, fig6 and fig7 on the tiny protocol (8 runs)."""
  root = tmp_path_factory.mktemp('reproduce')
  log = []
  ctx = _context(root, log)
  for name in ('table6', 'table5', 'fig6', 'fig7'):
    pipeline.run_experiment(name, ctx)
  return root, log


def test_experiments_write_results_figures_and_policies(tiny_results):
  root, log = tiny_results
  results = root / 'results'
  for name in ('table6', 'table5', 'fig6', 'fig7'):
    for suffix in ('json', 'png'):
      assert (results / name / f'{name}.{suffix}').stat().st_size > 0
    data = json.loads((results / name / f'{name}.json').read_text())
    assert data['command'] == (
      f'python -m rat_suite.scripts.reproduce --experiment={name} '
      f'--protocol=tiny --workdir={root / "work"}'
    )
    assert data['protocol']['streams']['test'] == (
      'seeding.test_seed(0, i), i < 2'
    )
    assert data['training_wall_time_s'] > 0
  for name in ('table6', 'table5', 'fig7'):
    assert (results / name / f'{name}.csv').read_text().count('\n') > 1
  table6 = json.loads((results / 'table6' / 'table6.json').read_text())
  assert len(table6['runs']) == 8
  assert {r['trained_on'] for r in table6['rows']} == {'flat', 'random'}
  table5 = json.loads((results / 'table5' / 'table5.json').read_text())
  clearance = [r['max_obstacle_clearance'] for r in table5['rows']]
  assert [c is None for c in clearance] == [True] * 4 + [False] * 6
  assert table5['rows'][0]['paper_max_advance'] == 1.344
  policies = sorted(
    p.relative_to(results / 'policies').as_posix()
    for p in (results / 'policies').rglob('*.npz')
  )
  assert policies == sorted(
    f'{m}/{t}/seed_{s}/checkpoint.npz'
    for m in ('ours', 'rahme')
    for t in ('flat', 'random')
    for s in (0, 1)
  )
  # Experiments share runs: Table V's were trained by Table VI.
  assert sum('training:' in line for line in log) == 8


def test_a_rerun_recomputes_nothing(tiny_results, monkeypatch):
  root, _ = tiny_results

  def refuse(*args, **kwargs):
    raise AssertionError('recomputed')

  monkeypatch.setattr(training, 'train', refuse)
  monkeypatch.setattr(evaluation, 'evaluate', refuse)
  monkeypatch.setattr(measure, 'trace_episode', refuse)
  before = (root / 'results' / 'table5' / 'table5.csv').read_text()
  pipeline.run_experiment('table5', _context(root))
  assert (root / 'results' / 'table5' / 'table5.csv').read_text() == before


def test_a_stop_while_an_experiment_writes_waits_for_the_whole_set(
  tiny_results, tmp_path, monkeypatch
):
  """SIGTERM while the policies are copied: the figure, CSV and JSON are
  still written (no new CSV beside an old JSON), then the stop comes."""
  root, _ = tiny_results
  ctx = dataclasses.replace(_context(root), results_dir=str(tmp_path))
  copy_policy = writers.copy_policy

  def copy_then_stop(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGTERM)
    return copy_policy(*args, **kwargs)

  monkeypatch.setattr(writers, 'copy_policy', copy_then_stop)
  # After a stop the handlers stay (they ignore further signals while a
  # script exits): this process goes on, so its handlers and state return.
  monkeypatch.setattr(stops, '_STATE', stops._StopState())
  previous = {s: signal.getsignal(s) for s in stops.SIGNALS}
  try:
    with pytest.raises(stops.Stopped):
      with stops.handling_signals():
        pipeline.run_experiments(['table5'], ctx)
  finally:
    for s, handler in previous.items():
      signal.signal(s, handler)
  written = sorted(p.name for p in (tmp_path / 'table5').iterdir())
  assert written == ['table5.csv', 'table5.json', 'table5.png']
  assert len(list((tmp_path / 'policies').rglob('*.npz'))) == 4


def test_several_experiments_train_every_run_before_writing_any(tmp_path):
  # Table V's runs are four of Table VI's eight: written one by one, Table V
  # would be written before Table VI's flat runs are trained.
  log = []
  pipeline.run_experiments(['table5', 'table6'], _context(tmp_path, log))
  assert log[0] == (
    '2 experiments: training their 8 runs, then measuring each; no result '
    'is written until all are measured.'
  )
  trained = [k for k, line in enumerate(log) if 'training:' in line]
  written = [k for k, line in enumerate(log) if ': results in ' in line]
  assert len(trained) == 8 and len(written) == 2
  assert max(trained) < min(written)


def test_results_page_blocks_are_generated_from_the_results(
  tiny_results, tmp_path
):
  root, _ = tiny_results
  results_root = tmp_path / 'results'
  (results_root / 'tiny').mkdir(parents=True)
  for name in ('table5', 'table6', 'fig6', 'fig7'):
    os.symlink(root / 'results' / name, results_root / 'tiny' / name)
  readme = tmp_path / 'results.md'
  readme.write_text(
    'Intro text.\n'
    '<!-- results:tiny/table6 -->\nstale\n<!-- /results:tiny/table6 -->\n'
    'Between.\n'
    '<!-- results:tiny/table4 -->\n<!-- /results:tiny/table4 -->\n'
    '<!-- results:tiny/paper_vs_ours -->\n'
    '<!-- /results:tiny/paper_vs_ours -->\nEnd.\n'
  )
  script = [
    sys.executable,
    '-m',
    'rat_suite.scripts.results_tables',
    f'--target={readme}',
    f'--results_dir={results_root}',
  ]
  check = subprocess.run(
    script + ['--check'], cwd=_REPO, capture_output=True, text=True, check=False
  )
  assert check.returncode == 1 and 'out of date' in check.stdout
  done = subprocess.run(
    script, cwd=_REPO, capture_output=True, text=True, check=False
  )
  assert done.returncode == 0, done.stderr
  text = readme.read_text()
  assert text.startswith('Intro text.\n') and text.endswith('End.\n')
  assert 'stale' not in text and '\nBetween.\n' in text
  assert 'Table VI: stability on flat' in text
  assert '| max lateral offset |' in text and '[0.181]' in text
  assert (
    f'--experiment=table6 --protocol=tiny --workdir={root / "work"}`: '
    "protocol 'tiny': 2 epochs, run seeds 0, 1"
  ) in text
  assert (
    '_Not run yet: `python -m rat_suite.scripts.reproduce '
    '--experiment=table4 --protocol=tiny --workdir=runs/reproduce`._'
  ) in text
  assert '| VI: ours, trained flat | max lateral offset | 0.181 |' in text
  # The comparison pools three tables: it names their twins, one here.
  comparison = text[text.index('results:tiny/paper_vs_ours') :]
  assert 'Twin: `twin-' in comparison.split('\n\n')[0]
  # Regenerating is idempotent.
  again = subprocess.run(
    script + ['--check'], cwd=_REPO, capture_output=True, text=True, check=False
  )
  assert again.returncode == 0, again.stdout
  with pytest.raises(ValueError, match='Unknown results block'):
    results_page.render(str(results_root), 'tiny/table9')


def test_a_table_cell_pools_seeds_and_names_falls_and_deviations():
  def episode(advance, fell=False, deviated=False):
    return {'advance_distance': advance, 'fell': fell, 'deviated': deviated}

  cell = statistics.outcome(
    [[episode(1.0), episode(2.0)], [episode(3.0), episode(3.0, fell=True)]],
    'advance_distance',
  )
  assert cell['mean'] == pytest.approx((1.5 + 3.0) / 2)
  # Seed means 1.5 and 3: sample std 0.75 sqrt(2) (ddof 1).
  assert cell['std_over_seeds'] == pytest.approx(0.75 * 2**0.5)
  assert cell['falls'] == 1 and cell['episodes'] == 4
  assert cell['label'] == pytest.approx(2.25)
  fell = statistics.outcome(
    [[episode(0.1, fell=True), episode(0.2, fell=True)], [episode(0.3)]],
    'advance_distance',
  )
  assert fell['label'] == statistics.FALL
  strayed = statistics.outcome(
    [[episode(0.1, deviated=True)], [episode(0.2, deviated=True)]],
    'advance_distance',
  )
  assert strayed['label'] == statistics.DEVIATION
  # A measure some episodes lack (no obstacle under a swinging foot).
  traced = statistics.outcome(
    [[{'max_obstacle_clearance': None, 'fell': False}]],
    'max_obstacle_clearance',
  )
  assert traced['mean'] is None and traced['label'] is None


def test_a_table_cell_as_text():
  cell = {
    'label': 1.23456,
    'mean': 1.23456,
    'std_over_seeds': 0.1,
    'seeds': 3,
    'falls': 1,
    'deviations': 0,
    'episodes': 30,
  }
  assert tables.cell(cell) == '1.235 ± 0.100 (1/30 fell)'
  assert tables.cell(dict(cell, label=statistics.FALL, falls=20)) == (
    'fall down (20/30)'
  )
  assert tables.cell(None) == '-'


def _curve(method: str, task: str) -> dict:
  """A three-epoch training curve of one method on one scene, as the
  figures take it."""
  return {
    'method': method,
    'task': task,
    'epochs': [1, 2, 3],
    'mean': [0.1, 0.2, 0.3],
    'std': [0.0, 0.05, 0.1],
  }


def test_figures_from_plain_data(tmp_path):
  pytest.importorskip('matplotlib')
  curves = [_curve(m, t) for m in ('ours', 'rahme') for t in ('flat', 'planks')]
  figures.training_curves(
    curves, {'flat': 0.9, 'planks': None}, str(tmp_path / 'f5.png'), {}, {}
  )
  rows = [
    {
      'trained_on': a,
      'tested_on': b,
      'mean': 1.0,
      'label': 1.0 if a == b else statistics.FALL,
      'paper': 2.0,
    }
    for a in ('flat', 'planks')
    for b in ('flat', 'planks')
  ]
  figures.transfer_grid(rows, ('flat', 'planks'), str(tmp_path / 't4.png'))
  assert (tmp_path / 'f5.png').stat().st_size > 0
  assert (tmp_path / 't4.png').stat().st_size > 0


def test_video_frames_and_gif(tmp_path):
  assert video.frame_steps(5000, 0.002, 10) == list(range(0, 5001, 50))
  assert video.frame_steps(5000, 0.002, 10, seconds=1.0)[-1] == 500
  frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 128, 255)]
  path = video.write_video(frames, str(tmp_path / 'v.gif'), fps=10)
  assert path.endswith('.gif') and os.path.getsize(path) > 0
  with pytest.raises(ValueError, match='fps'):
    video.frame_steps(10, 0.002, 0)


def _dry_run(workdir, *flags) -> str:
  """The stdout of `reproduce --dry_run` with `flags` (a subprocess: the
  script's absl flags stay out of this process)."""
  result = subprocess.run(
    [
      sys.executable,
      '-m',
      'rat_suite.scripts.reproduce',
      f'--workdir={workdir}',
      '--dry_run',
      *flags,
    ],
    cwd=_REPO,
    capture_output=True,
    text=True,
    check=False,
  )
  assert result.returncode == 0, result.stderr
  return result.stdout


def test_reproduce_dry_run_lists_runs_and_time(tmp_path):
  stdout = _dry_run(tmp_path, '--experiment=all')
  assert "protocol 'short': 15 epochs, run seeds 0, 1, 2" in stdout
  assert 'fig5: 0/48 runs finished; about 43 min' in stdout
  # PPO: 12 runs of 2.625 M steps at 4,000 steps/s (2.19 h) and ours' 6
  # (shared with Fig. 5, counted there).
  assert 'ppo: 0/18 runs finished; about 2.2 h' in stdout
  assert 'ablation: 0/42 runs finished; about 34 min' in stdout
  assert 'all listed: about 3.6 h of training' in stdout
  assert not os.listdir(tmp_path)  # A dry run writes nothing.


def test_the_plan_of_the_paper_s_ppo_runs_is_their_500_episodes(tmp_path):
  """'paper' gives PPO 500 episodes (2.5 M steps, 625 s at 4,000 steps/s
  a run), not 500 ARS epochs' worth: 12 runs, 2.08 h."""
  stdout = _dry_run(tmp_path, '--experiment=ppo', '--protocol=paper')
  paper_protocol = protocol_lib.get('paper')
  (line,) = [x for x in stdout.splitlines() if x.startswith('ppo:')]
  ours = sum(
    protocol_lib.estimate_seconds(paper_protocol, [(task, 500)]) * 3
    for task in ('flat', 'random')
  )
  seconds = 12 * 2_500_000 / 4000 + ours
  assert line == (
    'ppo: 0/18 runs finished; about '
    f'{protocol_lib.format_seconds(seconds)} of training left beyond the '
    'experiments before it'
  )
  ppo = methods.get('ppo_pos').trainer
  assert ppo.seconds_left('flat', paper_protocol, 100) == pytest.approx(
    0.2 * 2_500_000 / 4000
  )
  ars = methods.get('ours').trainer
  assert ars.seconds_left('hills', paper_protocol, 10) == pytest.approx(
    protocol_lib.estimate_seconds(paper_protocol, [('hills', 10)])
  )


def test_ppo_experiment_trains_at_the_ars_budget_and_tests_like_ars(tmp_path):
  """The PPO comparison on the tiny protocol: PPO runs get the ARS runs'
  environment steps, are skipped when finished, and are tested like ARS."""
  pytest.importorskip(
    'stable_baselines3', reason="needs the 'ppo' extra: pip install -e '.[ppo]'"
  )
  tiny = protocol_lib.Protocol(**{**TINY.__dict__, 'seeds': (0,)})
  budget = methods.ars_budget_steps(tiny)
  assert budget == 2 * (2 * 2 + 2) * 30  # epochs x (2N + validation) x steps
  method = methods.get('ppo_end')
  config = method.trainer.config(runs.RunSpec(method.name, 'flat', 0), tiny)
  assert config.ppo.total_steps == budget
  assert config.controller == 'joint' and config.seed == 0
  assert config.env.initial_joint_noise == tiny.start_noise
  ctx = pipeline.Context(
    tiny,
    str(tmp_path / 'work'),
    str(tmp_path / 'results'),
    SERIAL,
    log=lambda _: None,
  )
  spec = runs.RunSpec('ppo_end', 'flat', 0)
  assert runs.status(ctx.root, spec, tiny).epochs_done == 0
  result = pipeline.run_experiment('ppo', ctx)
  assert {c['method'] for c in result['cells']} == set(paper.PPO_METHODS)
  for cell in result['cells']:
    assert cell['steps_per_run'] >= budget
    assert cell['test_advance']['episodes'] == tiny.test_episodes
    assert cell['steps_per_second'] > 0
  assert runs.status(ctx.root, spec, tiny).finished
  folder = tmp_path / 'results' / 'ppo'
  assert (folder / 'ppo.png').stat().st_size > 0
  assert (folder / 'ppo.csv').exists() and (folder / 'ppo.json').exists()
  assert (
    tmp_path
    / 'results'
    / 'policies'
    / 'ppo_end'
    / 'flat'
    / 'seed_0'
    / 'ppo_checkpoint.zip'
  ).exists()
  with open(folder / 'ppo.json') as f:
    text = tables.ppo(json.load(f))
  assert (
    '| PPO-end | flat | ' in text and '| Ours (ARS + Bezier) | flat |' in text
  )
  # The PPO policy runs deterministically through `evaluate` (not the
  # runner's cache): the same test episodes give the same numbers again.
  policy = methods.get('ppo_end').trainer.policy(runs.run_dir(ctx.root, spec))
  runs_of = [
    [m.advance_distance for m in evaluation.evaluate(policy, 'flat', 2)]
    for _ in range(2)
  ]
  assert runs_of[0] == runs_of[1]
  cached = ctx.measurer().measure_one(
    scores_lib.Need(spec, 'flat'), ctx.protocol
  )
  assert [e['advance_distance'] for e in cached] == runs_of[0]


_HOLDER = (
  'import sys, time\n'
  'from rat_suite.experiments import runs\n'
  'assert runs.claim(sys.argv[1])\n'
  'print("held", flush=True)\n'
  'time.sleep(120)\n'
)


def lock_holding_process(directory: str) -> subprocess.Popen:
  """Another live runner: a process that holds `directory`'s run lock
  (`runs.claim`) until it is killed."""
  process = subprocess.Popen(
    [sys.executable, '-c', _HOLDER, directory],
    stdout=subprocess.PIPE,
    text=True,
  )
  assert process.stdout is not None
  line = process.stdout.readline()
  assert line.strip() == 'held', line
  return process


def test_a_run_locked_by_a_live_runner_is_left_to_it_then_taken_when_it_dies(
  tmp_path,
):
  """Two runners on one workdir never train the same run; a dead runner's
  lock does not make the other wait forever."""
  root = str(tmp_path)
  busy, free = runs.RunSpec('ours', 'flat', 0), runs.RunSpec('ours', 'flat', 1)
  other = lock_holding_process(runs.run_dir(root, busy))
  try:
    assert runs.lock_holder(runs.run_dir(root, busy)) == other.pid
    assert not runs.claim(runs.run_dir(root, busy))
    lines = []

    def log(line):
      lines.append(line)
      # The other runner is killed once this one has trained the free run.
      if line.startswith('[2/2 ours/flat/seed_1] done'):
        other.kill()
        other.wait()

    statuses = runs.ensure_runs(
      root, [busy, free], TINY, SERIAL, log, poll_seconds=0.05
    )
  finally:
    other.kill()
    other.wait()
  assert [s.finished for s in statuses] == [True, True]
  assert lines[0] == (
    f'[1/2 ours/flat/seed_0] being trained by process {other.pid}: left to it.'
  )
  assert lines[1].startswith('[2/2 ours/flat/seed_1] training')
  assert any(
    line.startswith('[1/2 ours/flat/seed_0] training') for line in lines[2:]
  )
  # Every lock is released.
  assert not any(
    os.path.exists(os.path.join(runs.run_dir(root, s), runs.LOCK_NAME))
    for s in (busy, free)
  )


def test_ablation_tables_each_factor_beside_the_baselines(
  tmp_path, monkeypatch
):
  """The ablation on the tiny protocol with two of its variants: every
  factor's table holds the baselines and its readings, and each variant's
  run is its base's config with the one change."""
  for variant in ablation.VARIANTS:
    method = methods.get(variant.method)
    base = methods.get(variant.base)
    config = method.trainer.config(
      runs.RunSpec(method.name, 'random', 0), TINY, SERIAL
    )
    expected = base.trainer.config(
      runs.RunSpec(base.name, 'random', 0), TINY, SERIAL
    )
    for path, value in variant.overrides:
      parent = expected
      *parents, leaf = path.split('.')
      for part in parents:
        parent = parent[part]
      assert parent[leaf] != value  # A real change...
      parent[leaf] = value
    assert config == expected  # ...and the only one.
    training.validate_config(config)
  chosen = tuple(
    v
    for v in ablation.VARIANTS
    if v.method in ('ours_at_lift_off', 'rahme_filter_0.7')
  )
  monkeypatch.setattr(ablation, 'VARIANTS', chosen)
  monkeypatch.setitem(
    paper.EXPERIMENTS,
    'ablation',
    dataclasses.replace(paper.get('ablation'), methods=ablation.methods()),
  )
  tiny = protocol_lib.Protocol(**{**TINY.__dict__, 'seeds': (0,)})
  ctx = pipeline.Context(
    tiny,
    str(tmp_path / 'work'),
    str(tmp_path / 'results'),
    SERIAL,
    log=lambda _: None,
  )
  result = pipeline.run_experiment('ablation', ctx)
  by_factor = {}
  for row in result['rows']:
    by_factor.setdefault(row['factor'], []).append(row['method'])
  assert by_factor['continuity'] == ['ours', 'rahme', 'ours_at_lift_off']
  assert by_factor['action filter'] == ['ours', 'rahme', 'rahme_filter_0.7']
  assert by_factor['sigma_R'] == ['ours', 'rahme']
  row = result['rows'][-1]
  for tested in ablation.TESTS:
    assert row[f'advance_{tested}']['episodes'] == tiny.test_episodes
  assert row['cost_of_transport']['mean'] > 0
  assert (tmp_path / 'results' / 'ablation' / 'ablation.png').exists()
  with open(tmp_path / 'results' / 'ablation' / 'ablation.json') as f:
    text = tables.ablation(json.load(f))
  assert '**continuity** (`controller_config.continuity`)' in text
  assert '| `ours_at_lift_off` | ' in text
  assert 'advance on random (m) | advance on flat (m)' in text


def _stand_in_run(total_steps) -> scores_lib.RunFacts:
  """A trained run's progress and summary, without a run folder."""
  total_steps = np.asarray(total_steps, dtype=float)
  advance = np.linspace(0.1, 1.0, len(total_steps))
  return scores_lib.RunFacts(
    {'wall_time_s': 2.0},
    {'total_steps': total_steps, 'max_advance': advance},
  )


@pytest.mark.parametrize('ppo_episodes', [None, 1])
def test_ppo_curves_each_end_at_their_methods_budget(
  monkeypatch, tmp_path, ppo_episodes
):
  """The PPO comparison draws each method up to its own budget: ARS's 2 x
  6 x 30 = 360 steps, PPO's 1 episode of 30 (the paper's protocol gives
  PPO 35 times fewer steps than ARS) or, like for like, 360 too; a log step
  axis only where the budgets differ tenfold or more."""
  tiny = protocol_lib.Protocol(
    **{**TINY.__dict__, 'seeds': (0,), 'ppo_episodes': ppo_episodes}
  )
  ars_budget = methods.ars_budget_steps(tiny)
  ppo_budget = methods.ppo_budget_steps(tiny)
  assert (ars_budget, ppo_budget) == (360, 30 if ppo_episodes else 360)
  assert methods.budget_steps('ours', tiny) == ars_budget
  assert methods.budget_steps('ppo_pos', tiny) == ppo_budget
  # ARS's 2 epochs of 180 steps; PPO's updates of 16 steps, the last one
  # past its budget as SB3's whole rollouts go.
  runs_of = {
    'ours': _stand_in_run([180, 360]),
    'ppo_end': _stand_in_run(np.arange(16, ppo_budget + 16, 16)),
    'ppo_pos': _stand_in_run(np.arange(16, ppo_budget + 16, 16)),
  }
  drawn = {}
  monkeypatch.setattr(
    figures, 'training_curves', lambda *args, **kwargs: drawn.update(kwargs)
  )
  # A hand-made scores object: the derivation reads nothing else.
  scores = scores_lib.Scores(
    tiny,
    {
      runs.RunSpec(m, t, 0): runs_of[m]
      for m in paper.PPO_METHODS
      for t in paper.PPO_TASKS
    },
  )
  for need in paper.ppo_needs(scores):
    scores.measured[need] = [{'advance_distance': 1.0}]
  result = paper.ppo(scores)
  assert len(result['curves']) == 6
  for curve in result['curves']:
    budget = ars_budget if curve['method'] == 'ours' else ppo_budget
    assert len(curve['steps']) == 50
    assert curve['steps'][-1] == budget and curve['steps'][0] == budget / 50
    assert np.isfinite(curve['mean'][-1])  # Its runs reached the budget.
  assert result['ppo_budget_steps'] == ppo_budget
  ppo_rows = [r for r in result['rows'] if r['method'] == 'ppo_end']
  assert max(r['steps'] for r in ppo_rows) == ppo_budget
  result['figure'](str(tmp_path / 'ppo.png'))
  assert drawn['x_key'] == 'steps'
  assert drawn['log_x'] is (ppo_episodes is not None)


def test_fig5_draws_ppo_by_episode_beside_ars_epochs(monkeypatch):
  """PPO's curve in Fig. 5 at episode n is the max advance of the last
  update that ended by n episodes' steps, averaged where seeds have one."""
  protocol = protocol_lib.Protocol(
    **{**TINY.__dict__, 'episode_steps': 5000, 'ppo_episodes': 3}
  )

  def ppo_run(values):
    return scores_lib.RunFacts(
      {'wall_time_s': 1.0},
      {
        'total_steps': np.array([5000.0, 10000.0, 15000.0]),
        'max_advance': np.array(values),
      },
    )

  scores = scores_lib.Scores(
    protocol,
    {
      runs.RunSpec('ppo_end', 'flat', 0): ppo_run([np.nan, 0.5, 0.8]),
      runs.RunSpec('ppo_end', 'flat', 1): ppo_run([0.2, np.nan, 1.0]),
    },
  )
  for need in paper.fig5_needs(scores):
    scores.measured[need] = [{'advance_distance': 1.0}]
  drawn = {}
  monkeypatch.setattr(
    figures, 'training_curves', lambda *args, **kwargs: drawn.update(kwargs)
  )
  result = paper.fig5(scores)
  (curve,) = result['curves']
  assert curve['method'] == 'ppo_end' and curve['epochs'] == [1, 2, 3]
  # Episode 1: seed 1 alone (0.2); 2: 0.5 and seed 1's 0.2 kept; 3: 0.8, 1.0.
  np.testing.assert_allclose(curve['mean'], [0.2, 0.35, 0.9])
  np.testing.assert_allclose(
    curve['std'], [0.0, np.std([0.5, 0.2], ddof=1), np.std([0.8, 1.0], ddof=1)]
  )
  (end,) = result['end_points']
  assert end['final_max_advance_mean'] == pytest.approx(0.9)
  # How each walks: the pure Bezier gait first on each scene, then each
  # method with runs there; episodes without a gait give no mean.
  assert [(g['method'], g['task'], g['seeds']) for g in result['gait']] == [
    ('pure_bezier', 'flat', 1),
    ('ppo_end', 'flat', 2),
    ('pure_bezier', 'planks', 1),
    ('pure_bezier', 'hills', 1),
    ('pure_bezier', 'logs', 1),
  ]
  assert result['gait'][1]['airborne_fraction']['mean'] is None
  result['figure']('unused.png')
  assert drawn['x_label'] == 'epoch (ARS) / episode (PPO)'


def test_the_report_s_fig5_takes_ppo_runs_on_every_scene():
  (fig5,) = [t for t in campaign_report.TABLES if t.name == 'fig5']
  specs = fig5.specs((0,))
  for method in ('ours', 'rahme', 'ars_end', 'ars_pos', 'ppo_end', 'ppo_pos'):
    assert [s.task for s in specs if s.method == method] == list(paper.SCENES)
  # reproduce's fig5 trains the ARS methods only.
  assert not [s for s in paper.required_runs('fig5', (0,)) if 'ppo' in s.method]


@pytest.mark.parametrize('log_x', [False, True])
def test_ppo_figure_log_axis(monkeypatch, tmp_path, log_x):
  """The figure takes a log step axis when asked, and says so."""
  saved = []
  monkeypatch.setattr(
    figures, '_save', lambda figure, path, **_: saved.append(figure)
  )
  curves = [
    {
      'method': m,
      'task': 'flat',
      'steps': list(np.linspace(0, b, 51)[1:]),
      'mean': list(np.linspace(0.1, 1.0, 50)),
      'std': [0.1] * 50,
    }
    for m, b in (('ours', 87_500_000), ('ppo_end', 2_500_000))
  ]
  figures.training_curves(
    curves, {}, str(tmp_path / 'p.png'), {}, {}, x_key='steps', log_x=log_x
  )
  (ax,) = saved[0].axes
  assert ax.get_xscale() == ('log' if log_x else 'linear')
  assert ax.get_xlabel() == (
    'environment steps (log scale)' if log_x else 'environment steps'
  )


def test_fig5_has_one_legend_of_every_method_below_its_panels(
  monkeypatch, tmp_path
):
  """Panels with different methods (a scene without PPO's runs): one
  figure legend, below every panel, names each method once, in the order
  first drawn, then the pure Bezier line; no panel has a legend of its own
  to hide its curves."""
  pytest.importorskip('matplotlib')
  saved = []
  monkeypatch.setattr(
    figures, '_save', lambda figure, path, **_: saved.append(figure)
  )
  curves = [
    _curve(m, t)
    for t, methods in (('flat', ('ours', 'ppo_end')), ('logs', ('ours',)))
    for m in methods
  ]
  figures.training_curves(
    curves,
    {'flat': 0.9, 'logs': 0.3},
    str(tmp_path / 'f5.png'),
    {'ours': 'Ours', 'ppo_end': 'PPO-end', 'pure_bezier': 'Pure Bezier'},
    {},
  )
  (figure,) = saved
  assert [ax.get_legend() for ax in figure.axes] == [None, None]
  (legend,) = figure.legends
  assert [t.get_text() for t in legend.get_texts()] == [
    'Ours',
    'PPO-end',
    'Pure Bezier',
  ]
  legend_top = legend.get_window_extent().y1
  assert all(ax.get_tightbbox().y0 >= legend_top - 1e-6 for ax in figure.axes)


def test_on_step_grid_by_hand():
  """Iterations ending at 100, 200, 300 steps with values 1, NaN, 0.5: the
  NaN keeps 1, a collapse to 0.5 shows (no best-so-far), NaN before any and
  past the run's last step (400: a run is not drawn where it never ran)."""
  got = statistics.on_step_grid(
    [100, 200, 300], [1.0, float('nan'), 0.5], [50, 100, 250, 300, 400]
  )
  np.testing.assert_array_equal(got, [np.nan, 1.0, 1.0, 0.5, np.nan])
  empty = statistics.on_step_grid([], [], [100, 200])
  np.testing.assert_array_equal(empty, [np.nan, np.nan])


def test_a_cache_entry_of_another_measure_revision_is_measured_again(tmp_path):
  # An entry made by older measuring code (revision 1) with the same policy
  # and episodes is stale: measured again and replaced, never reused.
  policy = evaluation.fixed_policy('pure_bezier')
  cache = str(tmp_path / 'cache')
  fresh = measure.measure_test_episodes(policy, 'fixed', 'flat', TINY, cache)
  path = os.path.join(cache, 'flat.json')
  with open(path) as f:
    saved = json.load(f)
  assert saved['key']['measure_revision'] == measure.MEASURE_REVISION
  saved['key']['measure_revision'] = measure.MEASURE_REVISION - 1
  saved['value'] = [{'advance_distance': -1.0}]
  with open(path, 'w') as f:
    json.dump(saved, f)
  again = measure.measure_test_episodes(policy, 'fixed', 'flat', TINY, cache)
  assert again == fresh
  with open(path) as f:
    assert json.load(f)['key']['measure_revision'] == measure.MEASURE_REVISION
