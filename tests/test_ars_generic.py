"""ARS knows no rat: it trains any dm_env, and survives a killed worker."""

import os
import signal
import threading
import time

import dm_env
from dm_env import specs
import numpy as np

from rat_suite import training
from rat_suite.ars import backends
from rat_suite.ars import config as config_lib
from rat_suite.ars import rollouts
from rat_suite.ars import trainer


class PointToTarget(dm_env.Environment):
  """A 1-D point that should sit at x = 0.5: reward -(x - 0.5)^2 a step.

  The optimum of a linear tanh policy on the state x is known: pushing x to
  0.5 from anywhere, so the return can only improve from theta = 0's.
  """

  def __init__(self):
    self._x = 0.0
    self._t = 0
    self._rng = np.random.RandomState(0)

  def seed(self, seed: int) -> None:
    self._rng = np.random.RandomState(seed)

  def reset(self):
    self._x = self._rng.uniform(-1, 1)
    self._t = 0
    return dm_env.restart(np.array([self._x, 1.0]))

  def step(self, action):
    self._x = float(np.clip(self._x + 0.2 * float(action[0]), -2, 2))
    self._t += 1
    reward = -((self._x - 0.5) ** 2)
    observation = np.array([self._x, 1.0])
    if self._t >= 20:
      return dm_env.truncation(reward, observation)
    return dm_env.transition(reward, observation)

  def observation_spec(self):
    return specs.Array((2,), np.float64)

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0)


def _seed_env(env, seed):
  env.seed(seed)


def _reset(env, env_ids, seeds):
  return env.reset(env_ids, seeds)


def _flatten(observation):
  return np.asarray(observation, dtype=np.float64)


def _make_batch():
  return rollouts.SerialBatch(PointToTarget, 4, _seed_env)


HOOKS = rollouts.EnvironmentHooks(
  make_env=_make_batch, flatten=_flatten, reset_with_seeds=_reset
)


def _config(epochs=30, backend='serial', workers=0):
  config = config_lib.ars_config()
  config.ars.num_epochs = epochs
  config.ars.num_directions = 4
  config.ars.top_directions = 2
  config.ars.step_size = 0.05
  config.ars.noise = 0.1
  config.backend = backend
  config.num_workers = workers
  return config


def test_ars_climbs_on_a_dm_env_that_is_not_a_rat(tmp_path):
  state = trainer.train(_config(), str(tmp_path), HOOKS, log=lambda _: None)
  import csv  # pylint: disable=g-import-not-at-top

  with open(tmp_path / trainer.PROGRESS_NAME) as f:
    returns = [float(row['eval_return']) for row in csv.DictReader(f)]
  assert np.mean(returns[-5:]) > np.mean(returns[:3]) + 0.5
  assert state.best_distance > returns[0]


def test_theta_is_the_same_for_any_batch_size_and_backend(tmp_path):
  config = training.default_config('bezier', 'random')
  config.env.episode_steps = 30
  config.env.settle_steps = 5
  config.ars.num_epochs = 2
  config.ars.num_directions = 3
  config.ars.top_directions = 2
  results = []
  for name, batch, backend, workers in [
    ('a', 1, 'serial', 0),
    ('b', 7, 'serial', 0),
    ('c', 2, 'process', 2),
  ]:
    config.env.batch_size = batch
    config.backend = backend
    config.num_workers = workers
    results.append(
      training.train(config, str(tmp_path / name), log=lambda _: None)
    )
  for other in results[1:]:
    np.testing.assert_array_equal(results[0].theta, other.theta)
    np.testing.assert_array_equal(results[0].stats.m2, other.stats.m2)


def _cpu_ticks(pid: int) -> int:
  """User + system CPU time of a process, in clock ticks (Linux /proc)."""
  with open(f'/proc/{pid}/stat') as f:
    fields = f.read().rsplit(')', 1)[1].split()
  return int(fields[11]) + int(fields[12])  # utime, stime


def test_a_killed_worker_is_replaced_and_the_epoch_rerun():
  config = training.default_config('bezier', 'flat')
  config.env.episode_steps = 3000
  config.ars.num_directions = 3
  config.ars.top_directions = 2
  hooks = training.make_hooks(config, batch_size=4)
  lines = []
  with backends.ProcessPoolBackend(hooks, 2, log=lines.append) as pool:
    state = trainer.initial_state(config, 27, 12)
    _, expected = trainer.run_epoch(state, config, pool)  # Workers start.
    victim = pool.worker_pids()[0]
    idle = _cpu_ticks(victim)

    def kill_while_it_works():
      # Once the victim has worked 50 ms on this epoch (its CPU time, not
      # the clock: a fast machine may finish a short epoch before any fixed
      # delay, a loaded one start it late), so it dies mid-epoch.
      deadline = time.monotonic() + 60.0
      while _cpu_ticks(victim) < idle + 5 and time.monotonic() < deadline:
        time.sleep(0.005)
      os.kill(victim, signal.SIGKILL)

    threading.Thread(target=kill_while_it_works).start()
    _, log = trainer.run_epoch(state, config, pool)
  assert any(str(victim) in line and 'died' in line for line in lines), lines
  # Re-run rollouts are seeded: the epoch is the same as without the kill.
  assert log.mean_return == expected.mean_return
  assert log.eval_advance == expected.eval_advance


class TrackTanh(dm_env.Environment):
  """Each step shows x ~ N(0, 1) and pays -(a - tanh(0.8 x))^2 for action a.

  The normaliser maps x to about x itself (mean 0, std 1), so the linear
  tanh policy a = tanh(theta x) has its known optimum at theta = 0.8.
  """

  TARGET = 0.8

  def __init__(self):
    self._rng = np.random.RandomState(0)
    self._x = 0.0
    self._t = 0

  def seed(self, seed: int) -> None:
    self._rng = np.random.RandomState(seed)

  def reset(self):
    self._t = 0
    self._x = self._rng.normal()
    return dm_env.restart(np.array([self._x]))

  def step(self, action):
    reward = -((float(action[0]) - np.tanh(self.TARGET * self._x)) ** 2)
    self._t += 1
    self._x = self._rng.normal()
    observation = np.array([self._x])
    if self._t >= 50:
      return dm_env.truncation(reward, observation)
    return dm_env.transition(reward, observation)

  def observation_spec(self):
    return specs.Array((1,), np.float64)

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0)


def _make_tracking_batch():
  return rollouts.SerialBatch(TrackTanh, 4, _seed_env)


def test_ars_converges_to_the_known_optimum(tmp_path):
  """theta goes from 0 to within 0.1 of the optimum 0.8: an ARS step that
  went downhill, or along the wrong directions, would not get there."""
  hooks = rollouts.EnvironmentHooks(
    make_env=_make_tracking_batch, flatten=_flatten, reset_with_seeds=_reset
  )
  config = _config(epochs=40)
  config.ars.top_directions = 4
  state = trainer.train(config, str(tmp_path), hooks, log=lambda _: None)
  assert abs(float(state.theta[0, 0]) - TrackTanh.TARGET) < 0.1
  # The paper's literal step (along noise * delta) is the unit step times
  # the noise (0.1 here): with step size 0.05 / 0.1 it is the same run.
  config.ars.step_along = 'perturbation'
  config.ars.step_size = 0.5
  same = trainer.train(config, str(tmp_path / 'p'), hooks, log=lambda _: None)
  np.testing.assert_allclose(same.theta, state.theta, rtol=1e-12)
  # With the same step size it is 10x shorter and stays far from 0.8.
  config.ars.step_size = 0.05
  slow = trainer.train(config, str(tmp_path / 's'), hooks, log=lambda _: None)
  assert 0.05 < float(slow.theta[0, 0]) < 0.4
