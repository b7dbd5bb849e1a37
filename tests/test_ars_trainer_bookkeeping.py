"""The trainer's bookkeeping, epoch after epoch, against hand-worked values.

A scripted backend returns known results for each epoch's jobs (returns,
uneven episode lengths, metrics, falls, state samples), so that every
number the trainer derives (theta after each update, the normaliser, best
and last, progress.csv, wall time, total steps) can be worked out here by
hand, across five epochs, a resumed run, a lost epoch and a stop. The
environment is a tiny dm_env used only for its sizes and fingerprint.
"""

import csv
import json
import math
import os
import shutil
import signal

import dm_env
from dm_env import specs
import numpy as np
import pytest

from rat_suite.ars import backends
from rat_suite.ars import checkpoint
from rat_suite.ars import config as config_lib
from rat_suite.ars import normalizer
from rat_suite.ars import rollouts
from rat_suite.ars import trainer
from rat_suite.ars import update
from rat_suite.common import run_files
from rat_suite.common import seeding
from rat_suite.common import stops

OBS, ACT = 3, 2
EPOCHS = 5
ALPHA, NOISE, STD_FLOOR = 0.125, 0.25, 1e-5

# Per epoch: the two validation rollouts' metrics; their means 0.5, 0.1875,
# 0.875, 0.875 (a tie: not better), 0.125, so the best is epoch 2's.
VALIDATION_METRICS = [
  (0.375, 0.625),
  (0.125, 0.25),
  (1.0, 0.75),
  (0.875, 0.875),
  (0.0, 0.25),
]
EVAL_ADVANCE = [0.5, 0.1875, 0.875, 0.875, 0.125]
# The largest metric of a training rollout (direction 1, sign -).
TRAINING_MAX_METRIC = [0.3, 0.5, 0.7, 0.8125, 1.125]
# The largest of all the epoch's rollouts, validation ones included.
MAX_ADVANCE = [0.625, 0.5, 1.0, 0.875, 1.125]
# Episode lengths: direction 0 10 steps, direction 1 11, validation 7 and 8.
STEPS_PER_EPOCH = 10 + 10 + 11 + 11 + 7 + 8


class _Still(dm_env.Environment):
  """A 3-D observation, a 2-D action: only its sizes are used."""

  closed = 0

  def reset(self):
    return dm_env.restart(np.zeros(OBS))

  def step(self, action):
    return dm_env.termination(0.0, np.zeros(OBS))

  def observation_spec(self):
    return specs.Array((OBS,), np.float64)

  def action_spec(self):
    return specs.BoundedArray((ACT,), np.float64, -1.0, 1.0)

  def close(self):
    _Still.closed += 1


def _seed_env(env, seed):
  del env, seed


def _make_env():
  return rollouts.SerialBatch(_Still, 1, _seed_env)


def _reset(env, env_ids, seeds):
  return env.reset(env_ids, seeds)


def _flatten(observation):
  return np.asarray(observation, dtype=np.float64)


def _twin_a(env):
  assert isinstance(env, rollouts.SerialBatch)  # The probe environment.
  return 'twin-test-a'


def _twin_b(env):
  del env
  return 'twin-test-b'


HOOKS = rollouts.EnvironmentHooks(
  make_env=_make_env,
  flatten=_flatten,
  reset_with_seeds=_reset,
  fingerprint=_twin_a,
)


def _config(reward_std='kept_rewards', step_along='unit', epochs=EPOCHS):
  config = config_lib.ars_config()
  config.ars.num_epochs = epochs
  config.ars.num_directions = 2
  config.ars.top_directions = 2
  config.ars.step_size = ALPHA
  config.ars.noise = NOISE
  config.ars.std_floor = STD_FLOOR
  config.ars.validation_episodes = 2
  config.ars.reward_std = reward_std
  config.ars.step_along = step_along
  config.seed = 11
  config.backend = 'serial'
  config.task = 'task-x'
  config.controller = 'controller-y'
  return config


def _samples(epoch, direction, sign):
  """The states a training rollout saw: (2 + direction, OBS), uneven."""
  rows = 2 + direction
  base = 7.0 * epoch + 3.0 * direction + (sign > 0)
  return base + 0.25 * np.arange(rows * OBS, dtype=np.float64).reshape(
    rows, OBS
  )


class ScriptedBackend(backends.Backend):
  """Known results for the jobs of epoch first_epoch, first_epoch + 1, ...

  Direction 0: returns 3 + e (+) and 1 + e (-); direction 1: e (+) and
  2 + e (-). Validation rollout k: return 10 e + 2 k. One validation rollout
  falls in epoch 1; a training one falls in epoch 3 (not an evaluation
  fall).
  """

  def __init__(self, first_epoch=0, fail_in_epoch=None, error=None):
    self.epoch = first_epoch
    self.fail_in_epoch = fail_in_epoch
    self.error = error
    self.payloads = []
    self.jobs = []
    self.closed = 0
    self.terminated = 0

  @property
  def num_workers(self):
    return 1

  def close(self):
    self.closed += 1

  def terminate(self):
    self.terminated += 1

  def run(self, payload, jobs):
    e = self.epoch
    if e == self.fail_in_epoch:
      raise self.error
    self.payloads.append(payload)
    self.jobs.append(list(jobs))
    results = []
    k = 0
    for job in jobs:
      if job.sign == 0:
        results.append(
          rollouts.RolloutResult(
            total_reward=10.0 * e + 2 * k,
            steps=7 + k,
            metric=VALIDATION_METRICS[e][k],
            terminated=(e == 1 and k == 1),
            observation_stats=None,
          )
        )
        k += 1
        continue
      i, s = job.direction_index, job.sign
      reward = {(0, 1): 3, (0, -1): 1, (1, 1): 0, (1, -1): 2}[(i, s)] + e
      results.append(
        rollouts.RolloutResult(
          total_reward=float(reward),
          steps=10 + i,
          metric=TRAINING_MAX_METRIC[e] if (i, s) == (1, -1) else 0.0,
          terminated=(e == 3 and i == 0),
          observation_stats=(
            normalizer.stats_from_batch(_samples(e, i, s))
            if job.collect_stats
            else None
          ),
        )
      )
    self.epoch += 1
    return results


class _Clock:
  """time.perf_counter that advances 2 s a call: each epoch takes 2 s."""

  def __init__(self):
    self.now = 100.0

  def perf_counter(self):
    self.now += 2.0
    return self.now


@pytest.fixture(autouse=True)
def _fake_clock(monkeypatch):
  monkeypatch.setattr(trainer, 'time', _Clock())


def _step_scale(reward_std, step_along):
  # Kept: both directions (b = 2), in index order. Rewards (3, 1) and (0, 2)
  # plus e: differences 2 and -2, whatever the epoch.
  sigma = {
    # std of (3, 0, 1, 2): sqrt(1.25).
    'kept_rewards': math.sqrt(1.25),
    # std of (2, -2).
    'differences': 2.0,
    # std of (4, 2) (+ 2e each).
    'sums': 1.0,
  }[reward_std]
  scale = ALPHA / (2 * sigma)
  if step_along == 'perturbation':
    scale *= NOISE
  return sigma, scale


def _expected_thetas(config, reward_std='kept_rewards', step_along='unit'):
  """theta at the start of each epoch, and after the last one."""
  _, scale = _step_scale(reward_std, step_along)
  theta = np.zeros((OBS, ACT))
  thetas = [theta]
  for e in range(EPOCHS):
    d = update.epoch_directions(config.seed, e, 2, (OBS, ACT))
    theta = theta + scale * (2.0 * d[0] - 2.0 * d[1])
    thetas.append(theta)
  return thetas


def _expected_stats(epochs):
  """The statistics of every training state of epochs 0 .. epochs - 1."""
  rows = [
    _samples(e, i, s) for e in range(epochs) for i in range(2) for s in (1, -1)
  ]
  if not rows:
    return 0, np.zeros(OBS), np.zeros(OBS)
  data = np.concatenate(rows)
  mean = data.mean(axis=0)
  return len(data), mean, ((data - mean) ** 2).sum(axis=0)


def _assert_stats(stats, epochs):
  count, mean, m2 = _expected_stats(epochs)
  assert stats.count == count
  np.testing.assert_allclose(stats.mean, mean, rtol=1e-12, atol=1e-12)
  np.testing.assert_allclose(stats.m2, m2, rtol=1e-11)


def _progress(workdir):
  with open(os.path.join(workdir, trainer.PROGRESS_NAME)) as f:
    reader = csv.DictReader(f)
    assert tuple(reader.fieldnames) == trainer.PROGRESS_FIELDS
    return list(reader)


def _assert_progress_rows(rows, reward_std='kept_rewards'):
  sigma, _ = _step_scale(reward_std, 'unit')
  assert [int(r['epoch']) for r in rows] == list(range(EPOCHS))
  for e, row in enumerate(rows):
    assert float(row['mean_return']) == 1.5 + e  # (3 + 1 + 0 + 2) / 4 + e
    assert float(row['max_return']) == 3.0 + e
    assert float(row['max_advance']) == MAX_ADVANCE[e]
    assert float(row['eval_return']) == 10.0 * e + 1.0  # Mean of 10e, 10e+2.
    assert float(row['eval_advance']) == EVAL_ADVANCE[e]
    assert row['eval_fell'] == str(e == 1)
    assert float(row['sigma_r']) == pytest.approx(sigma, rel=1e-15)
    assert int(row['steps']) == STEPS_PER_EPOCH
    assert int(row['total_steps']) == STEPS_PER_EPOCH * (e + 1)
    assert float(row['epoch_time_s']) == 2.0
    assert float(row['wall_time_s']) == 2.0 * (e + 1)


def _quiet(_):
  pass


@pytest.mark.parametrize(
  'reward_std, step_along',
  [
    ('kept_rewards', 'unit'),
    ('differences', 'unit'),
    ('sums', 'perturbation'),
  ],
)
def test_five_epochs_by_hand(tmp_path, reward_std, step_along):
  config = _config(reward_std, step_along)
  backend = ScriptedBackend()
  workdir = str(tmp_path)
  state = trainer.train(config, workdir, HOOKS, backend=backend, log=_quiet)
  thetas = _expected_thetas(config, reward_std, step_along)

  assert state.epoch == EPOCHS
  np.testing.assert_allclose(state.theta, thetas[EPOCHS], rtol=1e-12)
  _assert_stats(state.stats, EPOCHS)
  # Best: epoch 2's evaluation (0.875; epoch 3's equal one is no better),
  # which ran theta and the statistics as they were at the start of epoch 2.
  assert state.best_epoch == 2
  assert state.best_distance == 0.875
  np.testing.assert_allclose(state.best_theta, thetas[2], rtol=1e-12)
  _assert_stats(state.best_stats, 2)
  assert state.wall_time_s == 2.0 * EPOCHS
  # The backend was handed in: training does not close it.
  assert (backend.closed, backend.terminated) == (0, 0)

  # What each epoch handed the backend.
  sigma, _ = _step_scale(reward_std, step_along)
  for e, (payload, jobs) in enumerate(zip(backend.payloads, backend.jobs)):
    np.testing.assert_allclose(payload.theta, thetas[e], rtol=1e-12)
    _assert_stats(payload.stats, e)
    np.testing.assert_array_equal(
      payload.directions, update.epoch_directions(11, e, 2, (OBS, ACT))
    )
    assert (payload.noise, payload.std_floor) == (NOISE, STD_FLOOR)
    seeds = [seeding.terrain_seed(11, e, i, 'per_epoch') for i in range(2)]
    assert jobs == [
      backends.RolloutJob(0, 1, seeds[0]),
      backends.RolloutJob(0, -1, seeds[0]),
      backends.RolloutJob(1, 1, seeds[1]),
      backends.RolloutJob(1, -1, seeds[1]),
      backends.RolloutJob(-1, 0, seeding.validation_seed(11, 0), False),
      backends.RolloutJob(-1, 0, seeding.validation_seed(11, 1), False),
    ]
  assert len(backend.jobs) == EPOCHS

  rows = _progress(workdir)
  _assert_progress_rows(rows, reward_std)
  assert float(rows[0]['sigma_r']) == pytest.approx(sigma, rel=1e-15)

  # The file on disk is the returned state, with the names of the run.
  saved = checkpoint.load_checkpoint(os.path.join(workdir, 'checkpoint.npz'))
  assert saved.epoch == EPOCHS and saved.best_epoch == 2
  assert saved.theta.tobytes() == state.theta.tobytes()
  assert saved.best_theta.tobytes() == state.best_theta.tobytes()
  assert saved.twin_fingerprint == 'twin-test-a'
  assert (saved.task_name, saved.controller_name) == ('task-x', 'controller-y')
  # As JSON keeps it (a tuple setting is a list there).
  assert saved.config == json.loads(run_files.config_json(config))
  assert saved.wall_time_s == 10.0
  assert sorted(os.listdir(workdir)) == [
    'checkpoint.npz',
    'config.json',
    'progress.csv',
  ]


def test_a_run_resumed_twice_is_the_same_run(tmp_path):
  config = _config()
  workdir = str(tmp_path)
  first = trainer.train(
    config,
    workdir,
    HOOKS,
    backend=ScriptedBackend(),
    log=_quiet,
    max_epochs_this_call=2,
  )
  assert first.epoch == 2
  assert [int(r['epoch']) for r in _progress(workdir)] == [0, 1]
  assert first.best_epoch == 0 and first.best_distance == 0.5

  lines = []
  second = trainer.train(
    config,
    workdir,
    HOOKS,
    backend=ScriptedBackend(first_epoch=2),
    log=lines.append,
    max_epochs_this_call=1,
  )
  path = os.path.join(workdir, 'checkpoint.npz')
  assert lines[0] == f'Resuming {path} after epoch 2.'
  assert len(lines) == 2 and lines[1].startswith('epoch    3/5 |')
  assert second.epoch == 3

  backend = ScriptedBackend(first_epoch=3)
  state = trainer.train(config, workdir, HOOKS, backend=backend, log=_quiet)
  assert len(backend.jobs) == 2  # Epochs 3 and 4 only.
  thetas = _expected_thetas(config)
  np.testing.assert_allclose(state.theta, thetas[EPOCHS], rtol=1e-12)
  np.testing.assert_allclose(state.best_theta, thetas[2], rtol=1e-12)
  _assert_stats(state.stats, EPOCHS)
  _assert_stats(state.best_stats, 2)
  assert (state.best_epoch, state.best_distance) == (2, 0.875)
  # Wall time and total steps carry on from the checkpoint and the CSV.
  assert state.wall_time_s == 10.0
  _assert_progress_rows(_progress(workdir))

  # A finished run runs nothing more.
  idle = ScriptedBackend(first_epoch=5)
  again = trainer.train(config, workdir, HOOKS, backend=idle, log=_quiet)
  assert idle.jobs == [] and again.epoch == EPOCHS
  _assert_progress_rows(_progress(workdir))


def test_the_row_of_an_epoch_lost_before_its_checkpoint_is_dropped(tmp_path):
  config = _config()
  workdir = str(tmp_path)
  path = os.path.join(workdir, 'checkpoint.npz')
  trainer.train(
    config,
    workdir,
    HOOKS,
    backend=ScriptedBackend(),
    log=_quiet,
    max_epochs_this_call=2,
  )
  shutil.copy(path, tmp_path / 'epoch2.npz')
  trainer.train(
    config,
    workdir,
    HOOKS,
    backend=ScriptedBackend(first_epoch=2),
    log=_quiet,
    max_epochs_this_call=1,
  )
  assert len(_progress(workdir)) == 3
  # Killed after the row of epoch 2 and before its checkpoint.
  shutil.copy(tmp_path / 'epoch2.npz', path)
  os.remove(tmp_path / 'epoch2.npz')
  state = trainer.train(
    config, workdir, HOOKS, backend=ScriptedBackend(2), log=_quiet
  )
  _assert_progress_rows(_progress(workdir))
  np.testing.assert_allclose(
    state.theta, _expected_thetas(config)[EPOCHS], rtol=1e-12
  )


def test_no_epoch_this_call_writes_no_checkpoint(tmp_path):
  backend = ScriptedBackend()
  state = trainer.train(
    _config(),
    str(tmp_path),
    HOOKS,
    backend=backend,
    log=_quiet,
    max_epochs_this_call=0,
  )
  assert state.epoch == 0 and backend.jobs == []
  assert state.best_epoch == -1 and state.best_distance == -math.inf
  assert state.theta.tobytes() == np.zeros((OBS, ACT)).tobytes()
  assert state.stats.count == 0
  assert (state.task_name, state.controller_name) == ('task-x', 'controller-y')
  assert state.twin_fingerprint == 'twin-test-a'
  assert os.listdir(tmp_path) == ['config.json']


def test_the_probe_environment_is_closed(tmp_path):
  before = _Still.closed
  trainer.train(
    _config(epochs=1),
    str(tmp_path),
    HOOKS,
    backend=ScriptedBackend(),
    log=_quiet,
  )
  assert _Still.closed == before + 1


def test_a_resume_keeps_this_calls_resumable_changes(tmp_path):
  trainer.train(
    _config(epochs=2),
    str(tmp_path),
    HOOKS,
    backend=ScriptedBackend(),
    log=_quiet,
  )
  more = _config(epochs=4)
  state = trainer.train(
    more, str(tmp_path), HOOKS, backend=ScriptedBackend(2), log=_quiet
  )
  assert state.epoch == 4
  assert state.config['ars']['num_epochs'] == 4
  saved = checkpoint.load_checkpoint(tmp_path / 'checkpoint.npz')
  assert saved.config['ars']['num_epochs'] == 4
  with open(tmp_path / 'config.json') as f:
    assert '"num_epochs": 4' in f.read()


def test_a_resume_with_another_config_or_twin_is_refused(tmp_path):
  workdir = str(tmp_path)
  trainer.train(
    _config(epochs=1), workdir, HOOKS, backend=ScriptedBackend(), log=_quiet
  )
  path = os.path.join(workdir, 'checkpoint.npz')
  other = _config(epochs=2)
  other.ars.step_size = 0.5
  with pytest.raises(checkpoint.CheckpointMismatchError) as caught:
    trainer.train(other, workdir, HOOKS, backend=ScriptedBackend(1))
  assert str(caught.value).startswith(
    f'{path} belongs to a run with another config (ars.step_size: '
    'checkpoint 0.125, config 0.5).'
  )
  twin_b = rollouts.EnvironmentHooks(
    make_env=_make_env,
    flatten=_flatten,
    reset_with_seeds=_reset,
    fingerprint=_twin_b,
  )
  with pytest.raises(checkpoint.CheckpointMismatchError) as caught:
    trainer.train(
      _config(epochs=2), workdir, twin_b, backend=ScriptedBackend(1)
    )
  assert str(caught.value).startswith(
    f'{path} was trained on twin twin-test-a; this code builds twin '
    'twin-test-b.'
  )
  # A checkpoint of another shape names both.
  wide = rollouts.EnvironmentHooks(
    make_env=_make_env,
    flatten=lambda o: np.concatenate([_flatten(o)] * 2, axis=-1),
    reset_with_seeds=_reset,
    fingerprint=_twin_a,
  )
  with pytest.raises(checkpoint.CheckpointMismatchError) as caught:
    trainer.train(_config(epochs=2), workdir, wide, backend=ScriptedBackend(1))
  assert 'theta of shape (3, 2) (obs 3, action 2)' in str(caught.value)
  assert 'expect theta of shape (6, 2) (obs 6, action 2)' in str(caught.value)
  # Nothing of the run was changed by the refusals.
  assert checkpoint.load_checkpoint(path).epoch == 1
  assert len(_progress(workdir)) == 1


def test_no_fingerprint_hook_stores_none(tmp_path):
  hooks = rollouts.EnvironmentHooks(
    make_env=_make_env, flatten=_flatten, reset_with_seeds=_reset
  )
  state = trainer.train(
    _config(epochs=1),
    str(tmp_path),
    hooks,
    backend=ScriptedBackend(),
    log=_quiet,
  )
  assert state.twin_fingerprint == ''
  assert checkpoint.load_checkpoint(tmp_path / 'checkpoint.npz').epoch == 1


def test_a_stop_in_an_epoch_notes_where_and_keeps_the_checkpoint(tmp_path):
  workdir = str(tmp_path)
  backend = ScriptedBackend(
    fail_in_epoch=3, error=stops.Stopped(signal.SIGTERM)
  )
  with pytest.raises(stops.Stopped) as caught:
    trainer.train(_config(), workdir, HOOKS, backend=backend, log=_quiet)
  assert caught.value.__notes__ == [
    f'in epoch 4 of 5 of {workdir} (its checkpoint holds epochs 1-3)'
  ]
  # The caller's backend is the caller's to end.
  assert (backend.closed, backend.terminated) == (0, 0)
  assert checkpoint.load_checkpoint(tmp_path / 'checkpoint.npz').epoch == 3
  assert len(_progress(workdir)) == 3
  # The stopped run resumes to the same run.
  state = trainer.train(
    _config(), workdir, HOOKS, backend=ScriptedBackend(3), log=_quiet
  )
  np.testing.assert_allclose(
    state.theta, _expected_thetas(_config())[EPOCHS], rtol=1e-12
  )
  _assert_progress_rows(_progress(workdir))


def test_a_stop_in_the_first_epoch_notes_nothing_yet(tmp_path):
  workdir = str(tmp_path)
  backend = ScriptedBackend(fail_in_epoch=0, error=stops.Stopped(signal.SIGINT))
  with pytest.raises(stops.Stopped) as caught:
    trainer.train(_config(), workdir, HOOKS, backend=backend, log=_quiet)
  assert caught.value.__notes__ == [
    f'in epoch 1 of 5 of {workdir} (its checkpoint holds nothing yet)'
  ]


def test_other_errors_get_no_note(tmp_path):
  backend = ScriptedBackend(fail_in_epoch=1, error=RuntimeError('boom'))
  with pytest.raises(RuntimeError, match='^boom$') as caught:
    trainer.train(_config(), str(tmp_path), HOOKS, backend=backend, log=_quiet)
  assert not hasattr(caught.value, '__notes__')


def test_its_own_backend_is_closed_after_training(tmp_path, monkeypatch):
  made = []

  def make_backend(name, hooks, num_workers, ray_address, log):
    assert (name, hooks, num_workers, ray_address) == ('serial', HOOKS, 3, '')
    assert log is _quiet
    made.append(ScriptedBackend())
    return made[-1]

  monkeypatch.setattr(backends, 'make_backend', make_backend)
  config = _config()
  config.num_workers = 3
  state = trainer.train(config, str(tmp_path), HOOKS, log=_quiet)
  assert state.epoch == EPOCHS and len(made[0].jobs) == EPOCHS
  assert (made[0].closed, made[0].terminated) == (1, 0)


def test_its_own_backend_is_ended_on_a_stop(tmp_path, monkeypatch):
  made = []

  def make_backend(name, hooks, num_workers, ray_address, log):
    del name, hooks, num_workers, ray_address, log
    made.append(
      ScriptedBackend(fail_in_epoch=1, error=stops.Stopped(signal.SIGTERM))
    )
    return made[-1]

  monkeypatch.setattr(backends, 'make_backend', make_backend)
  with pytest.raises(stops.Stopped) as caught:
    trainer.train(_config(), str(tmp_path), HOOKS, log=_quiet)
  assert (made[0].closed, made[0].terminated) == (0, 1)
  assert caught.value.__notes__ == [
    f'in epoch 2 of 5 of {tmp_path} (its checkpoint holds epoch 1)'
  ]


def test_a_failed_checkpoint_write_names_it_and_the_run_resumes(
  tmp_path, monkeypatch
):
  workdir = str(tmp_path)
  path = os.path.join(workdir, 'checkpoint.npz')
  real_save = checkpoint.save_checkpoint

  def save(target, state):
    if state.epoch == 3:
      raise OSError(28, 'No space left on device')
    real_save(target, state)

  monkeypatch.setattr(checkpoint, 'save_checkpoint', save)
  with pytest.raises(run_files.WriteError) as caught:
    trainer.train(
      _config(), workdir, HOOKS, backend=ScriptedBackend(), log=_quiet
    )
  assert str(caught.value) == f'cannot write {path}: No space left on device'
  assert caught.value.__notes__ == [
    f'in epoch 3 of 5 of {workdir} (its checkpoint holds epochs 1-2)'
  ]
  monkeypatch.setattr(checkpoint, 'save_checkpoint', real_save)
  assert checkpoint.load_checkpoint(path).epoch == 2
  # The row of epoch 2 was written before the checkpoint failed.
  assert len(_progress(workdir)) == 3
  assert sorted(os.listdir(workdir)) == [
    'checkpoint.npz',
    'config.json',
    'progress.csv',
  ]
  state = trainer.train(
    _config(), workdir, HOOKS, backend=ScriptedBackend(2), log=_quiet
  )
  assert state.epoch == EPOCHS
  _assert_progress_rows(_progress(workdir))


def test_the_console_line_of_an_epoch():
  log = trainer.EpochLog(
    epoch=2,
    mean_return=12.345,
    max_return=-3.25,
    max_advance=1.234,
    eval_return=0.0,
    eval_advance=0.875,
    eval_fell=True,
    sigma_r=1.0,
    steps=57_499,
    total_steps=0,
    epoch_time_s=12.34,
    wall_time_s=0.0,
  )
  # 7 epochs left of 12.34 s: 86.38 s, 1.4 min; 57,499 steps are 57k.
  assert trainer.format_log(log, 10) == (
    'epoch    3/10 | return mean     12.3 max     -3.2 | max advance '
    ' 1.23 m | eval  0.88 m (fell) |     57k steps in  12.3 s | left 1.4 min'
  )
  import dataclasses  # pylint: disable=g-import-not-at-top

  calm = dataclasses.replace(log, eval_fell=False, epoch_time_s=4.0)
  # 14 epochs left of 4 s: 56 s.
  assert trainer.format_log(calm, 17).endswith(
    '| eval  0.88 m |     57k steps in   4.0 s | left 56 s'
  )
  # 60 s exactly is a minute; 3600 s an hour.
  assert trainer.format_log(calm, 18).endswith('left 1.0 min')
  assert trainer.format_log(calm, 903).endswith('left 1.0 h')
  assert trainer.format_log(calm, 902).endswith('left 59.9 min')
  assert trainer.format_log(calm, 3).endswith('left 0 s')


def test_validation_episodes_of_a_config_from_before_the_setting():
  config = _config()
  assert trainer.validation_episodes(config) == 2
  del config.ars['validation_episodes']
  assert trainer.validation_episodes(config) == 1


def test_the_console_line_rounds_hours_and_thousands():
  log = trainer.EpochLog(
    epoch=0,
    mean_return=0.0,
    max_return=0.0,
    max_advance=0.0,
    eval_return=0.0,
    eval_advance=0.0,
    eval_fell=False,
    sigma_r=1.0,
    steps=999_600,
    total_steps=0,
    epoch_time_s=4861.0,
    wall_time_s=0.0,
  )
  # One epoch left of 4861 s: 1.3503 h; 999,600 steps are 999.6k.
  assert trainer.format_log(log, 2).endswith(
    '|   1000k steps in 4861.0 s | left 1.4 h'
  )


def test_the_initial_state():
  config = config_lib.ars_config()
  state = trainer.initial_state(config, 3, 2)
  assert state.epoch == 0 and state.best_epoch == -1
  assert state.best_distance == -math.inf
  np.testing.assert_array_equal(state.theta, np.zeros((3, 2)))
  np.testing.assert_array_equal(state.best_theta, np.zeros((3, 2)))
  assert state.stats.count == 0 and state.best_stats.count == 0
  np.testing.assert_array_equal(state.stats.mean, np.zeros(3))
  # A config without a task or controller names none.
  assert (state.task_name, state.controller_name) == ('', '')
  assert state.twin_fingerprint == ''
  assert state.wall_time_s == 0.0
  assert state.config == json.loads(run_files.config_json(config))
  named = trainer.initial_state(_config(), 3, 2, 'twin-x')
  assert (named.task_name, named.controller_name) == ('task-x', 'controller-y')
  assert named.twin_fingerprint == 'twin-x'


def test_run_epoch_alone_counts_its_own_steps():
  config = _config()
  state = trainer.initial_state(config, OBS, ACT)
  new_state, log = trainer.run_epoch(state, config, ScriptedBackend())
  assert new_state.epoch == 1
  assert log.steps == log.total_steps == STEPS_PER_EPOCH
  assert log.epoch == 0 and log.wall_time_s == new_state.wall_time_s == 2.0


def test_a_work_directory_that_cannot_be_made_names_it(tmp_path):
  blocker = tmp_path / 'file'
  blocker.write_text('')
  workdir = str(blocker / 'run')
  with pytest.raises(run_files.WriteError) as caught:
    trainer.train(_config(), workdir, HOOKS, backend=ScriptedBackend())
  assert str(caught.value) == f'cannot write {workdir}: Not a directory'
