"""The results pipeline's one intermediate: the scores of a set of runs.

Every figure an experiment, a curve or a claim reports is a function of a
`Scores`: for a set of finished runs, each run's facts (its trainer's
summary) and training progress, and what was measured of each run (or fixed
method) on each test scene, one list of episode measures per run, like
rliable's score dictionaries (method -> scores over runs and tasks). The
pipeline has three stages:

  measure  `read_runs` takes the runs' facts and progress from their
           folders, `measure` the test episodes an experiment `needs`
           (`Need`), through the caches of `measure`; the only stage that
           reads a run folder or steps a physics.
  derive   each experiment (`paper.EXPERIMENTS`) and claim (`claims`) is a
           pure function of the scores, so a hand-made `Scores` tests it.
  present  tables, figures, Markdown and JSON (`paper`, `campaign_report`,
           `tables`, `writers`), written under one deferred stop.

`reproduce` and the campaign report differ only in which runs they read:
every run of an experiment, trained if missing (`runs.ensure_runs`), or the
campaign's finished runs, with the others `pending`.
"""

from collections.abc import Iterable
from collections.abc import Sequence
import dataclasses
import json
import os
from typing import Any, NamedTuple

import numpy as np

from rat_suite.common import seeding
from rat_suite.experiments import measure as measure_lib
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import statistics

Episodes = list[dict[str, Any]]
"""One run's (or fixed method's) measures of its episodes on one scene."""


@dataclasses.dataclass(frozen=True, order=True)
class Fixed:
  """A method with nothing to train (the pure Bezier gait): one policy."""

  method: str

  @property
  def name(self) -> str:
    return f'{self.method} (fixed)'


Source = runs_lib.RunSpec | Fixed
"""What a measure is of: a training run, or a fixed method's policy."""

TEST = 'test'
"""The protocol's test episodes' measures (`EpisodeMetrics.as_dict`)."""
TRACES = 'traces'
"""The first `protocol.trace_episodes` test episodes traced
(`EpisodeTrace.summary`: the foot clearances of Table V)."""
EPISODE_TRACE = 'episode_trace'
"""Test episode 0 traced in full (an `EpisodeTrace`: Fig. 7's foot path)."""
MONTAGE = 'montage'
"""Test episode 0 traced with `Montage.frames` pictures (Fig. 6): its
`Pictures`."""
KINDS = (TEST, TRACES, EPISODE_TRACE, MONTAGE)


@dataclasses.dataclass(frozen=True)
class Montage:
  """The pictures of a `MONTAGE` need: this many, evenly over the episode,
  from this camera."""

  frames: int = 6
  camera: measure_lib.Camera = measure_lib.Camera()


class Pictures(NamedTuple):
  """A MONTAGE need measured: the steps pictured and the traced episode,
  its `frames` the pictures."""

  frame_steps: list[int]
  trace: measure_lib.EpisodeTrace


@dataclasses.dataclass(frozen=True)
class Need:
  """One measurement a derivation reads: `kind` of `source` on `scene`."""

  source: Source
  scene: str
  kind: str = TEST


@dataclasses.dataclass(frozen=True)
class RunFacts:
  """What a finished run's folder says, read once."""

  summary: dict[str, Any]
  """`Trainer.summary`: epochs, wall time, best epoch, twin fingerprint."""
  progress: dict[str, np.ndarray]
  """`Trainer.progress`: its per-epoch (or per-update) columns."""


@dataclasses.dataclass
class Scores:
  """Everything measured of a set of runs (see the module doc).

  Attributes:
    protocol: Whose test episodes, epochs and seeds.
    runs: The runs taken (finished), in order, with their facts.
    pending: The runs asked for but not finished (the campaign's).
    measured: Each `Need` measured: `Episodes` for TEST and TRACES, an
      `EpisodeTrace` for EPISODE_TRACE and MONTAGE.
  """

  protocol: protocol_lib.Protocol
  runs: dict[runs_lib.RunSpec, RunFacts]
  pending: tuple[runs_lib.RunStatus, ...] = ()
  measured: dict[Need, Any] = dataclasses.field(default_factory=dict)

  # -------------------------------------------------------- the runs --
  def specs(
    self, method: str | None = None, task: str | None = None
  ) -> list[runs_lib.RunSpec]:
    """The runs taken, in order; of `method` and/or trained on `task`."""
    return [
      s
      for s in self.runs
      if (method is None or s.method == method)
      and (task is None or s.task == task)
    ]

  def only(self, specs: Iterable[runs_lib.RunSpec]) -> 'Scores':
    """These scores restricted to the runs `specs` (those taken), in the
    order of `specs`; the pending runs kept."""
    chosen = [s for s in specs if s in self.runs]
    # The measures are shared, not copied: what one derivation measures
    # another of the same report reads.
    return Scores(
      self.protocol,
      {s: self.runs[s] for s in chosen},
      self.pending,
      self.measured,
    )

  def pending_of(
    self, specs: Iterable[runs_lib.RunSpec]
  ) -> list[runs_lib.RunStatus]:
    """The pending runs among `specs`, in the order of `specs`."""
    by_spec = {p.spec: p for p in self.pending}
    return [by_spec[s] for s in specs if s in by_spec]

  def summary(self, spec: runs_lib.RunSpec) -> dict[str, Any]:
    return self.runs[spec].summary

  def progress(self, spec: runs_lib.RunSpec) -> dict[str, np.ndarray]:
    return self.runs[spec].progress

  # ---------------------------------------------------- the measures --
  def get(self, source: Source, scene: str, kind: str = TEST) -> Any:
    """The measure `kind` of `source` on `scene`; a KeyError names a
    measure that the derivation did not declare in its needs."""
    need = Need(source, scene, kind)
    if need not in self.measured:
      raise KeyError(
        f'{kind} of {source.name} on {scene!r} was not measured: add it to '
        "the derivation's needs."
      )
    return self.measured[need]

  def episodes(
    self, specs: Sequence[Source], scene: str, kind: str = TEST
  ) -> list[Episodes]:
    """Each source's episodes of `kind` on `scene`: the per-seed lists that
    `statistics.outcome` pools."""
    return [self.get(s, scene, kind) for s in specs]

  def outcome(
    self,
    specs: Sequence[Source],
    scene: str,
    measure: str,
    kind: str = TEST,
  ) -> dict[str, Any]:
    """`statistics.outcome` of `measure` over these runs' episodes."""
    return statistics.outcome(self.episodes(specs, scene, kind), measure)


# ------------------------------------------------------------ measure --
def test_needs(
  sources: Iterable[Source], scenes: Iterable[str], kind: str = TEST
) -> list[Need]:
  """`kind` of every source on every scene."""
  scenes = list(scenes)
  return [Need(s, scene, kind) for s in sources for scene in scenes]


def read_runs(
  root: str,
  specs: Sequence[runs_lib.RunSpec],
  protocol: protocol_lib.Protocol,
  pending: Sequence[runs_lib.RunStatus] = (),
) -> Scores:
  """The facts and progress of the (finished) runs `specs` in `root`,
  nothing measured yet."""
  facts = {}
  for spec in specs:
    trainer = methods_lib.trainer_of(spec.method)
    folder = runs_lib.run_dir(root, spec)
    facts[spec] = RunFacts(trainer.summary(folder), trainer.progress(folder))
  return Scores(protocol, facts, tuple(pending))


@dataclasses.dataclass(frozen=True)
class Measurer:
  """Where the measure stage finds policies and keeps its caches.

  Attributes:
    root: The protocol's folder of the work directory (the runs).
    cache_root: The caches' folder
      (`<cache_root>/runs/<method>/<task>/seed_<n>/{test,traces}/<scene>.json`
      and `<cache_root>/fixed/<method>/`); None: beside the runs in `root`.
      A report on runs that another process owns (the campaign's) caches
      elsewhere, so that it never writes into their folders.
    montage: The pictures of a MONTAGE need.
  """

  root: str
  cache_root: str | None = None
  montage: Montage = Montage()

  def policy(self, source: Source):
    """(policy, policy id, cache folder) of a run or a fixed method."""
    cache_root = self.cache_root or self.root
    if isinstance(source, Fixed):
      return (
        methods_lib.get(source.method).fixed(),
        f'fixed:{source.method}',
        os.path.join(cache_root, 'fixed', source.method),
      )
    trainer = methods_lib.trainer_of(source.method)
    run = runs_lib.run_dir(self.root, source)
    policy_id = json.dumps(trainer.summary(run), sort_keys=True)
    return trainer.policy(run), policy_id, runs_lib.run_dir(cache_root, source)

  def measure_one(self, need: Need, protocol: protocol_lib.Protocol) -> Any:
    """One need measured (TEST and TRACES through their caches)."""
    if need.kind not in KINDS:
      raise ValueError(
        f'Unknown measure kind {need.kind!r}; allowed: {", ".join(KINDS)}.'
      )
    policy, policy_id, folder = self.policy(need.source)
    if need.kind == TEST:
      return measure_lib.measure_test_episodes(
        policy, policy_id, need.scene, protocol, os.path.join(folder, TEST)
      )
    if need.kind == TRACES:
      return measure_lib.trace_test_episodes(
        policy, policy_id, need.scene, protocol, os.path.join(folder, TRACES)
      )
    seed = seeding.test_seed(protocol.evaluation_seed, 0)
    policy = measure_lib.protocol_policy(policy, protocol)
    if need.kind == EPISODE_TRACE:
      return measure_lib.trace_episode(policy, need.scene, seed)
    frame_steps = montage_frame_steps(protocol, self.montage.frames)
    trace = measure_lib.trace_episode(
      policy, need.scene, seed, frame_steps, self.montage.camera
    )
    return Pictures(frame_steps, trace)


def montage_frame_steps(
  protocol: protocol_lib.Protocol, frames: int
) -> list[int]:
  """The steps of a montage's `frames` pictures, evenly from start to end."""
  steps = protocol.steps_per_episode
  return [round(s) for s in np.linspace(0, steps, frames)]


def measure(
  scores: Scores, needs: Iterable[Need], measurer: Measurer
) -> Scores:
  """`scores`, filled in place, with every need of `needs` measured (once
  each: the scores of one report share their measures; those of runs not
  taken are skipped, so a derivation sees only the runs it has)."""
  for need in needs:
    if need in scores.measured:
      continue
    if not isinstance(need.source, Fixed) and need.source not in scores.runs:
      continue
    scores.measured[need] = measurer.measure_one(need, scores.protocol)
  return scores
