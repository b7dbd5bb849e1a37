"""The SB3 VecEnv over a batched dm_env, episode after episode, by hand.

A scripted batched env of three rats whose episodes have different lengths
from one episode to the next and end by a fall or by the time limit: every
observation, reward, done and info of twelve steps is worked out here,
across the second to the fifth episode of a rat and the resets the wrapper
makes for a subset of rats.
"""

import dm_env
from dm_env import specs
import numpy as np
import pytest

pytest.importorskip('stable_baselines3', reason='needs the [ppo] extra')

from rat_suite.ppo import vec_env

B = 3


def _length(rat, episode):
  return 1 + (rat + episode) % 3


def _falls(rat, episode):
  return (rat + episode) % 2 == 1


class Scripted:
  """Rat i, in its episode k, at step t shows x = [100 i + 10 k + t, -1]
  and pays (t + 1) * action[0]; the episode ends after _length(i, k)
  steps, by a fall when _falls(i, k)."""

  def __init__(self):
    self.episode = np.full(B, -1)
    self.t = np.zeros(B, dtype=int)
    self.calls = []
    self.closed = False
    self.label = 'scripted'

  def action_spec(self):
    return specs.BoundedArray(
      (B, 2), np.float64, minimum=[-1.0, -2.0], maximum=[1.0, 3.0]
    )

  def observation_spec(self):
    return {'x': specs.Array((B, 2), np.float64)}

  def _obs(self, ids):
    return {
      'x': np.array(
        [[100.0 * i + 10.0 * self.episode[i] + self.t[i], -1.0] for i in ids]
      )
    }

  def reset(self, env_id=None, seeds=None):
    ids = list(range(B)) if env_id is None else [int(i) for i in env_id]
    self.calls.append(('reset', ids, seeds))
    for i in ids:
      self.episode[i] += 1
      self.t[i] = 0
    return dm_env.TimeStep(
      np.zeros(len(ids), dtype=int), None, None, self._obs(ids)
    )

  def step(self, actions):
    self.calls.append(('step', actions.copy()))
    assert actions.dtype == np.float64 and actions.shape == (B, 2)
    step_type, reward, discount = [], [], []
    for i in range(B):
      if self.episode[i] < 0:
        step_type.append(0)  # Never reset: restarts on its own.
        reward.append(0.0)
        discount.append(1.0)
        continue
      k = self.episode[i]
      assert self.t[i] < _length(i, k), 'stepped after its end'
      self.t[i] += 1
      reward.append(self.t[i] * actions[i, 0])
      last = self.t[i] == _length(i, k)
      step_type.append(2 if last else 1)
      discount.append(0.0 if last and _falls(i, k) else 1.0)
    return dm_env.TimeStep(
      np.array(step_type),
      np.array(reward),
      np.array(discount),
      self._obs(range(B)),
    )

  def close(self):
    self.closed = True


def _flatten(observation):
  return observation['x']


def _info(env, i):
  return {'advance': float(env.t[i]) / 2, 'episode_index': int(env.episode[i])}


class _Clock:
  def __init__(self):
    self.now = 1000.0

  def time(self):
    return self.now


@pytest.fixture
def clock(monkeypatch):
  fake = _Clock()
  monkeypatch.setattr(vec_env, 'time', fake)
  return fake


def test_twelve_steps_of_three_rats_by_hand(clock):
  env = Scripted()
  venv = vec_env.BatchedVecEnv(env, _flatten, _info)
  assert venv.num_envs == B
  assert venv.observation_space.shape == (2,)
  assert venv.observation_space.dtype == np.float32
  np.testing.assert_array_equal(venv.action_space.low, [-1.0, -2.0])
  np.testing.assert_array_equal(venv.action_space.high, [1.0, 3.0])
  assert venv.action_space.dtype == np.float32
  venv.set_reset_seeds([7, 8, 9])
  obs = venv.reset()
  assert env.calls == [('reset', [0, 1, 2], [7, 8, 9])]
  assert obs.dtype == np.float32
  np.testing.assert_array_equal(obs, [[0, -1], [100, -1], [200, -1]])

  episode = [0, 0, 0]  # Each rat's episode, by hand.
  t = [0, 0, 0]
  returns = [0.0, 0.0, 0.0]
  started = [1000.0] * 3
  for step in range(12):
    clock.now = 1000.0 + 0.25 * (step + 1)
    action = np.array([[0.5 * (i + 1) + step, 0.0] for i in range(B)])
    obs, rewards, dones, infos = venv.step(action)
    assert rewards.dtype == np.float32 and dones.dtype == bool
    for i in range(B):
      t[i] += 1
      reward = t[i] * action[i, 0]
      returns[i] += reward
      assert rewards[i] == np.float32(reward)
      last = t[i] == _length(i, episode[i])
      assert dones[i] == last
      if not last:
        assert infos[i] == {}
        np.testing.assert_array_equal(
          obs[i], [100 * i + 10 * episode[i] + t[i], -1]
        )
        continue
      info = infos[i]
      assert sorted(info) == [
        'TimeLimit.truncated',
        'episode',
        'terminal_observation',
      ]
      np.testing.assert_array_equal(
        info['terminal_observation'],
        [100 * i + 10 * episode[i] + t[i], -1],
      )
      assert info['TimeLimit.truncated'] is (not _falls(i, episode[i]))
      assert info['episode'] == {
        'r': pytest.approx(returns[i], rel=1e-15),
        'l': t[i],
        't': round(clock.now - started[i], 6),
        'advance': t[i] / 2,
        'episode_index': episode[i],
      }
      assert type(info['episode']['r']) is float
      assert type(info['episode']['l']) is int
      # Reset in the same call: the new episode's first observation.
      episode[i] += 1
      t[i] = 0
      returns[i] = 0.0
      started[i] = clock.now
      np.testing.assert_array_equal(obs[i], [100 * i + 10 * episode[i], -1])
    ended = [i for i in range(B) if dones[i]]
    resets = [c for c in env.calls if c[0] == 'reset']
    if ended:
      assert resets[-1] == ('reset', ended, None)
  # Every rat's sixth episode ended at step 12 (lengths 1+2+3+1+2+3,
  # 2+3+1+2+3+1, 3+1+2+3+1+2): each is in its seventh.
  assert episode == [6, 6, 6]
  venv.close()
  assert env.closed


def test_the_reset_seeds_are_for_the_next_reset_only(clock):
  env = Scripted()
  venv = vec_env.BatchedVecEnv(env, _flatten)
  venv.reset()
  venv.set_reset_seeds([1, 2, 3])
  venv.reset()
  venv.reset()
  assert [c[2] for c in env.calls] == [None, [1, 2, 3], None]
  with pytest.raises(ValueError) as caught:
    venv.set_reset_seeds([1, 2])
  assert str(caught.value) == 'Need 3 seeds, got 2.'


def test_a_reset_clears_the_returns_lengths_and_clock(clock):
  env = Scripted()
  venv = vec_env.BatchedVecEnv(env, _flatten)
  venv.reset()
  # Two steps: rat 0 ends its 1-step episode, rat 1 its 2-step one (both
  # reset by the wrapper); rat 2 is 2 steps into its 3-step episode.
  venv.step(np.ones((B, 2)))
  venv.step(np.ones((B, 2)))
  clock.now = 1010.0
  venv.reset()
  # Now rat 0 is in its episode 2 (3 steps), rats 1 and 2 in episodes 2
  # and 1 (1 step each).
  clock.now = 1012.5
  _, _, dones, infos = venv.step(np.ones((B, 2)))
  np.testing.assert_array_equal(dones, [False, True, True])
  for i in (1, 2):
    assert infos[i]['episode'] == {'r': 1.0, 'l': 1, 't': 2.5}


def test_a_flat_action_is_one_row_per_rat(clock):
  env = Scripted()
  venv = vec_env.BatchedVecEnv(env, _flatten)
  venv.reset()
  venv.step_async(np.arange(6, dtype=np.float32))
  venv.step_wait()
  steps = [c for c in env.calls if c[0] == 'step']
  np.testing.assert_array_equal(steps[-1][1], [[0, 1], [2, 3], [4, 5]])


def test_an_episode_the_wrapper_never_reset_is_refused(clock):
  venv = vec_env.BatchedVecEnv(Scripted(), _flatten)
  with pytest.raises(RuntimeError) as caught:
    venv.step(np.zeros((B, 2)))
  assert str(caught.value) == (
    'The batched environment restarted an episode on its own: call reset() '
    'before the first step.'
  )


def test_what_sb3_asks_beyond_stepping():
  env = Scripted()
  venv = vec_env.BatchedVecEnv(env, _flatten)
  assert venv.batched_env is env
  assert venv.get_attr('label') == ['scripted'] * 3
  assert venv.get_attr('label', 1) == ['scripted']
  assert venv.get_attr('label', [0, 2]) == ['scripted'] * 2
  assert venv.get_attr('render_mode') == [None] * 3
  assert venv.env_is_wrapped(object) == [False] * 3
  assert venv.env_is_wrapped(object, indices=[1]) == [False]
  with pytest.raises(NotImplementedError) as caught:
    venv.set_attr('label', 'x')
  assert str(caught.value) == (
    "The episodes share one batched environment: set 'label' on it "
    '(batched_env).'
  )
  with pytest.raises(NotImplementedError) as caught:
    venv.env_method('reset', indices=[0])
  assert str(caught.value) == (
    "The episodes share one batched environment: call 'reset' on it "
    '(batched_env).'
  )


class _OneRat:
  """One rat: an action spec whose batch has a single row."""

  def action_spec(self):
    return specs.BoundedArray(
      (1, 2), np.float64, minimum=[-0.5, -2.0], maximum=[0.5, 3.0]
    )

  def observation_spec(self):
    return {'x': specs.Array((1, 3), np.float64)}


def test_the_spaces_of_one_rat_and_of_three():
  venv = vec_env.BatchedVecEnv(_OneRat(), _flatten)
  assert venv.num_envs == 1
  np.testing.assert_array_equal(venv.action_space.low, [-0.5, -2.0])
  np.testing.assert_array_equal(venv.action_space.high, [0.5, 3.0])
  assert venv.observation_space.shape == (3,)
  np.testing.assert_array_equal(venv.observation_space.low, [-np.inf] * 3)
  np.testing.assert_array_equal(venv.observation_space.high, [np.inf] * 3)
  venv = vec_env.BatchedVecEnv(Scripted(), _flatten)
  assert venv.observation_space.shape == (2,)
  assert venv.observation_space.dtype == np.float32
  np.testing.assert_array_equal(venv.observation_space.low, [-np.inf] * 2)
  assert venv.action_space.dtype == np.float32
  np.testing.assert_array_equal(venv.action_space.low, [-1.0, -2.0])
  np.testing.assert_array_equal(venv.action_space.high, [1.0, 3.0])


def test_the_wall_time_is_rounded_to_the_microsecond(clock):
  venv = vec_env.BatchedVecEnv(Scripted(), _flatten)
  venv.reset()
  clock.now = 1000.123456789
  _, _, dones, infos = venv.step(np.ones((B, 2)))
  assert dones[0]  # Rat 0's first episode is one step long.
  assert infos[0]['episode']['t'] == 0.123457
