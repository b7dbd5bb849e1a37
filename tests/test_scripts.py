"""The command-line scripts: train, evaluate, benchmark and the viewer's loader."""

import configparser
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import rat_suite

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _run(*args, timeout=300, headless=False):
  env = dict(os.environ, MUJOCO_GL='egl')
  if headless:  # A machine with no display, and MUJOCO_GL not set.
    for name in ('MUJOCO_GL', 'DISPLAY', 'PYTHONWARNINGS'):
      env.pop(name, None)
  return subprocess.run(
    [sys.executable, '-m', *args],
    cwd=ROOT,
    env=env,
    capture_output=True,
    text=True,
    timeout=timeout,
    check=False,
  )


def test_train_then_evaluate_from_the_command_line(tmp_path):
  workdir = tmp_path / 'run'
  result = _run(
    'rat_suite.scripts.train',
    '--config=configs/quick.py',
    f'--workdir={workdir}',
    '--config.ars.num_epochs=1',
    '--config.env.episode_steps=30',
    '--config.backend=serial',
  )
  assert result.returncode == 0, result.stderr
  assert 'epoch    1/1' in result.stdout
  json_path = tmp_path / 'eval.json'
  result = _run(
    'rat_suite.scripts.evaluate',
    f'--checkpoint={workdir}/checkpoint.npz',
    '--task=flat,logs',
    '--episodes=1',
    f'--json_output={json_path}',
  )
  assert result.returncode == 0, result.stderr
  assert 'advance m' in result.stdout and 'acc std z' in result.stdout
  report = json.loads(json_path.read_text())
  assert set(report['tasks']) == {'flat', 'logs'}
  episode = report['tasks']['flat']['episodes'][0]
  assert episode['steps'] == 30  # The training episode length.
  assert {
    'advance_distance',
    'max_lateral_offset',
    'fell',
    'accelerometer_std',
  } <= set(episode)


def test_evaluate_pure_bezier_and_usage_errors(tmp_path):
  result = _run(
    'rat_suite.scripts.evaluate',
    '--policy=pure_bezier',
    '--task=flat',
    '--episode_steps=50',
    '--walker_json={"servo_max_speed": 6.5}',
  )
  assert result.returncode == 0, result.stderr
  result = _run(
    'rat_suite.scripts.evaluate',
    '--policy=zero',
    '--task=flat',
    '--walker_json={"legs": 6}',
  )
  assert result.returncode != 0 and 'servo_max_speed' in result.stderr
  result = _run('rat_suite.scripts.evaluate', '--policy=zero', '--task=moon')
  assert result.returncode != 0 and 'Unknown task' in result.stderr
  result = _run('rat_suite.scripts.evaluate', '--task=flat')
  assert result.returncode != 0 and 'exactly one' in result.stderr
  bad = tmp_path / 'bad.npz'
  bad.write_bytes(b'garbage')
  result = _run('rat_suite.scripts.evaluate', f'--checkpoint={bad}')
  assert result.returncode != 0 and str(bad) in result.stderr
  # Usage errors, each in a line of its own after the usage, no traceback.
  for args, line in [
    (
      [f'--checkpoint={tmp_path / "none.npz"}'],
      f"No checkpoint at '{tmp_path / 'none.npz'}'",
    ),
    (
      ['--policy=zero', '--walker_json={"servo": "x"}'],
      "--walker_json: servo must be one of ['authors', 'ideal', 'nermo'], got 'x'.",
    ),
    (
      ['--policy=zero', '--walker_json={"sevro": 1}'],
      "--walker_json: config.walker has unknown settings ['sevro']; "
      'allowed: foot_friction, servo,',
    ),
    (
      ['--policy=zero', '--walker_json=[1]'],
      "--walker_json must be a JSON object, got '[1]'.",
    ),
  ]:
    result = _run('rat_suite.scripts.evaluate', *args)
    assert result.returncode == 1, args
    assert 'Traceback' not in result.stderr, result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith(line), (
      result.stderr
    )


@pytest.mark.parametrize(
  'script,more',
  [
    ('evaluate', []),
    ('make_video', ['--task=flat', '--output_dir={tmp}/video']),
    ('export_c', ['--output_dir={tmp}/c']),
  ],
)
def test_a_missing_checkpoint_is_a_usage_error(tmp_path, script, more):
  missing = tmp_path / 'none' / 'checkpoint.npz'
  result = _run(
    f'rat_suite.scripts.{script}',
    f'--checkpoint={missing}',
    *(m.format(tmp=tmp_path) for m in more),
  )
  assert result.returncode == 1
  assert 'Traceback' not in result.stderr, result.stderr
  assert result.stderr.strip().splitlines()[-1] == (
    f"No checkpoint at '{missing}'"
  )
  assert os.listdir(tmp_path) == []  # Nothing written.


def test_a_bad_verdict_rule_is_a_usage_error(tmp_path):
  result = _run(
    'rat_suite.scripts.campaign',
    f'--workdir={tmp_path}',
    '--protocol=paper',
    '--report',
    '--verdict_confidence=1.5',
  )
  assert result.returncode == 1
  assert 'Traceback' not in result.stderr, result.stderr
  assert result.stderr.strip().splitlines()[-1] == (
    'Rule.confidence must lie strictly between 0.5 and 1, got 1.5.'
  )
  assert os.listdir(tmp_path) == []  # Nothing written.


def test_train_rejects_a_broken_config(tmp_path):
  result = _run(
    'rat_suite.scripts.train',
    '--config=configs/quick.py',
    f'--workdir={tmp_path}',
    '--config.ars.top_directions=99',
  )
  assert result.returncode != 0
  assert 'top_directions' in result.stderr


@pytest.mark.parametrize(
  'script,override,expected',
  [
    (
      'train',
      '--config.num_epochs=1',
      "--config.num_epochs=1: the config has no field 'num_epochs'; its "
      'fields: arena, ars, backend,',
    ),
    (
      'train',
      '--config.ars.epochs=1',
      "--config.ars.epochs=1: config.ars has no field 'epochs'; its fields: "
      'noise, num_directions, num_epochs,',
    ),
    (
      'train',
      '--config.ars.num_epochs=x',
      'flag --config.ars.num_epochs=x: invalid literal for int()',
    ),
    (
      'train_ppo',
      '--config.ppo.no_such=1',
      "--config.ppo.no_such=1: config.ppo has no field 'no_such'; its fields:",
    ),
  ],
)
def test_a_bad_config_override_is_one_line_naming_it(
  tmp_path, script, override, expected
):
  """A field the config lacks is absl's one-line flags error with the
  fields there are, not ml_collections' traceback; a bad value too."""
  config = 'configs/quick.py' if script == 'train' else 'configs/ppo_joint.py'
  result = _run(
    f'rat_suite.scripts.{script}',
    f'--config={config}',
    override,
    f'--workdir={tmp_path}',
  )
  assert result.returncode == 1
  assert 'Traceback' not in result.stderr, result.stderr
  assert result.stderr.startswith('FATAL Flags parsing error: ' + expected), (
    result.stderr
  )
  assert not os.listdir(tmp_path)  # Stopped before any work.


def test_which_override_names_no_field():
  from rat_suite import scripts  # pylint: disable=g-import-not-at-top

  unknown = scripts._unknown_override  # pylint: disable=protected-access
  quick = str(ROOT / 'configs' / 'quick.py')
  bezier = str(ROOT / 'configs' / 'ars_bezier.py')  # Takes a task.
  fields = "config.ars has no field 'nope'; its fields: noise, num_directions,"
  for argv, arg in (
    (
      ['train', f'--config={quick}', '--config.ars.nope=1'],
      '--config.ars.nope=1',
    ),
    (
      ['train', '--config', quick, '--config.ars.nope', '1'],
      '--config.ars.nope',
    ),
    (
      ['t', f'--config={bezier}:planks', '--config.ars.nope=1'],
      '--config.ars.nope=1',
    ),
  ):
    found = unknown(argv)
    assert found is not None and found.startswith(f'{arg}: {fields}'), found
  # Every override names a field, or no config file: nothing to name here
  # (ml_collections' own error stands).
  assert (
    unknown(['t', f'--config={quick}', '--config.ars.num_epochs=2']) is None
  )
  assert unknown(['t', '--config.ars.nope=1']) is None


def test_scripts_are_quiet_on_a_headless_machine(tmp_path):
  # No GLFW error about a missing display, no deprecation warning.
  workdir = tmp_path / 'run'
  runs = [
    _run(
      'rat_suite.scripts.train',
      '--config=configs/quick.py',
      f'--workdir={workdir}',
      '--config.ars.num_epochs=1',
      '--config.env.episode_steps=20',
      '--config.backend=serial',
      headless=True,
    )
  ]
  runs.append(
    _run(
      'rat_suite.scripts.evaluate',
      f'--checkpoint={workdir}/checkpoint.npz',
      '--episodes=1',
      headless=True,
    )
  )
  runs.append(
    _run(
      'rat_suite.scripts.benchmark',
      '--steps=50',
      '--repeats=1',
      '--noepoch',
      headless=True,
    )
  )
  for result in runs:
    assert result.returncode == 0, result.stderr
    for noise in ('GLFW', 'DISPLAY', 'Warning'):
      assert noise not in result.stderr, result.stderr


def test_benchmark_prints_its_figures():
  result = _run(
    'rat_suite.scripts.benchmark',
    '--steps=200',
    '--repeats=1',
    '--breakdown',
    '--compare_task=logs',
    '--floor_seconds=0.2',
    '--num_workers=2',
    '--num_directions=1',
    '--episode_steps=50',
    '--epoch_repeats=1',
  )
  assert result.returncode == 0, result.stderr
  for text in (
    'raw mujoco.mj_step',
    'raw mujoco.mj_step, 2 processes at once',
    "raw mujoco.mj_step on 'logs'",
    'composer env.step',
    'batched ARS rollouts',
    'MuJoCo batch step (physics)',
    'step rule before physics',
    'step rule after physics',
    'total',
    'ARS epoch (3 episodes x 50 steps',
    'measured (2 processes of mj_step at once)',
    '2 x one core:',
  ):
    assert text in result.stdout


def test_the_benchmark_floor_is_measured_and_beside_the_naive_one():
  from rat_suite.scripts import benchmark  # pylint: disable=g-import-not-at-top

  # 2 processes at once give 1.5x one core: the measured floor is 4/3 of
  # the naive one, and the epoch reaches more of it.
  text = benchmark.floor_summary(
    epoch_s=2.0,
    physics_steps=150_000,
    workers=2,
    parallel_rate=75_000.0,
    one_core_rate=50_000.0,
  )
  assert text == (
    'raw physics floor 2.00 s measured (2 processes of mj_step at once), '
    '1.00 of it reached; 2 x one core: 1.50 s, 0.75 of it'
  )
  with benchmark.ParallelRawPhysics('flat', 'bezier', 20, 2, 0.05) as raw:
    rates = raw.measure()
  assert len(rates) == 2 and all(rate > 0 for rate in rates)


@pytest.mark.parametrize(
  'config_file', sorted(p.name for p in (ROOT / 'configs').glob('*.py'))
)
# ml_collections' loader uses the deprecated load_module(); the scripts
# silence it the same way (rat_suite/scripts/__init__.py).
@pytest.mark.filterwarnings(
  r'ignore:the load_module\(\) method is deprecated:DeprecationWarning'
)
def test_every_config_file_is_valid(config_file):
  from ml_collections import config_flags  # pylint: disable=g-import-not-at-top

  from rat_suite import training  # pylint: disable=g-import-not-at-top

  config = config_flags.config_flags._LoadConfigModule(  # pylint: disable=protected-access
    config_file, str(ROOT / 'configs' / config_file)
  ).get_config()
  if config.get('algorithm') == 'ppo':  # configs/ppo_*.py
    from rat_suite.ppo import rat_env  # pylint: disable=g-import-not-at-top

    rat_env.validate_config(config)
  else:
    training.validate_config(config)
  env = training.make_hooks(config, batch_size=1).make_env()
  assert (
    env.action_spec().shape[-1]
    == {'bezier': 12, 'rahme': 10, 'foot_position': 8, 'joint': 8}[
      config.controller
    ]
  )


@pytest.mark.filterwarnings(
  r'ignore:the load_module\(\) method is deprecated:DeprecationWarning'
)
def test_the_lowered_logs_config_lowers_the_four_tall_logs_only():
  from ml_collections import config_flags  # pylint: disable=g-import-not-at-top

  module = config_flags.config_flags._LoadConfigModule(  # pylint: disable=protected-access
    'lowered', str(ROOT / 'configs' / 'ars_bezier_lowered_logs.py')
  )
  config = module.get_config('0.02')
  assert config.task == 'logs'
  assert list(config.arena.proud_heights) == [0.01] * 3 + [0.02] * 4
  assert list(module.get_config().arena.proud_heights) == (
    [0.01] * 3 + [0.03] * 4
  )
  with pytest.raises(ValueError, match=r'proud height must be in \(0, 0.1\]'):
    module.get_config('0.2')


def test_viewer_loader_and_policy(tmp_path):
  # The script itself imports and defines its flags (absl's --helpfull
  # exits with status 1 after printing them).
  result = _run('rat_suite.scripts.view', '--helpfull')
  assert '--checkpoint' in result.stdout + result.stderr
  from rat_suite import evaluation  # pylint: disable=g-import-not-at-top

  loader, agent = evaluation.viewer_inputs('hills', 'bezier', 'zero', None, 0)
  env = loader()
  time_step = env.reset()
  np.testing.assert_array_equal(agent(time_step), np.zeros(12))
  loader, agent = evaluation.viewer_inputs('flat', 'joint', 'none', None, 0)
  assert agent is None and loader().action_spec().shape == (8,)


def test_setup_cfg_lists_every_package():
  parser = configparser.ConfigParser()
  parser.read(ROOT / 'setup.cfg')
  listed = set(parser['options']['packages'].split())
  folders = {
    '.'.join(p.relative_to(ROOT).parent.parts)
    for p in (ROOT / 'rat_suite').rglob('*.py')
  }
  assert folders <= listed
  for package in folders:  # Regular packages, not namespace ones.
    assert (ROOT / package.replace('.', '/') / '__init__.py').exists(), package
  assert 'rat_suite.third_party_assets' in listed


def test_model_found_through_the_assets_package():
  from rat_suite import assets  # pylint: disable=g-import-not-at-top

  assert assets.rat_xml_path().is_file()
  assert set(rat_suite.ALL) == {'flat', 'planks', 'hills', 'logs', 'random'}


def test_plot_training_writes_a_png(tmp_path):
  pytest.importorskip('matplotlib')  # In the 'test' extra.
  workdir = tmp_path / 'run'
  result = _run(
    'rat_suite.scripts.train',
    '--config=configs/quick.py',
    f'--workdir={workdir}',
    '--config.ars.num_epochs=2',
    '--config.env.episode_steps=20',
    '--config.backend=serial',
  )
  assert result.returncode == 0, result.stderr
  output = tmp_path / 'curve.png'
  result = _run(
    'rat_suite.scripts.plot_training',
    f'--workdirs={workdir}',
    '--baseline=1.2',
    f'--output={output}',
  )
  assert result.returncode == 0, result.stderr
  assert output.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
  result = _run(
    'rat_suite.scripts.plot_training', f'--workdirs={tmp_path / "nothing"}'
  )
  assert result.returncode != 0 and 'progress.csv' in result.stderr


@pytest.mark.parametrize(
  'checkpoint, fixed', [(None, None), ('', None), ('x.npz', 'pure_bezier')]
)
def test_a_script_needs_exactly_one_policy(checkpoint, fixed):
  from rat_suite import evaluation  # pylint: disable=g-import-not-at-top

  with pytest.raises(ValueError, match='exactly one of --checkpoint'):
    evaluation.chosen_policy(checkpoint, fixed)
  with pytest.raises(ValueError, match=r"Unknown task\(s\) \['moon'\]"):
    evaluation.check_tasks(['flat', 'moon'])
