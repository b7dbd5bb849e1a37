"""Training runs, one folder each: skipped when finished, resumed when not.

A run is (method, training task, seed) and lives in
`<root>/runs/<method>/<task>/seed_<seed>/`, where `<root>` is the workdir's
folder for the protocol (`<workdir>/<protocol>`), so runs of two protocols
never mix. Experiments that need the same run share it: Table IV's runs of
our method on the fixed scenes are Fig. 5's.
"""

import dataclasses
import os
import time
from typing import Callable, Iterable, Sequence

from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import protocol as protocol_lib


@dataclasses.dataclass(frozen=True, order=True)
class RunSpec:
  """One training run."""
  method: str
  task: str
  seed: int

  @property
  def name(self) -> str:
    return f'{self.method}/{self.task}/seed_{self.seed}'


@dataclasses.dataclass(frozen=True)
class RunStatus:
  spec: RunSpec
  epochs_done: int
  num_epochs: int

  @property
  def finished(self) -> bool:
    return self.epochs_done >= self.num_epochs


def run_dir(root: str, spec: RunSpec) -> str:
  return os.path.join(root, 'runs', spec.method, spec.task,
                      f'seed_{spec.seed}')


def specs_for(method_names: Iterable[str], tasks: Iterable[str],
              seeds: Iterable[int]) -> list[RunSpec]:
  """Every (method, task, seed) of trained methods, in a stable order."""
  tasks, seeds = list(tasks), list(seeds)
  return [RunSpec(m, t, s) for m in method_names
          if methods_lib.get(m).trained for t in tasks for s in seeds]


def status(root: str, spec: RunSpec,
           protocol: protocol_lib.Protocol) -> RunStatus:
  method = methods_lib.get(spec.method)
  done = method.trainer.epochs_done(method, spec.task, spec.seed, protocol,
                                    run_dir(root, spec))
  return RunStatus(spec, done, protocol.num_epochs)


def ensure_runs(root: str, specs: Sequence[RunSpec],
                protocol: protocol_lib.Protocol,
                execution: methods_lib.Execution,
                log: Callable[[str], None] = print) -> list[RunStatus]:
  """Trains every run of `specs` that is not finished; their final status.

  A finished run (its checkpoint holds `protocol.num_epochs` epochs of this
  very config) is skipped without building an environment; an unfinished one
  resumes from its checkpoint; a folder holding another config's run is an
  error, not overwritten.
  """
  unique = sorted(set(specs), key=specs.index)
  statuses = []
  for k, spec in enumerate(unique):
    current = status(root, spec, protocol)
    prefix = f'[{k + 1}/{len(unique)} {spec.name}]'
    if current.finished:
      log(f'{prefix} finished ({current.epochs_done} epochs): skipped.')
      statuses.append(current)
      continue
    left = protocol.num_epochs - current.epochs_done
    method = methods_lib.get(spec.method)
    estimate = method.trainer.relative_cost * protocol_lib.estimate_seconds(
        protocol, [(spec.task, left)])
    what = (f'resuming after epoch {current.epochs_done}'
            if current.epochs_done else 'training')
    log(f'{prefix} {what}: {left} epochs, about '
        f'{protocol_lib.format_seconds(estimate)}.')
    started = time.perf_counter()
    method.trainer.train(method, spec.task, spec.seed, protocol, execution,
                         run_dir(root, spec),
                         log=lambda line, p=prefix: log(f'{p} {line}'))
    log(f'{prefix} done in '
        f'{protocol_lib.format_seconds(time.perf_counter() - started)}.')
    statuses.append(status(root, spec, protocol))
  return statuses
