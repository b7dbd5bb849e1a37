"""The rollout loop and the serial batch, episode by episode, by hand.

A ledger environment whose episode length, end (fall or time limit) and
observations follow from its seed: every return, length, metric and state
statistic of a rollout can be worked out here. Rollouts outnumber the batch,
so the same environment runs a second and a third episode, the last chunk
is smaller than the batch, and episodes of one chunk end at different steps.
"""

import math
from typing import ClassVar

import dm_env
from dm_env import specs
import numpy as np
import pytest

from rat_suite.ars import backends
from rat_suite.ars import normalizer
from rat_suite.ars import rollouts


def _length(seed):
  return 2 + seed % 4


def _falls(seed):
  return seed % 2 == 1


class LedgerBatch:
  """A batched dm_env of `batch_size` rats; rat i on seed s shows
  [s, t] at step t, pays action[0] + 10 * action[1] a step, and ends after
  2 + s % 4 steps: by a fall (discount 0) for an odd seed, by the time
  limit otherwise. Records its calls."""

  def __init__(self, batch_size=2):
    self.batch_size = batch_size
    self.seed = [None] * batch_size
    self.t = [0] * batch_size
    self.calls = []

  def action_spec(self):
    return specs.Array((self.batch_size, 2), np.float64)

  def reset(self, env_ids, seeds):
    self.calls.append(('reset', list(map(int, env_ids)), list(seeds)))
    for i, s in zip(env_ids, seeds):
      self.seed[i], self.t[i] = s, 0
    return dm_env.TimeStep(
      step_type=np.zeros(len(env_ids), dtype=np.int32),
      reward=np.zeros(len(env_ids)),
      discount=np.ones(len(env_ids)),
      observation={
        'x': np.array([[float(self.seed[i]), 0.0] for i in env_ids])
      },
    )

  def step(self, action, env_ids=None):
    ids = range(self.batch_size) if env_ids is None else list(env_ids)
    self.calls.append(('step', None if env_ids is None else list(ids)))
    step_type, reward, discount, obs = [], [], [], []
    for k, i in enumerate(ids):
      assert self.t[i] < _length(self.seed[i]), 'stepped after its end'
      self.t[i] += 1
      last = self.t[i] == _length(self.seed[i])
      step_type.append(2 if last else 1)
      reward.append(action[k][0] + 10.0 * action[k][1])
      discount.append(0.0 if last and _falls(self.seed[i]) else 1.0)
      obs.append([float(self.seed[i]), float(self.t[i])])
    return dm_env.TimeStep(
      step_type=np.array(step_type, dtype=np.int32),
      reward=np.array(reward),
      discount=np.array(discount),
      observation={'x': np.array(obs)},
    )


def _flatten(observation):
  return np.asarray(observation['x'], dtype=np.float64)


def _reset(env, env_ids, seeds):
  return env.reset(env_ids, seeds)


def _metric(env, env_id):
  # Known only at the episode's end: its seed and length.
  return 100.0 * env.seed[env_id] + env.t[env_id]


HOOKS = rollouts.EnvironmentHooks(
  make_env=LedgerBatch,
  flatten=_flatten,
  reset_with_seeds=_reset,
  episode_metric=_metric,
)


def _theta(w, u):
  """action[0] = tanh(w * x0 + u * x1), action[1] = tanh(-w * x0)."""
  return np.array([[w, -w], [u, 0.0]])


def _expected(seed, w, u, mean=(0.0, 0.0), inv=(1.0, 1.0)):
  """Return, length, fall and states of one episode, by hand."""
  total = 0.0
  states = []
  for t in range(_length(seed)):
    x0, x1 = (seed - mean[0]) * inv[0], (t - mean[1]) * inv[1]
    states.append([seed, t])
    total += math.tanh(w * x0 + u * x1) + 10.0 * math.tanh(-w * x0)
  return total, _length(seed), _falls(seed), np.array(states, dtype=float)


SEEDS = [3, 4, 1, 6, 5]  # Lengths 5, 2, 3, 4, 3; falls: 3, 1, 5.
WEIGHTS = [(0.1, 0.2), (-0.3, 0.05), (0.0, 1.0), (0.2, -0.1), (0.5, 0.5)]


@pytest.mark.parametrize('batch_size', [1, 2, 3, 5, 8])
def test_every_episode_by_hand_whatever_the_batch(batch_size):
  env = LedgerBatch(batch_size)
  thetas = np.stack([_theta(w, u) for w, u in WEIGHTS])
  collect = [True, False, True, True, False]
  results = rollouts.run_rollouts(
    env, HOOKS, thetas, normalizer.empty_stats(2), 1e-7, SEEDS, collect
  )
  assert len(results) == 5
  for r, seed, (w, u), wanted in zip(results, SEEDS, WEIGHTS, collect):
    total, length, falls, states = _expected(seed, w, u)
    assert r.total_reward == pytest.approx(total, rel=1e-13, abs=1e-13)
    assert type(r.total_reward) is float
    assert r.steps == length and type(r.steps) is int
    assert r.terminated is falls
    assert r.metric == 100.0 * seed + length
    if wanted:
      assert r.observation_stats.count == length
      np.testing.assert_allclose(
        r.observation_stats.mean, states.mean(axis=0), rtol=1e-14
      )
      np.testing.assert_allclose(
        r.observation_stats.m2,
        ((states - states.mean(axis=0)) ** 2).sum(axis=0),
        atol=1e-12,
      )
    else:
      assert r.observation_stats is None
  # Each chunk resets rats 0.. on its rollouts' seeds, in order.
  resets = [c for c in env.calls if c[0] == 'reset']
  chunks = [SEEDS[a : a + batch_size] for a in range(0, 5, batch_size)]
  assert resets == [('reset', list(range(len(s))), s) for s in chunks]


def test_a_chunk_steps_all_rats_at_once_then_only_those_still_running():
  env = LedgerBatch(3)
  thetas = np.stack([_theta(0.1, 0.1)] * 4)
  # Chunk 1: lengths 2, 4, 3; chunk 2: one rollout of length 3, rats 1
  # and 2 idle.
  rollouts.run_rollouts(
    env,
    HOOKS,
    thetas,
    normalizer.empty_stats(2),
    1e-7,
    [0, 2, 5, 1],
    [True] * 4,
  )
  assert env.calls == [
    ('reset', [0, 1, 2], [0, 2, 5]),
    ('step', None),
    ('step', None),
    ('step', [1, 2]),
    ('step', [1]),
    ('reset', [0], [1]),
    ('step', [0]),
    ('step', [0]),
    ('step', [0]),
  ]


def test_the_normaliser_and_its_floor_apply_to_every_step():
  # Component 0: mean 1, sample std 2 (m2 16 over 5); component 1: std 0,
  # below the floor, divided by 1.
  stats = normalizer.ObservationStats(
    5.0, np.array([1.0, 0.5]), np.array([16.0, 0.0])
  )
  env = LedgerBatch(2)
  thetas = np.stack([_theta(0.3, 0.2), _theta(-0.1, 0.4)])
  results = rollouts.run_rollouts(
    env, HOOKS, thetas, stats, 1e-7, [4, 7], [False, False]
  )
  for r, seed, (w, u) in zip(results, [4, 7], [(0.3, 0.2), (-0.1, 0.4)]):
    total, *_ = _expected(seed, w, u, mean=(1.0, 0.5), inv=(0.5, 1.0))
    assert r.total_reward == pytest.approx(total, rel=1e-13)
  # A floor above the std of component 0 (2) divides it by 1 too.
  results = rollouts.run_rollouts(
    env, HOOKS, thetas[:1], stats, 3.0, [4], [False]
  )
  total, *_ = _expected(4, 0.3, 0.2, mean=(1.0, 0.5), inv=(1.0, 1.0))
  assert results[0].total_reward == pytest.approx(total, rel=1e-13)


def test_without_a_metric_hook_the_return_ranks():
  hooks = rollouts.EnvironmentHooks(
    make_env=LedgerBatch, flatten=_flatten, reset_with_seeds=_reset
  )
  results = rollouts.run_rollouts(
    LedgerBatch(2),
    hooks,
    np.stack([_theta(0.2, 0.3)] * 3),
    normalizer.empty_stats(2),
    1e-7,
    [1, 2, 3],
    [False] * 3,
  )
  assert [r.metric for r in results] == [r.total_reward for r in results]
  assert results[0].metric == pytest.approx(_expected(1, 0.2, 0.3)[0])


def test_sizes_read_the_action_spec_and_one_reset():
  env = LedgerBatch(4)
  assert rollouts.sizes(env, HOOKS) == (2, 2)
  assert env.calls == [('reset', [0], [0])]


def test_run_jobs_runs_each_jobs_theta_on_its_seed():
  env = LedgerBatch(2)
  theta = _theta(0.1, -0.2)
  directions = np.stack([_theta(1.0, 0.0), _theta(0.0, 1.0)])
  payload = backends.EpochPayload(
    theta=theta,
    stats=normalizer.empty_stats(2),
    directions=directions,
    noise=0.5,
  )
  jobs = [
    backends.RolloutJob(1, -1, 6),
    backends.RolloutJob(0, 1, 3),
    backends.RolloutJob(-1, 0, 2, collect_stats=False),
  ]
  results = backends.run_jobs(env, HOOKS, payload, jobs)
  # theta - 0.5 * d1, theta + 0.5 * d0, theta.
  for r, seed, (w, u) in zip(
    results, [6, 3, 2], [(0.1, -0.7), (0.6, -0.2), (0.1, -0.2)]
  ):
    assert r.total_reward == pytest.approx(_expected(seed, w, u)[0], rel=1e-13)
  assert results[0].observation_stats is not None
  assert results[2].observation_stats is None
  assert backends.run_jobs(env, HOOKS, payload, []) == []
  assert backends.job_theta(payload, jobs[2]) is not None
  np.testing.assert_array_equal(backends.job_theta(payload, jobs[2]), theta)


class _Counter(dm_env.Environment):
  """A single dm_env: episodes of 2 steps; observation {'n': seed*10 + t,
  'v': [t, -t]}; reward None at the restart, else t."""

  made: ClassVar[list] = []

  def __init__(self):
    self.seeded = []
    self.t = 0
    self.base = 0
    self.closed = False
    _Counter.made.append(self)

  def reset(self):
    self.t = 0
    return dm_env.TimeStep(dm_env.StepType.FIRST, None, None, self._obs())

  def _obs(self):
    return {'n': self.base * 10 + self.t, 'v': np.array([self.t, -self.t])}

  def step(self, action):
    self.t += 1
    self.last_action = np.asarray(action)
    if self.t == 2:
      return dm_env.termination(float(self.t), self._obs())
    return dm_env.transition(float(self.t), self._obs(), discount=0.5)

  def observation_spec(self):
    return {}

  def action_spec(self):
    return specs.Array((3,), np.float32)

  def close(self):
    self.closed = True


def _seed_counter(env, seed):
  env.seeded.append(seed)
  env.base = seed


def test_serial_batch_steps_and_resets_its_copies():
  _Counter.made = []
  batch = rollouts.SerialBatch(_Counter, 3, _seed_counter)
  assert batch.batch_size == 3 and len(_Counter.made) == 3
  spec = batch.action_spec()
  assert spec.shape == (3, 3) and spec.dtype == np.float32
  first = batch.reset([2, 0], seeds=[7, 4])
  assert [e.seeded for e in _Counter.made] == [[4], [], [7]]
  np.testing.assert_array_equal(first.step_type, [0, 0])
  assert first.step_type.dtype == np.int32
  np.testing.assert_array_equal(first.reward, [0.0, 0.0])
  np.testing.assert_array_equal(first.discount, [1.0, 1.0])
  np.testing.assert_array_equal(first.observation['n'], [70, 40])
  np.testing.assert_array_equal(first.observation['v'], [[0, 0], [0, 0]])
  # A plain reset seeds nothing.
  batch.reset()
  assert [e.seeded for e in _Counter.made] == [[4], [], [7]]
  actions = np.arange(9.0).reshape(3, 3)
  mid = batch.step(actions)
  np.testing.assert_array_equal(mid.step_type, [1, 1, 1])
  np.testing.assert_array_equal(mid.discount, [0.5, 0.5, 0.5])
  np.testing.assert_array_equal(mid.observation['n'], [41, 1, 71])
  np.testing.assert_array_equal(_Counter.made[1].last_action, [3.0, 4.0, 5.0])
  # Rat 1 alone, with its own row of actions.
  end = batch.step(np.array([[9.0, 9.0, 9.0]]), env_id=[1])
  np.testing.assert_array_equal(end.step_type, [2])
  np.testing.assert_array_equal(end.discount, [0.0])
  np.testing.assert_array_equal(end.reward, [2.0])
  np.testing.assert_array_equal(_Counter.made[1].last_action, [9.0] * 3)
  # An ended copy restarts at its next step, as dm_env asks; the others go
  # on (rats 0 and 2 end now).
  after = batch.step(actions)
  np.testing.assert_array_equal(after.step_type, [2, 0, 2])
  np.testing.assert_array_equal(after.reward, [2.0, 0.0, 2.0])
  np.testing.assert_array_equal(after.observation['n'], [42, 0, 72])
  again = batch.step(actions)
  np.testing.assert_array_equal(again.step_type, [0, 1, 0])
  batch.close()
  assert all(e.closed for e in _Counter.made)


class _Plain(_Counter):
  def _obs(self):
    return np.array([self.t, self.base], dtype=np.float64)


def test_serial_batch_stacks_plain_array_observations():
  _Counter.made = []
  batch = rollouts.SerialBatch(_Plain, 2, _seed_counter)
  first = batch.reset(seeds=[5, 6])
  np.testing.assert_array_equal(first.observation, [[0, 5], [0, 6]])
  step = batch.step(np.zeros((2, 3)))
  np.testing.assert_array_equal(step.observation, [[1, 5], [1, 6]])


@pytest.mark.parametrize('size', [0, -1])
def test_serial_batch_needs_a_rat(size):
  with pytest.raises(ValueError) as caught:
    rollouts.SerialBatch(_Counter, size, _seed_counter)
  assert str(caught.value) == f'batch_size must be >= 1, got {size}.'


def test_a_serial_batch_of_one():
  _Counter.made = []
  batch = rollouts.SerialBatch(_Counter, 1, _seed_counter)
  assert batch.batch_size == 1
  assert batch.action_spec().shape == (1, 3)
  first = batch.reset(seeds=[2])
  np.testing.assert_array_equal(first.observation['n'], [20])
  np.testing.assert_array_equal(batch.step(np.ones((1, 3))).step_type, [1])
