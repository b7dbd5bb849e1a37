"""ARS rollouts through the dm_env interface, a batch at a time.

The agent knows no rat. It runs episodes through a *batched* dm_env (EnvPool's
dm_env API: a `batch_size` attribute, `reset(env_id)`, `step(action, env_id)`,
every `TimeStep` field with a leading batch dimension) and reads only
`TimeStep.observation / reward / step_type`. What is specific to an
environment is handed in as `EnvironmentHooks`: how to build it (picklable,
for workers), how to flatten its observations, how to reset given rats on
given seeds (dm_env has no seed API), and optionally an episode metric (for
the rat, the advance distance that ranks the best policy).

A plain, single dm_env joins through `SerialBatch`, which steps B copies
one after another behind the same batched API.

Exactness: every rollout of a batch runs its own theta, and every batched
operation (the policy's stacked matmul, the environment's step rule) is row
by row, so a rollout's result never depends on which rollouts share its
batch, nor on the batch size.
"""

from collections.abc import Callable
from collections.abc import Mapping
from collections.abc import Sequence
import dataclasses
from typing import Any, cast

import dm_env
from dm_env import specs
import numpy as np

from rat_suite.ars import normalizer
from rat_suite.ars import policy as policy_lib


@dataclasses.dataclass(frozen=True)
class EnvironmentHooks:
  """What ARS needs to know of an environment; every field picklable.

  Attributes:
    make_env: Builds a batched dm_env (see the module doc).
    flatten: Batched observation -> (n, obs_size) float64 states.
    reset_with_seeds: (env, env_ids, seeds) -> the batched FIRST TimeStep of
      those rats, each on the episode its seed gives.
    episode_metric: (env, env_id) -> a float measured at the end of that
      rat's episode (e.g. the distance walked), or None: then the return
      ranks the best policy.
    fingerprint: env -> a string naming what makes the environment's
      dynamics (for the rat, `rat_suite.twin.fingerprint_of_env`), stored in
      every checkpoint; a resume under another one is refused. None: ''.
    reset_with_levels: (env, env_ids, seeds, levels) -> as
      `reset_with_seeds`, each rat's episode at its curriculum level's
      value (None: the environment as it is; `curriculum`). None: the
      environment takes no curriculum.
  """

  make_env: Callable[[], Any]
  flatten: Callable[[Any], np.ndarray]
  reset_with_seeds: Callable[[Any, np.ndarray, Sequence[int]], dm_env.TimeStep]
  episode_metric: Callable[[Any, int], float] | None = None
  fingerprint: Callable[[Any], str] | None = None
  reset_with_levels: (
    Callable[
      [Any, np.ndarray, Sequence[int], Sequence[float | None]], dm_env.TimeStep
    ]
    | None
  ) = None


def reset(
  env,
  hooks: EnvironmentHooks,
  env_ids: np.ndarray,
  seeds: Sequence[int],
  levels: Sequence[float | None] | None = None,
) -> dm_env.TimeStep:
  """Resets rats `env_ids` on `seeds`, at `levels` when any is not None."""
  if levels is None or all(level is None for level in levels):
    return hooks.reset_with_seeds(env, env_ids, seeds)
  if hooks.reset_with_levels is None:
    raise ValueError(
      'A curriculum level was asked for, but this environment takes none '
      '(its EnvironmentHooks have no reset_with_levels).'
    )
  return hooks.reset_with_levels(env, env_ids, seeds, levels)


@dataclasses.dataclass(frozen=True)
class RolloutResult:
  """One episode: return, length, metric and the states' statistics."""

  total_reward: float
  steps: int
  metric: float
  terminated: bool
  """The episode ended in a terminal state (discount 0): for the rat, a fall."""
  observation_stats: normalizer.ObservationStats | None


_LAST = int(dm_env.StepType.LAST)


def sizes(env, hooks: EnvironmentHooks) -> tuple[int, int]:
  """(obs_size, action_size) of a batched environment."""
  action_size = int(env.action_spec().shape[-1])
  time_step = hooks.reset_with_seeds(env, np.arange(1), [0])
  obs_size = int(hooks.flatten(time_step.observation).shape[-1])
  return obs_size, action_size


def run_rollouts(
  env,
  hooks: EnvironmentHooks,
  thetas: np.ndarray,
  stats: normalizer.ObservationStats,
  std_floor: float,
  seeds: Sequence[int],
  collect_stats: Sequence[bool],
  levels: Sequence[float | None] | None = None,
) -> list[RolloutResult]:
  """Runs one episode per theta, `env.batch_size` at a time.

  Args:
    env: A batched dm_env from `hooks.make_env`.
    hooks: The environment's hooks.
    thetas: (R, obs_size, action_size), one policy per rollout.
    stats: The normaliser statistics all rollouts act with.
    std_floor: See `normalizer.normalization_arrays`.
    seeds: (R,) the seed of each rollout's episode.
    collect_stats: (R,) whether to return the statistics of the states.
    levels: (R,) each rollout's curriculum level value, None for none
      (`reset`); None: no curriculum.

  Returns:
    R results in rollout order.
  """
  mean, inv_std = normalizer.normalization_arrays(stats, std_floor)
  mean, inv_std = mean[None], inv_std[None]
  results: list[RolloutResult | None] = [None] * len(thetas)
  batch = int(env.batch_size)
  for start in range(0, len(thetas), batch):
    chunk = np.arange(start, min(start + batch, len(thetas)))
    ids = np.arange(len(chunk))
    time_step = reset(
      env,
      hooks,
      ids,
      [seeds[int(j)] for j in chunk],
      None if levels is None else [levels[int(j)] for j in chunk],
    )
    chunk_thetas = thetas[chunk]
    returns = np.zeros(len(chunk))
    # Every rollout of the chunk starts at step 0, so a rollout that ends
    # at loop step t has taken t steps.
    t = 0
    # trace[t][i]: rat i's state at step t. A rat is active from step 0 to
    # its end, so its states are the first steps[i] rows of its column.
    trace: list[np.ndarray] = []
    steps = np.zeros(len(chunk), dtype=np.int64)  # Each one's, at its end.
    collect = any(collect_stats[int(j)] for j in chunk)
    active = ids
    while len(active):
      # While every rollout of the chunk runs (the usual case: training runs
      # whole episodes), plain slices instead of fancy indexing.
      rows = slice(None) if len(active) == len(chunk) else active
      states = hooks.flatten(time_step.observation)
      if collect:
        if rows is active:
          row = np.empty((len(chunk), states.shape[-1]))
          row[active] = states
          trace.append(row)
        else:
          trace.append(states)
      actions = policy_lib.policy_actions(
        chunk_thetas[rows], mean, inv_std, states
      )
      # Every rat of the environment: no ids (its cheaper whole-batch path).
      time_step = env.step(actions, None if len(active) == batch else active)
      returns[rows] += np.asarray(time_step.reward, dtype=np.float64)
      t += 1
      done = np.asarray(time_step.step_type) == _LAST
      if not done.any():
        continue
      terminal = np.asarray(time_step.discount) == 0.0
      for k in np.flatnonzero(done):
        i = active[k]
        metric = (
          float(hooks.episode_metric(env, int(i)))
          if hooks.episode_metric
          else float(returns[i])
        )
        steps[i] = t
        results[chunk[i]] = RolloutResult(
          total_reward=float(returns[i]),
          steps=t,
          metric=metric,
          terminated=bool(terminal[k]),
          observation_stats=None,
        )
      keep = ~done
      active = active[keep]
      time_step = dm_env.TimeStep(
        step_type=np.asarray(time_step.step_type)[keep],
        reward=np.asarray(time_step.reward)[keep],
        discount=np.asarray(time_step.discount)[keep],
        observation=_select(time_step.observation, keep),
      )
    if collect:
      trace_array = np.stack(trace, axis=1)  # (rats, steps, obs_size)
      for i in ids:
        if collect_stats[chunk[i]]:
          results[chunk[i]] = dataclasses.replace(
            results[chunk[i]],
            observation_stats=normalizer.stats_from_batch(
              trace_array[i, : steps[i]]
            ),
          )
  # Every rollout ran to its episode's end: no result is left None.
  return cast(list[RolloutResult], results)


def _select(observation, keep: np.ndarray):
  if isinstance(observation, Mapping):
    return {
      name: np.asarray(value)[keep] for name, value in observation.items()
    }
  return np.asarray(observation)[keep]


class SerialBatch:
  """B single dm_envs behind the batched API, stepped one after another.

  For any dm_env that has no batched form. `seed_env(env, seed)` seeds one
  environment before its reset (dm_env has no seed API); observations are
  stacked per key (dicts) or as arrays.
  """

  def __init__(
    self,
    make_single: Callable[[], dm_env.Environment],
    batch_size: int,
    seed_env: Callable[[dm_env.Environment, int], None],
  ) -> None:
    if batch_size < 1:
      raise ValueError(f'batch_size must be >= 1, got {batch_size!r}.')
    self._envs = [make_single() for _ in range(batch_size)]
    self._seed_env = seed_env
    self._needs_reset = np.ones(batch_size, dtype=bool)

  @property
  def batch_size(self) -> int:
    return len(self._envs)

  def action_spec(self) -> specs.Array:
    spec = self._envs[0].action_spec()
    return specs.Array((self.batch_size,) + tuple(spec.shape), spec.dtype)

  def reset(
    self, env_id=None, seeds: Sequence[int] | None = None
  ) -> dm_env.TimeStep:
    ids = np.arange(self.batch_size) if env_id is None else np.asarray(env_id)
    steps = []
    for k, i in enumerate(ids):
      if seeds is not None:
        self._seed_env(self._envs[i], seeds[k])
      steps.append(self._envs[i].reset())
      self._needs_reset[i] = False
    return _stack(steps)

  def close(self) -> None:
    for env in self._envs:
      env.close()

  def step(self, action, env_id=None) -> dm_env.TimeStep:
    ids = np.arange(self.batch_size) if env_id is None else np.asarray(env_id)
    steps = []
    for k, i in enumerate(ids):
      if self._needs_reset[i]:
        steps.append(self._envs[i].reset())
        self._needs_reset[i] = False
        continue
      time_step = self._envs[i].step(action[k])
      self._needs_reset[i] = time_step.last()
      steps.append(time_step)
    return _stack(steps)


def _stack(steps: Sequence[dm_env.TimeStep]) -> dm_env.TimeStep:
  first = steps[0].observation
  observation: dict[str, np.ndarray] | np.ndarray
  if isinstance(first, Mapping):
    observation = {
      name: np.stack([np.asarray(s.observation[name]) for s in steps])
      for name in first
    }
  else:
    observation = np.stack([np.asarray(s.observation) for s in steps])
  return dm_env.TimeStep(
    step_type=np.array([int(s.step_type) for s in steps], dtype=np.int32),
    reward=np.array([0.0 if s.reward is None else s.reward for s in steps]),
    discount=np.array(
      [1.0 if s.discount is None else s.discount for s in steps]
    ),
    observation=observation,
  )
