"""Evaluating a policy on a task: the measures of the paper's Tables IV-VI.

Policies run through the batched environment (`rat_suite.batched`) and the
policy rule of training (`ars.policy.policy_actions`), so a distance logged
in training and one measured here mean the same thing (see
`rat_suite.metrics` for the definitions). Episode `i` is test episode `i`:
its terrain and start pose come from `seeding.test_seed(seed, i)`, a stream
apart from the training and validation ones, so a policy is never reported
on an episode that trained it or chose it as "best" (docs/reproduce.md).
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import functools
import json
from typing import Any, Protocol, Self

import dm_env
import numpy as np

import rat_suite
from rat_suite import metrics as metrics_lib
from rat_suite import training
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import normalizer
from rat_suite.ars import policy as policy_lib
from rat_suite.common import seeding
from rat_suite.control import fixed_policies
from rat_suite.ppo import checkpoint as ppo_checkpoint
from rat_suite.tasks import layout

FIXED_POLICIES = ('pure_bezier', 'zero')


class Policy(Protocol):
  """What evaluation runs: a rule from flat states to actions, and the
  environment it was made for.

  Every user (the batched evaluation, the viewer's and the tracer's
  one-environment loops) calls `actions` on a batch of flat states (Eq. 6),
  so a new kind of policy implements this and nothing else.
  """

  @property
  def label(self) -> str:
    """Names the policy in reports."""

  @property
  def controller(self) -> str:
    """The action interface it drives."""

  @property
  def controller_config(self) -> dict[str, Any]:
    """The interface's settings."""

  @property
  def task_kwargs(self) -> dict[str, Any]:
    """Keyword arguments of `rat_suite.load` (the task, rat and reward)."""

  def actions(self, states: np.ndarray, action_size: int) -> np.ndarray:
    """(n, action_size) actions of (n, state_size) flat states; row i
    depends on state i only."""

  def with_task_kwargs(self, task_kwargs: dict[str, Any]) -> 'Policy':
    """The same policy in another environment (e.g. a protocol's start
    noise and episode length)."""


@dataclasses.dataclass(frozen=True)
class _Settings:
  """The environment half of a `Policy`."""

  label: str
  controller: str
  controller_config: dict[str, Any]
  task_kwargs: dict[str, Any]

  def with_task_kwargs(self, task_kwargs: dict[str, Any]) -> Self:
    return dataclasses.replace(self, task_kwargs=dict(task_kwargs))


@dataclasses.dataclass(frozen=True)
class LinearPolicy(_Settings):
  """An ARS checkpoint's policy: theta and the statistics it normalises
  with, run by the policy rule of training (`ars.policy.policy_actions`)."""

  theta: np.ndarray
  stats: normalizer.ObservationStats
  std_floor: float = normalizer.DEFAULT_STD_FLOOR

  @functools.cached_property
  def _normalization(self) -> tuple[np.ndarray, np.ndarray]:
    return normalizer.normalization_arrays(self.stats, self.std_floor)

  def actions(self, states: np.ndarray, action_size: int) -> np.ndarray:
    del action_size  # theta's.
    mean, inv_std = self._normalization
    thetas = np.repeat(np.asarray(self.theta)[None], len(states), axis=0)
    return policy_lib.policy_actions(thetas, mean[None], inv_std[None], states)


@dataclasses.dataclass(frozen=True)
class ConstantPolicy(_Settings):
  """The same action at every step; None: the zero action of whatever size
  the environment's action has."""

  action: np.ndarray | None = None

  def actions(self, states: np.ndarray, action_size: int) -> np.ndarray:
    action = np.zeros(action_size) if self.action is None else self.action
    return np.repeat(
      np.asarray(action, dtype=np.float64)[None], len(states), axis=0
    )


@dataclasses.dataclass(frozen=True)
class PpoPolicy(_Settings):
  """A PPO checkpoint's actor, run deterministically (its mean action)."""

  actor: Callable[[np.ndarray], np.ndarray]

  def actions(self, states: np.ndarray, action_size: int) -> np.ndarray:
    del action_size  # The actor's.
    return self.actor(states)


def from_checkpoint(path: str, which: str = 'best') -> Policy:
  """The best or last policy of a training checkpoint, with its settings.

  'best' is the last policy while the run has evaluated none yet
  (`TrainerState.policy`).
  """
  checkpoint_lib.check_policy_choice(which)
  if ppo_checkpoint.is_checkpoint(path):
    return from_ppo_checkpoint(path)
  state = checkpoint_lib.load_checkpoint(path)
  theta, stats = state.policy(which)
  config = state.config
  try:
    # The rat is the trained one; the training arena's settings are not
    # carried over: evaluation runs each scene at its own defaults.
    task_kwargs = training.rat_task_kwargs(config)
    controller, controller_config = training.controller_settings(config)
    std_floor = training.normalizer_std_floor(config)
  except (KeyError, TypeError, AttributeError, ValueError) as error:
    raise checkpoint_lib.CheckpointError(
      f'{path} holds no usable training config ({error!r}).'
    ) from None
  return LinearPolicy(
    label=f'{path} ({which})',
    controller=controller,
    controller_config=controller_config,
    task_kwargs=task_kwargs,
    theta=np.asarray(theta),
    stats=stats,
    std_floor=std_floor,
  )


def from_ppo_checkpoint(path: str) -> Policy:
  """A PPO checkpoint's policy, run deterministically (its mean action).

  A PPO run keeps only its last policy, so `from_checkpoint`'s `which` has
  no effect on it. The environment is the training run's, set up as for an
  ARS checkpoint: its task settings, rat and reward, each scene's own arena.
  Needs the `[ppo]` extra.
  """
  # Imported here: PyTorch is optional, and only PPO checkpoints need it.
  from rat_suite.ppo import trainer as ppo_trainer  # pylint: disable=g-import-not-at-top

  actor, saved = ppo_trainer.load_policy(path)
  config = saved.config
  try:
    task_kwargs = training.rat_task_kwargs(config)
    controller, controller_config = training.controller_settings(config)
  except (KeyError, TypeError, AttributeError, ValueError) as error:
    raise ppo_checkpoint.CheckpointError(
      f'{path} holds no usable training config ({error!r}).'
    ) from None
  return PpoPolicy(
    label=f'{path} (PPO, last)',
    controller=controller,
    controller_config=controller_config,
    task_kwargs=task_kwargs,
    actor=actor,
  )


def chosen_policy(
  checkpoint: str | None,
  fixed: str | None,
  controller: str = 'bezier',
  which: str = 'best',
) -> Policy:
  """The policy a script's --checkpoint or --policy names (exactly one).

  An empty checkpoint (a shell glob that matched nothing) counts as none.

  Raises:
    ValueError: for both or neither.
  """
  if bool(checkpoint) == (fixed is not None):
    raise ValueError('Give exactly one of --checkpoint or --policy.')
  if checkpoint:
    return from_checkpoint(checkpoint, which)
  assert fixed is not None  # Exactly one of the two is given (above).
  return fixed_policy(fixed, controller)


def check_tasks(tasks: Sequence[str]) -> None:
  """ValueError naming the unknown task names and the valid ones."""
  unknown = [t for t in tasks if t not in rat_suite.ALL]
  if unknown:
    raise ValueError(
      f'Unknown task(s) {unknown}; valid: {", ".join(rat_suite.ALL)}.'
    )


def fixed_policy(
  name: str,
  controller: str = 'bezier',
  controller_config: dict[str, Any] | None = None,
  task_kwargs: dict[str, Any] | None = None,
) -> Policy:
  """'pure_bezier' (the paper's benchmark gait) or 'zero' (the zero action)."""
  if name not in FIXED_POLICIES:
    raise ValueError(
      f'Unknown fixed policy {name!r}; allowed: {", ".join(FIXED_POLICIES)}.'
    )
  controller_config = dict(controller_config or {})
  if name == 'pure_bezier':
    if controller != 'bezier':
      raise ValueError(
        "The pure Bezier gait runs on the 'bezier' controller, "
        f'got {controller!r}.'
      )
    action = fixed_policies.pure_bezier_action(
      controller_config.get('convention', 'authors')
    )
  else:
    action = None  # Sized by the environment.
  return ConstantPolicy(
    label=name,
    controller=controller,
    controller_config=controller_config,
    task_kwargs=dict(task_kwargs or {}),
    action=action,
  )


def evaluate(
  policy: Policy,
  task: str,
  episodes: int = 1,
  seed: int = 0,
  episode_steps: int | None = None,
) -> list[metrics_lib.EpisodeMetrics]:
  """Runs test episodes 0 to `episodes` - 1 of `policy` on `task`.

  Args:
    policy: What to run (`from_checkpoint`, `fixed_policy`).
    task: A name of `rat_suite.ALL`.
    episodes: How many test episodes.
    seed: The evaluation seed of `seeding.test_seed`: the same seed gives
      every policy the same episodes.
    episode_steps: Overrides the policy's steps per episode.

  Returns:
    One `EpisodeMetrics` per episode, in order.
  """
  if episodes < 1:
    raise ValueError(f'episodes must be >= 1, got {episodes!r}.')
  task_kwargs = dict(policy.task_kwargs)
  if episode_steps is not None:
    task_kwargs['episode_steps'] = int(episode_steps)
  factory = training.RatEnvFactory(
    task=task,
    controller=policy.controller,
    controller_config=dict(policy.controller_config),
    task_kwargs=task_kwargs,
    batch_size=episodes,
    record_gait=True,
  )
  env = factory()
  time_step = env.reset(
    seeds=[seeding.test_seed(seed, i) for i in range(episodes)]
  )
  action_size = env.action_spec().shape[-1]
  include_phases = bool(task_kwargs.get('include_phases', False))
  active = np.arange(episodes)
  results: list = [None] * episodes
  while len(active):
    actions = policy.actions(
      layout.flat_state(time_step.observation, include_phases), action_size
    )
    time_step = env.step(actions, active)
    done = np.asarray(time_step.step_type) == dm_env.StepType.LAST
    for i in active[done]:
      results[i] = dataclasses.replace(
        env.episode_metrics(int(i)), gait=env.gait_realism(int(i))
      )
    time_step = time_step._replace(
      observation={k: v[~done] for k, v in time_step.observation.items()}
    )
    active = active[~done]
  env.close()
  return results


def summary(episodes: Sequence[metrics_lib.EpisodeMetrics]) -> dict[str, Any]:
  """Means over episodes (and the fall count) of every metric."""
  return {
    'episodes': len(episodes),
    'advance_distance': float(np.mean([e.advance_distance for e in episodes])),
    'max_advance': float(np.mean([e.max_advance for e in episodes])),
    'max_lateral_offset': float(
      np.mean([e.max_lateral_offset for e in episodes])
    ),
    'falls': int(sum(e.fell for e in episodes)),
    'accelerometer_std': [
      float(v) for v in np.mean([e.accelerometer_std for e in episodes], axis=0)
    ],
    'max_climb': float(np.mean([e.max_climb for e in episodes])),
    'mean_forward_speed': float(
      np.mean([e.mean_forward_speed for e in episodes])
    ),
    **_gait_summary(episodes),
  }


GAIT_SUMMARY_FIELDS = (
  'peak_joint_speed',
  'peak_speed_ratio',
  'joint_speed_p99',
  'dominant_frequency_hz',
  'airborne_fraction',
  'foot_slip_m',
  'mechanical_energy_j',
  'mean_power_w',
  'cost_of_transport',
)
"""The gait-realism figures (`metrics.GaitRealism`) averaged in a summary."""


def _gait_summary(episodes) -> dict[str, Any]:
  gaits = [e.gait for e in episodes if e.gait is not None]
  if not gaits:
    return {}
  return {
    'gait': {
      name: float(np.mean([getattr(g, name) for g in gaits]))
      for name in GAIT_SUMMARY_FIELDS
    }
  }


def format_table(rows: Sequence[tuple[str, metrics_lib.EpisodeMetrics]]) -> str:
  """A plain-text table, one row per (label, episode metrics)."""
  header = (
    f'{"episode":<24} {"advance m":>9} {"max adv m":>9} '
    f'{"lateral m":>9} {"fell":>5} {"acc std x":>9} {"acc std y":>9} '
    f'{"acc std z":>9} {"steps":>6}'
  )
  lines = [header, '-' * len(header)]
  for label, e in rows:
    sx, sy, sz = e.accelerometer_std
    lines.append(
      f'{label:<24} {e.advance_distance:9.3f} {e.max_advance:9.3f} '
      f'{e.max_lateral_offset:9.3f} {e.fell!s:>5} {sx:9.3f} '
      f'{sy:9.3f} {sz:9.3f} {e.steps:6d}'
    )
  return '\n'.join(lines)


def to_json(report: dict[str, Any]) -> str:
  return json.dumps(report, indent=2, sort_keys=True)


def dm_env_policy(
  policy: Policy, action_spec
) -> Callable[[dm_env.TimeStep], np.ndarray]:
  """`policy` as a callable `time_step -> action`, for any dm_env loop
  (dm_control's viewer, a user's own loop): a batch of one, so the same
  actions as `evaluate`."""
  include_phases = bool(policy.task_kwargs.get('include_phases', False))
  action_size = action_spec.shape[-1]

  def act(time_step: dm_env.TimeStep) -> np.ndarray:
    state = layout.flat_state(time_step.observation, include_phases)
    return policy.actions(state[None], action_size)[0]

  return act


def viewer_inputs(
  task: str, controller: str, policy: str, checkpoint: str | None, seed: int
):
  """The environment loader and policy for dm_control's viewer.

  `policy` is 'zero' or 'none' (the viewer's own sliders); a checkpoint
  overrides it. Kept here, apart from the viewer script, so that it is tested
  where no display exists.

  With a checkpoint, the environment takes the training run's controller and
  settings, so the policy sees the state it was trained on.
  """
  if checkpoint:
    to_run = from_checkpoint(checkpoint)
  elif policy == 'zero':
    to_run = fixed_policy('zero', controller)
  else:
    to_run = None
  if to_run is None:

    def plain_environment_loader():
      return rat_suite.load(task, controller=controller, seed=seed)

    return plain_environment_loader, None

  def environment_loader():
    return rat_suite.load(
      task,
      controller=to_run.controller,
      controller_config=to_run.controller_config or None,
      seed=seed,
      **to_run.task_kwargs,
    )

  agent = dm_env_policy(to_run, environment_loader().action_spec())
  return environment_loader, agent
