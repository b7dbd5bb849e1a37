"""How the experiments train and test: epochs, seeds, three episode streams.

Every episode belongs to exactly one of three seed streams
(`rat_suite.common.seeding`), so a policy is never reported on an episode that
trained it or chose it:

  training    `terrain_seed(run_seed, epoch, direction, schedule)`: the ARS
              rollouts;
  validation  `validation_seed(run_seed, k)`, k < `validation_episodes`: the
              trainer's per-epoch evaluation rollouts, whose mean advance
              picks the run's "best" policy;
  test        `test_seed(evaluation_seed, i)`, i < `test_episodes`: every
              reported number; the same episodes for every run and method.

An episode's seed draws its terrain (on 'random') and its start pose: every
protocol run starts from the standing pose plus Gaussian noise of
`start_noise` rad on the joint angles (the task's `initial_joint_noise`), in
training, validation and test alike. So on the fixed scenes, whose terrain
never changes, the validation and test episodes are still different
episodes.

Two protocols: 'paper' (Fig. 5's 500 epochs, 3 seeds) and 'short', sized to
finish every experiment within about 3 hours on 2 cores (docs/reproduce.md
gives the arithmetic; `estimate_seconds` does it).
"""

from collections.abc import Iterable
import dataclasses
import math

SCENES = ('flat', 'planks', 'hills', 'logs')
"""The paper's four fixed scenes (Fig. 4), in its order."""

RANDOM = 'random'
"""The randomised training environment of Section III-B."""

EPOCH_SECONDS_FLAT = 2.7
"""Measured wall time of one ARS epoch (2 x 16 + 1 = 33 episodes of 5000
steps) on flat ground with both cores of the 2-core machine: the unit of
`estimate_seconds`. Re-measure it when the rollout engine changes."""

SCENE_COST = {
  'flat': 1.0,
  'planks': 1.1,
  'hills': 1.5,
  'logs': 1.4,
  'random': 1.3,
}
"""A rollout's cost on each scene relative to flat (the batched
environment's time per rat-step, measured at the start of episodes and
rounded up: contacts with obstacles cost more than standing before them)."""


@dataclasses.dataclass(frozen=True)
class Protocol:
  """How long the runs train and which episodes test them.

  Attributes:
    name: 'short', 'paper', or a test's own.
    num_epochs: ARS epochs of every run.
    seeds: Run seeds; each (method, scene) is trained once per seed.
    validation_episodes: The trainer's evaluation rollouts per epoch.
    test_episodes: Test episodes per (run, scene) of the tables.
    trace_episodes: Test episodes (the first ones) traced in the composer
      environment for the foot measures (Table V's clearance).
    start_noise: Std in rad of the start pose's joint noise (see the module
      docstring).
    evaluation_seed: Entropy of the test stream.
    episode_steps: Steps per episode; None keeps the paper's 5000.
    settle_steps: Settling physics steps; None keeps the task's.
    num_directions: ARS directions N; None keeps the paper's 16.
    top_directions: ARS top directions b; None keeps the paper's 10.
    ppo_episodes: The PPO runs' budget in episodes (of `steps_per_episode`
      steps); None gives them the ARS runs' environment steps instead.
  """

  name: str
  num_epochs: int
  seeds: tuple[int, ...]
  validation_episodes: int = 3
  test_episodes: int = 10
  trace_episodes: int = 3
  start_noise: float = 0.05
  evaluation_seed: int = 0
  episode_steps: int | None = None
  settle_steps: int | None = None
  num_directions: int | None = None
  top_directions: int | None = None
  ppo_episodes: int | None = None

  def __post_init__(self):
    for field in (
      'num_epochs',
      'validation_episodes',
      'test_episodes',
      'trace_episodes',
    ):
      value = getattr(self, field)
      if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(
          f'Protocol.{field} must be a positive integer, got {value!r}.'
        )
    if self.trace_episodes > self.test_episodes:
      raise ValueError(
        'Protocol.trace_episodes must be at most '
        f'test_episodes ({self.test_episodes}), got '
        f'{self.trace_episodes}.'
      )
    if self.ppo_episodes is not None and (
      isinstance(self.ppo_episodes, bool)
      or not isinstance(self.ppo_episodes, int)
      or self.ppo_episodes < 1
    ):
      raise ValueError(
        'Protocol.ppo_episodes must be None or a positive integer, got '
        f'{self.ppo_episodes!r}.'
      )
    if not self.seeds or len(set(self.seeds)) != len(self.seeds):
      raise ValueError(f'Protocol.seeds must be distinct, got {self.seeds!r}.')
    if not self.start_noise >= 0:
      raise ValueError(
        f'Protocol.start_noise must be >= 0, got {self.start_noise!r}.'
      )

  @property
  def rollouts_per_epoch(self) -> int:
    """An ARS epoch's episodes: 2N training rollouts and the validation
    ones (N defaults to the paper's 16)."""
    return 2 * (self.num_directions or 16) + self.validation_episodes

  @property
  def steps_per_episode(self) -> int:
    return self.episode_steps or 5000

  def task_settings(self) -> dict[str, float | int]:
    """The task's settings every episode of the protocol's runs and tests
    takes (a run's `config.env`, a fixed policy's task kwargs): the start
    noise, and the episode's length and settling where it sets them. The
    one rule of both (`methods`, `measure.protocol_policy`)."""
    settings: dict[str, float | int] = {
      'initial_joint_noise': float(self.start_noise)
    }
    if self.episode_steps is not None:
      settings['episode_steps'] = self.episode_steps
    if self.settle_steps is not None:
      settings['settle_steps'] = self.settle_steps
    return settings

  def describe(self) -> dict:
    """The protocol as JSON-ready data, with the seed streams spelled out."""
    out = dataclasses.asdict(self)
    out['seeds'] = list(self.seeds)
    out['streams'] = {
      'training': 'seeding.terrain_seed(run_seed, epoch, direction, '
      "'per_epoch')",
      'validation': 'seeding.validation_seed(run_seed, k), k < '
      f'{self.validation_episodes}',
      'test': f'seeding.test_seed({self.evaluation_seed}, i), i < '
      f'{self.test_episodes}',
    }
    return out

  def summary_line(self) -> str:
    """One line for a table's caption."""
    seeds = ', '.join(str(s) for s in self.seeds)
    return (
      f"protocol '{self.name}': {self.num_epochs} epochs, run seeds "
      f'{seeds}, best of {self.validation_episodes} validation episodes, '
      f'test episodes test_seed({self.evaluation_seed}, 0..'
      f'{self.test_episodes - 1}), start noise {self.start_noise:g} rad'
    )


PROTOCOLS = {
  # Fig. 5's 500 epochs, 3 seeds; PPO at the paper's budget of 500
  # episodes (Section IV-C), not the ARS runs' 87.5 M steps.
  'paper': Protocol(
    name='paper', num_epochs=500, seeds=(0, 1, 2), ppo_episodes=500
  ),
  # 15 epochs x 3 seeds: 68 flat-run units x 15 epochs x 2.9 s = 49 min of
  # training, plus a few minutes of tests (docs/reproduce.md): sized to run
  # beside everything else a 3-hour session does on 2 cores.
  'short': Protocol(name='short', num_epochs=15, seeds=(0, 1, 2)),
}


def get(name: str) -> Protocol:
  """The named protocol; a ValueError lists the names."""
  if name not in PROTOCOLS:
    raise ValueError(
      f'Unknown protocol {name!r}; allowed: {", ".join(PROTOCOLS)}.'
    )
  return PROTOCOLS[name]


def epoch_seconds(protocol: Protocol, task: str) -> float:
  """Estimated wall time of one epoch of `protocol` on `task`, 2 cores."""
  return (
    EPOCH_SECONDS_FLAT
    * protocol.rollouts_per_epoch
    / 33
    * protocol.steps_per_episode
    / 5000
    * SCENE_COST.get(task, max(SCENE_COST.values()))
  )


def estimate_seconds(
  protocol: Protocol, runs: Iterable[tuple[str, float]]
) -> float:
  """Estimated training wall time of (task, epochs left) runs, 2 cores (the
  epochs may be weighted, by a method's relative cost say)."""
  return sum(epoch_seconds(protocol, task) * epochs for task, epochs in runs)


def format_seconds(seconds: float) -> str:
  if seconds >= 3600:
    return f'{seconds / 3600:.1f} h'
  if seconds >= 60:
    return f'{math.ceil(seconds / 60):.0f} min'
  return f'{seconds:.0f} s'
