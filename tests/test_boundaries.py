"""Module boundaries the design promises, checked on the source."""

import pathlib

import pytest

from rat_suite import training

ROOT = pathlib.Path(__file__).resolve().parents[1]


# Which package may import which: tests/test_import_boundaries.py.


def test_both_drivers_run_the_tasks_one_step_rule():
  # No second copy of the task's rules: the batched environment and the
  # composer task's hooks both drive a `StepRule` the task builds, through
  # its two halves, and neither restates a rule's numbers.
  for path in ('batched.py', 'tasks/locomotion.py'):
    source = (ROOT / 'rat_suite' / path).read_text()
    for call in ('.before_physics(', '.after_physics(', '.begin_episode('):
      assert call in source, (path, call)
    for restated in (
      'velocity_threshold',
      'min_up_z',
      'cos(',
      'arccos',
      'filter_command',
      'servo_commands',
      'joint_targets_batch(',
    ):
      assert restated not in source, (path, restated)
  batched_source = (ROOT / 'rat_suite' / 'batched.py').read_text()
  assert 'task.make_step_rule(' in batched_source
  assert 'kernels.' not in batched_source
  assert not (ROOT / 'rat_suite' / 'rollout.py').exists()


def test_a_config_made_for_one_scene_runs_another():
  config = training.default_config('bezier', 'random')
  config.task = 'planks'
  # random's own arena settings, at their defaults, are dropped...
  assert training.arena_settings(config) == {}
  # ... a changed one that planks does not take is an error naming it ...
  config.arena.max_height = 0.02
  with pytest.raises(ValueError, match='max_height'):
    training.arena_settings(config)
  # ... and one that planks does take reaches it.
  config = training.default_config('bezier', 'planks')
  config.arena.height = 0.02
  assert training.arena_settings(config) == {'height': 0.02}
