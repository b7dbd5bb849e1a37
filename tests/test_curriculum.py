"""The terrain curriculum: its rule, the arenas' obstacle heights, ARS."""

import csv
import math
import os

import numpy as np
import pytest

import rat_suite
from rat_suite import batched
from rat_suite import training
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import curriculum as curriculum_lib
from rat_suite.ars import trainer

CURRICULUM = curriculum_lib.Curriculum(
  levels=(0.01, 0.02, 0.03),
  pass_metric=1.0,
  promote_share=0.5,
  demote_share=0.25,
)


@pytest.mark.parametrize(
  ('level', 'metrics', 'expected'),
  [
    (0, [1.0, 1.2, 0.3, 0.9], 1),  # 2 of 4 pass (>= 1.0): up.
    (1, [1.0, 0.2, 0.3, 0.9], 1),  # 1 of 4: neither.
    (1, [0.99, 0.2, 0.3, 0.9], 0),  # none: down.
    (2, [5.0, 5.0, 5.0, 5.0], 2),  # at the top: stays.
    (0, [0.0, 0.0], 0),  # at the bottom: stays.
  ],
)
def test_the_rule_by_hand(level, metrics, expected):
  passed = curriculum_lib.passed_share(metrics, CURRICULUM.pass_metric)
  assert curriculum_lib.next_level(level, passed, CURRICULUM) == expected


def test_passed_share():
  assert curriculum_lib.passed_share([1.0, 0.5, 2.0], 1.0) == pytest.approx(
    2 / 3
  )
  assert curriculum_lib.passed_share([], 1.0) == 0.0


@pytest.mark.parametrize(
  ('settings', 'message'),
  [
    (dict(levels=()), 'levels must be a non-empty tuple'),
    (dict(levels=(0.01, float('nan'))), 'levels must be a non-empty tuple'),
    (
      dict(levels=(0.01,), start_level=1),
      r'start_level must be an integer in \[0, 0\]',
    ),
    (
      dict(levels=(0.01,), promote_share=0.0),
      r'promote_share must be in \(0, 1\]',
    ),
    (
      dict(levels=(0.01,), promote_share=0.4, demote_share=0.5),
      r'demote_share must be in \[0, promote_share',
    ),
    (
      dict(levels=(0.01,), pass_metric=float('inf')),
      'pass_metric must be a finite',
    ),
  ],
)
def test_bad_settings_name_the_field(settings, message):
  with pytest.raises(ValueError, match=message):
    curriculum_lib.Curriculum(**settings)


def test_the_edges_of_the_settings_are_allowed():
  # Up only when every rollout passes; never down (demote_share 0, the
  # campaign's 'hold' lever); down exactly where up begins.
  assert curriculum_lib.Curriculum(levels=(1,), promote_share=1.0)
  assert curriculum_lib.Curriculum(levels=(1,), demote_share=0.0)
  assert curriculum_lib.Curriculum(
    levels=(1,), promote_share=0.3, demote_share=0.3
  )
  with pytest.raises(ValueError, match=r'promote_share must be in \(0, 1\]'):
    curriculum_lib.Curriculum(levels=(1,), promote_share=1.5)
  # Levels are kept as a tuple of floats; a level index is an int.
  levels = curriculum_lib.Curriculum(levels=[1, 2]).levels
  assert levels == (1.0, 2.0) and isinstance(levels, tuple)
  assert all(type(v) is float for v in levels)
  for start in (True, 1.0):
    with pytest.raises(ValueError, match='start_level must be an integer'):
      curriculum_lib.Curriculum(levels=(1, 2), start_level=start)


@pytest.mark.parametrize(
  ('settings', 'message'),
  [
    (
      dict(levels=()),
      'config.curriculum.levels must be a non-empty tuple of finite numbers',
    ),
    (
      dict(levels=(1,), pass_metric=math.nan),
      'config.curriculum.pass_metric must be a finite number, got nan',
    ),
    (
      dict(levels=(1,), promote_share=2.0),
      r'config.curriculum.promote_share must be in \(0, 1\], got 2.0',
    ),
    (
      dict(levels=(1,), demote_share=0.6),
      r'config.curriculum.demote_share must be in \[0, promote_share = 0.5\], got 0.6',
    ),
  ],
)
def test_the_messages_name_the_config_field_whole(settings, message):
  with pytest.raises(ValueError, match='^' + message):
    curriculum_lib.Curriculum(**settings)


def test_off_by_default_and_from_config():
  config = training.default_config('bezier', 'logs')
  assert curriculum_lib.Curriculum.from_config(config) is None
  config.curriculum.enabled = True
  config.curriculum.levels = (0.01, 0.02)
  config.curriculum.pass_metric = 1.33
  assert curriculum_lib.Curriculum.from_config(config) == (
    curriculum_lib.Curriculum(levels=(0.01, 0.02), pass_metric=1.33)
  )
  # Every setting is taken from the config, not from the defaults.
  config.curriculum.start_level = 1
  config.curriculum.promote_share = 0.8
  config.curriculum.demote_share = 0.0
  assert curriculum_lib.Curriculum.from_config(config) == (
    curriculum_lib.Curriculum(
      levels=(0.01, 0.02),
      start_level=1,
      pass_metric=1.33,
      promote_share=0.8,
      demote_share=0.0,
    )
  )
  # A curriculum section without 'enabled' is off.
  del config.curriculum['enabled']
  assert curriculum_lib.Curriculum.from_config(config) is None


# ------------------------------------------------------------------ arenas --


def _tall_log_top(env) -> float:
  arena = env.task.arena
  tall = arena.log_positions[-1]
  return arena.ground_height(tall, 0.0)


def test_logs_obstacle_height_moves_the_tall_logs_and_none_restores_them():
  env = rat_suite.load('logs', seed=0, arena_kwargs=dict(max_proud_height=0.04))
  arena = env.task.arena
  assert arena.obstacle_height_limit == 0.04
  env.reset()  # None: the scene as designed, though built 4 cm proud.
  assert _tall_log_top(env) == pytest.approx(0.03)
  first = arena.log_positions[0]
  assert arena.ground_height(first, 0.0) == pytest.approx(0.01)
  env.task.obstacle_height = 0.02
  env.reset()
  assert _tall_log_top(env) == pytest.approx(0.02)
  assert arena.ground_height(first, 0.0) == pytest.approx(0.01)  # 1 cm stay.
  z = env.physics.bind(arena.ground_geoms[-1]).xpos[2]
  assert z == pytest.approx(0.02 - 0.1)  # The world pose moved too.
  env.task.obstacle_height = 0.04
  env.reset()
  assert _tall_log_top(env) == pytest.approx(0.04)
  env.task.obstacle_height = None
  env.reset()
  assert _tall_log_top(env) == pytest.approx(0.03)


def test_obstacle_heights_outside_the_limit_and_on_flat_are_refused():
  env = rat_suite.load('logs', seed=0)
  with pytest.raises(ValueError, match=r'in \[0, 0.03\] m'):
    env.task.obstacle_height = 0.035
  with pytest.raises(ValueError, match='no obstacle height to set'):
    rat_suite.load('flat', seed=0).task.obstacle_height = 0.01
  with pytest.raises(ValueError, match=r'max_proud_height must be in'):
    rat_suite.load('logs', arena_kwargs=dict(max_proud_height=0.02))


def test_random_obstacle_height_is_h_max():
  env = rat_suite.load(
    'random', seed=0, arena_kwargs=dict(max_height_limit=0.03)
  )
  arena = env.task.arena
  env.task.obstacle_height = 0.03
  env.reset()
  tall = arena.layout.heights
  assert tall.max() <= 0.03 and tall.max() > 0.025
  env.task.obstacle_height = None
  env.reset()
  assert arena.layout.heights.max() <= 0.01


def test_the_batched_environment_gives_each_rat_its_height():
  env = batched.BatchedLocomotion(
    lambda: rat_suite.load('logs', arena_kwargs=dict(max_proud_height=0.04)),
    2,
  )
  env.reset(seeds=[0, 0], obstacle_heights=[0.02, None])
  geom = env.task.arena.ground_geoms[-1]
  ids = env._env.physics.bind(geom).element_id  # pylint: disable=protected-access
  tops = [model.geom_pos[ids, 2] + 0.1 for model in env._models]  # pylint: disable=protected-access
  assert tops == pytest.approx([0.02, 0.03])
  with pytest.raises(ValueError, match='one obstacle height per rat'):
    env.reset(seeds=[0, 0], obstacle_heights=[0.02])


def test_an_unraised_limit_leaves_the_logs_scene_bit_for_bit():
  # No obstacle height set: the same episode as ever (the committed results).
  def run(**arena_kwargs):
    env = rat_suite.load('logs', seed=3, arena_kwargs=arena_kwargs)
    env.reset()
    positions = []
    for _ in range(200):
      env.step(np.zeros(12))
      positions.append(env.physics.named.data.qpos[:3].copy())
    return np.array(positions)

  np.testing.assert_array_equal(run(), run(max_proud_height=0.03))


# --------------------------------------------------------------------- ARS --


def _config(levels, pass_metric, start_level=0, epochs=3):
  config = training.default_config('bezier', 'logs')
  config.env.episode_steps = 40
  config.env.settle_steps = 5
  config.ars.num_epochs = epochs
  config.ars.num_directions = 2
  config.ars.top_directions = 1
  config.backend = 'serial'
  config.seed = 1
  config.curriculum.enabled = True
  config.curriculum.levels = tuple(levels)
  config.curriculum.pass_metric = pass_metric
  config.curriculum.start_level = start_level
  return config


def _progress(workdir) -> list[dict]:
  with open(os.path.join(workdir, trainer.PROGRESS_NAME), newline='') as f:
    return list(csv.DictReader(f))


def test_levels_climb_when_every_rollout_passes(tmp_path):
  config = _config((0.01, 0.02, 0.03), pass_metric=-1.0)
  state = training.train(config, str(tmp_path), log=lambda _: None)
  rows = _progress(tmp_path)
  assert [int(r['curriculum_level']) for r in rows] == [0, 1, 2]
  assert [float(r['curriculum_value']) for r in rows] == [0.01, 0.02, 0.03]
  assert [float(r['curriculum_passed']) for r in rows] == [1.0, 1.0, 1.0]
  assert state.curriculum_level == 2  # Capped at the last.
  saved = checkpoint_lib.load_checkpoint(
    os.path.join(tmp_path, trainer.CHECKPOINT_NAME)
  )
  assert saved.curriculum_level == 2


def test_levels_fall_when_no_rollout_passes(tmp_path):
  config = _config((0.01, 0.02, 0.03), pass_metric=100.0, start_level=2)
  state = training.train(config, str(tmp_path), log=lambda _: None)
  assert [int(r['curriculum_level']) for r in _progress(tmp_path)] == [2, 1, 0]
  assert state.curriculum_level == 0


def test_the_epoch_jobs_train_at_the_level_and_validate_at_none():
  config = _config((0.01, 0.02), pass_metric=1.0)
  jobs = trainer.epoch_jobs(config, 0, 0.02)
  assert [j.level for j in jobs if j.sign != 0] == [0.02] * 4
  assert [j.level for j in jobs if j.sign == 0] == [None]


def test_a_resumed_curriculum_run_continues_exactly(tmp_path):
  # Short episodes advance about 0 m: some rollouts pass 0 m, some not.
  config = _config((0.01, 0.02, 0.03), pass_metric=0.0, epochs=4)
  config.curriculum.promote_share = 0.25
  config.curriculum.demote_share = 0.2
  straight = training.train(config, str(tmp_path / 'a'), log=lambda _: None)
  resumed_dir = str(tmp_path / 'b')
  training.train(
    config, resumed_dir, log=lambda _: None, max_epochs_this_call=2
  )
  resumed = training.train(config, resumed_dir, log=lambda _: None)
  np.testing.assert_array_equal(straight.theta, resumed.theta)
  assert straight.curriculum_level == resumed.curriculum_level

  def untimed(workdir):
    timed = ('epoch_time_s', 'wall_time_s')
    return [
      {k: v for k, v in row.items() if k not in timed}
      for row in _progress(workdir)
    ]

  assert untimed(tmp_path / 'a') == untimed(resumed_dir)
  levels = [int(r['curriculum_level']) for r in _progress(resumed_dir)]
  assert len(set(levels)) > 1  # The level moved, so the resume carried it.


def test_a_run_without_a_curriculum_has_no_curriculum_columns(tmp_path):
  config = _config((0.01,), pass_metric=1.0, epochs=1)
  config.curriculum.enabled = False
  training.train(config, str(tmp_path), log=lambda _: None)
  assert 'curriculum_level' not in _progress(tmp_path)[0]


def test_a_curriculum_on_a_scene_without_obstacle_heights_is_refused():
  config = _config((0.01,), pass_metric=1.0)
  config.task = 'flat'
  config.arena = training.arena_defaults('flat')
  with pytest.raises(ValueError, match="the 'flat' arena has no obstacle"):
    training.validate_config(config)
  config = _config((0.01, 0.15), pass_metric=1.0)
  with pytest.raises(ValueError, match='max_proud_height must be in'):
    training.validate_config(config)
  config = _config((-0.01, 0.02), pass_metric=1.0)
  with pytest.raises(ValueError, match=r'levels must be obstacle heights'):
    training.validate_config(config)


def test_training_raises_the_arenas_limit_to_the_top_level():
  config = _config((0.01, 0.035), pass_metric=1.0)
  config.arena.max_proud_height = None
  assert training.task_kwargs(config)['arena_kwargs'] == {
    'max_proud_height': 0.035
  }
  config.curriculum.enabled = False
  assert training.task_kwargs(config)['arena_kwargs'] == {}
