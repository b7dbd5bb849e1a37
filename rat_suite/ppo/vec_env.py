"""An SB3 `VecEnv` over a batched dm_env of EnvPool's API.

The batched environment (e.g. `rat_suite.batched.BatchedLocomotion`) steps B
episodes in lockstep: specs, actions and `TimeStep` fields carry a leading
batch dimension, `reset(env_id, seeds)` and `step(action, env_id)` may address
a subset, and an episode that ended restarts on its next step. SB3 wants
gym's vector semantics instead, which this wrapper supplies:

- `step` returns `(obs, rewards, dones, infos)` with the flat state as `obs`;
- an episode that ends is reset at once, in the same call: `obs[i]` is then
  the new episode's first observation, and `infos[i]['terminal_observation']`
  the last one of the old, which SB3 uses to bootstrap a truncated episode;
- `infos[i]['TimeLimit.truncated']` is True when the episode ended with
  discount 1 (the step limit: the value of the next state still counts) and
  False when it ended with discount 0 (a fall: a true terminal state);
- `infos[i]['episode']` holds the return `r`, length `l` and wall time `t`
  (SB3's Monitor keys), plus whatever `episode_info` adds.

The wrapper resets an ended episode through `reset(env_id=[i])`, which draws
from the same per-episode stream as the environment's own auto-reset would:
episode k of rat i has the same terrain either way.
"""

from collections.abc import Callable
from collections.abc import Mapping
from collections.abc import Sequence
import time
from typing import Any

import dm_env
from gymnasium import spaces
import numpy as np
from stable_baselines3.common import vec_env

Flatten = Callable[[Mapping[str, np.ndarray]], np.ndarray]
EpisodeInfo = Callable[[Any, int], dict[str, Any]]


class BatchedVecEnv(vec_env.VecEnv):
  """The B episodes of a batched dm_env as SB3's B environments."""

  def __init__(
    self, env, flatten: Flatten, episode_info: EpisodeInfo | None = None
  ) -> None:
    """Wraps `env`.

    Args:
      env: A batched dm_env (EnvPool's API, see the module doc); the wrapper
        owns it and closes it.
      flatten: Observation dict with a leading batch dim -> (B, d) states,
        e.g. `rat_suite.tasks.layout.flat_state`.
      episode_info: Called as `episode_info(env, i)` when episode i ends,
        before it is reset; its dict joins `infos[i]['episode']` (the rat's
        advance distance, say).
    """
    self._env = env
    self._flatten = flatten
    self._episode_info = episode_info
    action_spec = env.action_spec()
    num_envs, action_size = action_spec.shape
    zeros = {
      name: np.zeros(spec.shape, spec.dtype)
      for name, spec in env.observation_spec().items()
    }
    state_size = np.asarray(flatten(zeros)).shape[-1]
    low = np.broadcast_to(action_spec.minimum, action_spec.shape)[0]
    high = np.broadcast_to(action_spec.maximum, action_spec.shape)[0]
    self._actions: np.ndarray | None = None
    self._returns = np.zeros(num_envs)
    self._lengths = np.zeros(num_envs, dtype=np.int64)
    self._started = np.full(num_envs, time.time())
    super().__init__(
      num_envs,
      spaces.Box(-np.inf, np.inf, (state_size,), np.float32),
      spaces.Box(
        low.astype(np.float32),
        high.astype(np.float32),
        (action_size,),
        np.float32,
      ),
    )

  @property
  def batched_env(self):
    """The wrapped batched dm_env."""
    return self._env

  def set_reset_seeds(self, seeds: Sequence[int]) -> None:
    """Seeds, one per episode slot, for the next `reset()` only.

    SB3's own `seed(s)` gives slot i the seed s + i; this takes any seeds,
    such as seeds from a purpose-tagged stream.
    """
    if len(seeds) != self.num_envs:
      raise ValueError(f'Need {self.num_envs} seeds, got {len(seeds)}.')
    self._seeds = [int(s) for s in seeds]

  def _states(self, observation) -> np.ndarray:
    return np.asarray(self._flatten(observation), dtype=np.float32)

  def reset(self) -> np.ndarray:
    seeds = None if all(s is None for s in self._seeds) else self._seeds
    time_step = self._env.reset(seeds=seeds)
    self._reset_seeds()
    self._reset_options()
    self._returns[:] = 0.0
    self._lengths[:] = 0
    self._started[:] = time.time()
    return self._states(time_step.observation)

  def step_async(self, actions: np.ndarray) -> None:
    self._actions = np.asarray(actions, dtype=np.float64).reshape(
      self.num_envs, -1
    )

  def step_wait(self):
    time_step = self._env.step(self._actions)
    step_type = np.asarray(time_step.step_type)
    if np.any(step_type == dm_env.StepType.FIRST):
      # Only an episode that was never reset here restarts inside `step`.
      raise RuntimeError(
        'The batched environment restarted an episode on '
        'its own: call reset() before the first step.'
      )
    rewards = np.asarray(time_step.reward, dtype=np.float64)
    dones = step_type == dm_env.StepType.LAST
    observations = self._states(time_step.observation)
    self._returns += rewards
    self._lengths += 1
    infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
    ended = np.flatnonzero(dones)
    if len(ended):
      now = time.time()
      discounts = np.asarray(time_step.discount)
      for i in ended.tolist():
        episode = {
          'r': float(self._returns[i]),
          'l': int(self._lengths[i]),
          't': round(now - self._started[i], 6),
        }
        if self._episode_info is not None:
          episode.update(self._episode_info(self._env, i))
        infos[i] = {
          'terminal_observation': observations[i].copy(),
          'TimeLimit.truncated': bool(discounts[i] > 0.0),
          'episode': episode,
        }
      restart = self._env.reset(env_id=ended)
      observations[ended] = self._states(restart.observation)
      self._returns[ended] = 0.0
      self._lengths[ended] = 0
      self._started[ended] = now
    return (observations, rewards.astype(np.float32), dones, infos)

  def close(self) -> None:
    self._env.close()

  # What SB3 asks of a VecEnv beyond stepping. The B episodes share one
  # environment object, so per-episode attributes and methods do not exist.
  def _indices(self, indices) -> list[int]:
    if indices is None:
      return list(range(self.num_envs))
    if isinstance(indices, int):
      return [indices]
    return list(indices)

  def get_attr(self, attr_name: str, indices=None) -> list[Any]:
    if attr_name == 'render_mode':
      value = None
    else:
      value = getattr(self._env, attr_name)
    return [value for _ in self._indices(indices)]

  def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
    raise NotImplementedError(
      'The episodes share one batched environment: '
      f'set {attr_name!r} on it (batched_env).'
    )

  def env_method(
    self, method_name: str, *method_args, indices=None, **method_kwargs
  ) -> list[Any]:
    raise NotImplementedError(
      'The episodes share one batched environment: '
      f'call {method_name!r} on it (batched_env).'
    )

  def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
    return [False for _ in self._indices(indices)]
