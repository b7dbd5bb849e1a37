"""Measure, derive, present: the one path from runs to result files.

`reproduce` and the campaign report both go through here and differ only in
which runs they take:

  reproduce  every run of an experiment, trained first where it is missing
             or unfinished (`runs.ensure_runs`): `run_experiment(s)`;
  campaign   its finished runs only, the others pending
             (`campaign_report`).

Either way the runs' facts are read once (`scores.read_runs`), the
experiment's needs measured through the caches (`scores.measure`), its
results derived as a pure function of the scores (`paper.Experiment.derive`)
and written with the same facts (`result_facts`): `<results_dir>/<name>/
<name>.json` (everything, with the protocol and the command), `<name>.csv`
(the table's rows) and `<name>.png` (its figure). `reproduce` also copies
the policies it used to `<results_dir>/policies/<method>/<task>/seed_<n>/`.
Several experiments are measured before any file is written, and the files
are written as one set under a deferred stop.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import os
import time
from typing import Any

from rat_suite.common import stops
from rat_suite.experiments import measure
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import paper
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib
from rat_suite.experiments import scores as scores_lib
from rat_suite.experiments import statistics
from rat_suite.experiments import writers


@dataclasses.dataclass
class Context:
  """Where an experiment runs and writes, and how.

  Attributes:
    protocol: Epochs, seeds and episodes.
    root: The protocol's folder of the work directory (runs, caches).
    results_dir: Where the results go (e.g. results/short).
    execution: The rollout backend of training.
    log: Receives progress lines.
    camera: The view of Fig. 6.
    montage_frames: Pictures per row of Fig. 6.
    cache_root: Where the test measurements are cached
      (`scores.Measurer.cache_root`); None: beside the runs in `root`.
  """

  protocol: protocol_lib.Protocol
  root: str
  results_dir: str
  execution: methods_lib.Execution = methods_lib.Execution()
  log: Callable[[str], None] = print
  camera: measure.Camera = measure.Camera()
  montage_frames: int = 6
  cache_root: str | None = None

  def command(self, experiment: str) -> str:
    """The command that reproduces `experiment` into these runs."""
    return reproduce_command(experiment, self.protocol.name, self.workdir)

  @property
  def workdir(self) -> str:
    """The --workdir that holds `root` (`<workdir>/<protocol>`)."""
    return os.path.dirname(os.path.normpath(self.root)) or '.'

  def measurer(self) -> scores_lib.Measurer:
    return scores_lib.Measurer(
      self.root,
      self.cache_root,
      scores_lib.Montage(self.montage_frames, self.camera),
    )

  def read_runs(
    self,
    specs: Sequence[runs_lib.RunSpec],
    pending: Sequence[runs_lib.RunStatus] = (),
  ) -> scores_lib.Scores:
    """The scores of `specs` (finished), nothing measured yet."""
    return scores_lib.read_runs(self.root, specs, self.protocol, pending)


def reproduce_command(experiment: str, protocol: str, workdir: str) -> str:
  """The command line that reproduces `experiment` under `protocol` with
  its runs in `workdir` (the one rule for every place that prints it)."""
  return (
    f'python -m rat_suite.scripts.reproduce --experiment={experiment} '
    f'--protocol={protocol} --workdir={_shown_path(workdir)}'
  )


def _shown_path(path: str) -> str:
  """`path` relative to the working folder when it lies inside it (so that
  a committed command runs from a clone), else as given."""
  relative = os.path.relpath(os.path.abspath(path))
  return path if relative.startswith('..') else relative


# -------------------------------------------------- measure and derive --
def derive(
  name: str, scores: scores_lib.Scores, measurer: scores_lib.Measurer
) -> dict[str, Any]:
  """Experiment `name` on the runs of `scores`: its needs measured (into
  `scores`), then derived; its figure still to draw ('figure')."""
  experiment = paper.get(name)
  scores_lib.measure(scores, experiment.needs(scores), measurer)
  return experiment.derive(scores)


def result_facts(
  name: str, command: str, scores: scores_lib.Scores
) -> dict[str, Any]:
  """What every result's JSON says beside its numbers: the experiment, the
  command that made it, the protocol, each run's facts and the versions."""
  facts = [dict(run=s.name, **scores.summary(s)) for s in scores.runs]
  return dict(
    experiment=name,
    command=command,
    protocol=scores.protocol.describe(),
    runs=facts,
    training_wall_time_s=float(sum(f['wall_time_s'] for f in facts)),
    measures='rat_suite/metrics.py; docs/reproduce.md',
    seed_spread=statistics.SEED_SPREAD,
    versions=writers.versions(),
  )


@dataclasses.dataclass
class Derived:
  """An experiment derived, its results not yet written."""

  name: str
  specs: list[runs_lib.RunSpec]
  result: dict[str, Any]
  rows: list[dict[str, Any]]
  draw: Callable[[str], object] | None


def derived(
  name: str,
  scores: scores_lib.Scores,
  result: dict[str, Any],
  json_rows: bool | None = None,
) -> Derived:
  """`result` split into what is written where: the JSON (without the
  figure, and without the rows where they go in the CSV only: an
  experiment's `json_rows`, or as given), the CSV's rows and the figure."""
  if json_rows is None:
    json_rows = paper.get(name).json_rows
  draw = result.pop('figure', None)
  rows = result['rows'] if json_rows else result.pop('rows')
  return Derived(name, list(scores.runs), result, rows, draw)


def write(
  one: Derived, results_dir: str, policies_root: str | None = None
) -> str:
  """The figure, CSV and JSON of `one` in `<results_dir>/<name>/`, and with
  `policies_root` (the runs' root) the policies it used copied beside them;
  callers hold a stop off around it (`stops.deferred`). Returns the
  folder."""
  if policies_root is not None:
    for spec in one.specs:
      trainer = methods_lib.trainer_of(spec.method)
      writers.copy_policy(
        results_dir,
        spec,
        trainer.policy_files(runs_lib.run_dir(policies_root, spec)),
      )
  folder = os.path.join(results_dir, one.name)
  writers.write_result_files(folder, one.name, one.result, one.rows, one.draw)
  return folder


# ----------------------------------------------------------- reproduce --
def _measure_experiment(name: str, ctx: Context) -> Derived:
  """Trains what experiment `name` lacks, measures it (cached), derives."""
  started = time.perf_counter()
  specs = paper.required_runs(name, ctx.protocol.seeds)
  runs_lib.ensure_runs(ctx.root, specs, ctx.protocol, ctx.execution, ctx.log)
  scores = ctx.read_runs(specs)
  result = derive(name, scores, ctx.measurer())
  result.update(result_facts(name, ctx.command(name), scores))
  result['wall_time_s'] = time.perf_counter() - started
  return derived(name, scores, result)


def _write(one: Derived, ctx: Context) -> None:
  folder = write(one, ctx.results_dir, policies_root=ctx.root)
  ctx.log(
    f'{one.name}: results in {folder} '
    f'({protocol_lib.format_seconds(one.result["wall_time_s"])}).'
  )


def run_experiment(name: str, ctx: Context) -> dict[str, Any]:
  """Runs experiment `name` and writes its results; returns the JSON data.
  The results are one set: a stop waits for the last file (seconds)."""
  one = _measure_experiment(name, ctx)
  with stops.deferred():
    _write(one, ctx)
  return one.result


def run_experiments(names: Sequence[str], ctx: Context) -> None:
  """Runs the experiments `names` in order. With several, every run is
  trained and every experiment measured before any result is written, and
  the writes are one set under a deferred stop: experiments share runs and
  their policies, so writing each as it is done would leave a stopped run
  of several with new policies beside the tables of old ones. A stop or a
  file error notes where it came."""
  if len(names) == 1:
    with stops.noted(f'in experiment {names[0]}'):
      run_experiment(names[0], ctx)
    return
  specs = [
    spec
    for name in names
    for spec in paper.required_runs(name, ctx.protocol.seeds)
  ]
  ctx.log(
    f'{len(names)} experiments: training their {len(set(specs))} runs, then '
    'measuring each; no result is written until all are measured.'
  )
  with stops.noted(f'while training the runs of {", ".join(names)}'):
    runs_lib.ensure_runs(ctx.root, specs, ctx.protocol, ctx.execution, ctx.log)
  measured = []
  for name in names:
    with stops.noted(f'in experiment {name}'):
      measured.append(_measure_experiment(name, ctx))
  with stops.noted('while writing the results'), stops.deferred():
    for one in measured:
      _write(one, ctx)
