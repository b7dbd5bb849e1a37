"""The paper-length campaign: the runs of the paper's main claims, in cells.

A cell is a set of runs (methods x tasks x the protocol's seeds), trained
in order of priority: a runner starts the next cell's runs once every run of
this one is finished or held by another runner, so that a campaign cut off
leaves whole comparisons behind, earliest first:

  1. 'compared': ours and Rahme et al. on 'random' and on flat (Tables V and
     VI, Fig. 5's flat panel for both);
  2. 'scenes': ours on planks, hills and logs (Table IV, Fig. 5's ours);
  3. 'ppo': PPO-end and PPO-pos on flat and 'random' at the protocol's PPO
     budget (the paper's 500 episodes);
  4. 'logs_probe': a probe, not a claim of the paper: ours trained on logs
     on an ideal servo (`methods`' 'ours_ideal_servo'), to tell whether
     NeRmo's servo or the generator's reach stops ours at the 3 cm logs.
     Its runs change the walker, so they are on a twin of their own, kept
     apart from the paper's cells in the progress file and the report;
  5. 'curriculum' (beyond the paper, issue 33): ours with the terrain
     curriculum on logs and on 'random' (NeRmo's servo, the frozen twin);
  6. 'authors_servo' (beyond the paper, issue 33): ours on the paper's own
     actuators on logs and flat, a twin of its own;
  7. 'curriculum_levers' (beyond the paper, issue 33): the curriculum's
     levers, one at a time, on logs (a level held until passed; steps of
     0.25 cm);
  8. to 10. Fig. 5 in full (issue 34): ARS-end and ARS-pos on the four
     scenes, Rahme et al. on planks, hills and logs, PPO-end and PPO-pos on
     planks, hills and logs.

The runs are `rat_suite.experiments.runs`' (one folder a run, resumable, a
lock per run), so `reproduce`'s experiments later find them finished. After
every run the campaign writes `campaign.json` beside the runs: each cell's
runs with the epochs done, the twin fingerprint, the hours left and the
command that resumes it.
"""

from collections.abc import Callable
from collections.abc import Sequence
import dataclasses
import json
import os
from typing import Any

from rat_suite.common import run_files
from rat_suite.experiments import methods as methods_lib
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs as runs_lib


@dataclasses.dataclass(frozen=True)
class Cell:
  """A finished set of runs: every method on every task, every seed."""

  name: str
  methods: tuple[str, ...]
  tasks: tuple[str, ...]
  claims: str
  probe: bool = False
  """Beyond the paper's claims (another servo, a curriculum): reported
  beside them, not among them; its runs may be on a twin of their own."""

  def specs(self, seeds: Sequence[int]) -> list[runs_lib.RunSpec]:
    return runs_lib.specs_for(self.methods, self.tasks, seeds)


CELLS = (
  Cell(
    'compared',
    ('ours', 'rahme'),
    ('random', 'flat'),
    'Tables V and VI; Fig. 5, flat panel',
  ),
  Cell('scenes', ('ours',), ('planks', 'hills', 'logs'), 'Table IV; Fig. 5'),
  Cell('ppo', ('ppo_end', 'ppo_pos'), ('flat', 'random'), 'PPO against ours'),
  Cell(
    'logs_probe',
    ('ours_ideal_servo',),
    ('logs',),
    'what crossing the 3 cm logs takes: ours on an ideal servo',
    probe=True,
  ),
  Cell(
    'curriculum',
    ('ours_curriculum',),
    ('logs', 'random'),
    'climbing the 3 cm logs: ours with a terrain curriculum',
    probe=True,
  ),
  Cell(
    'authors_servo',
    ('ours_authors_servo',),
    ('logs', 'flat'),
    "the paper's own actuators: ours on the authors' servo",
    probe=True,
  ),
  Cell(
    'curriculum_levers',
    ('ours_curriculum_k35', 'ours_curriculum_hold', 'ours_curriculum_fine'),
    ('logs',),
    "climbing the 3 cm logs: the curriculum's levers, one at a time",
    probe=True,
  ),
  Cell(
    'fig5_ars',
    ('ars_end', 'ars_pos'),
    protocol_lib.SCENES,
    'Fig. 5 in full: ARS-end and ARS-pos on every scene',
  ),
  Cell(
    'fig5_rahme',
    ('rahme',),
    ('planks', 'hills', 'logs'),
    'Fig. 5 in full: Rahme et al. on the obstacle scenes',
  ),
  Cell(
    'fig5_ppo',
    ('ppo_end', 'ppo_pos'),
    ('planks', 'hills', 'logs'),
    'Fig. 5 in full: PPO-end and PPO-pos on the obstacle scenes',
  ),
)
"""The campaign's cells, in the order they run."""

PROGRESS_NAME = 'campaign.json'


def command(workdir: str, protocol: protocol_lib.Protocol) -> str:
  return (
    'python -m rat_suite.scripts.campaign '
    f'--workdir={workdir} --protocol={protocol.name}'
  )


def seconds_left(
  status: runs_lib.RunStatus, protocol: protocol_lib.Protocol
) -> float:
  """A run's training time left on 2 cores by its trainer's estimate
  (`methods.Trainer.seconds_left`)."""
  left = status.num_epochs - status.epochs_done
  return methods_lib.trainer_of(status.spec.method).seconds_left(
    status.spec.task, protocol, left
  )


def progress(
  root: str, protocol: protocol_lib.Protocol, workdir: str
) -> dict[str, Any]:
  """Where the campaign stands, from the run folders alone."""
  cells, total_left, fingerprints = [], 0.0, set()
  for cell in CELLS:
    rows, cell_fingerprints = [], set()
    for spec in cell.specs(protocol.seeds):
      status = runs_lib.status(root, spec, protocol)
      left = seconds_left(status, protocol)
      total_left += left
      trainer = methods_lib.trainer_of(spec.method)
      summary = (
        trainer.summary(runs_lib.run_dir(root, spec))
        if status.epochs_done
        else {}
      )
      fingerprint = summary.get('twin_fingerprint')
      if fingerprint:
        cell_fingerprints.add(fingerprint)
      rows.append(
        {
          'run': spec.name,
          'epochs_done': status.epochs_done,
          'num_epochs': status.num_epochs,
          'finished': status.finished,
          'wall_time_s': summary.get('wall_time_s', 0.0),
          'best_validation_advance': summary.get('best_validation_advance'),
          'twin_fingerprint': fingerprint,
        }
      )
    cells.append(
      {
        'cell': cell.name,
        'claims': cell.claims,
        'probe': cell.probe,
        'finished': all(r['finished'] for r in rows),
        'runs': rows,
        'twin_fingerprints': sorted(cell_fingerprints),
      }
    )
    if not cell.probe:
      fingerprints |= cell_fingerprints
  return {
    'protocol': protocol.describe(),
    'command': command(workdir, protocol),
    'cells': cells,
    'finished': all(c['finished'] for c in cells),
    'seconds_left_estimate': total_left,
    'hours_left_estimate': round(total_left / 3600, 2),
    # The paper's cells' twins: one, or the campaign mixes physics. A
    # probe cell's are its own (each cell lists its own).
    'twin_fingerprints': sorted(fingerprints),
  }


def write_progress(root: str, protocol, workdir: str) -> dict[str, Any]:
  """Writes `root/campaign.json` atomically; returns what it wrote."""
  data = progress(root, protocol, workdir)
  os.makedirs(root, exist_ok=True)

  def write(f) -> None:
    json.dump(data, f, indent=1, sort_keys=True)
    f.write('\n')

  run_files.write_atomically(os.path.join(root, PROGRESS_NAME), write)
  return data


def compress_finished(
  root: str, protocol: protocol_lib.Protocol, cells: Sequence[Cell] = CELLS
) -> int:
  """Compresses the progress CSV of every finished run of `cells` under
  `root` (`run_files.compress_progress`; every reader takes either): a
  finished run's progress is only read, and compressed it takes under half
  the room, so the committed results stay small. Returns how many."""
  count = 0
  for cell in cells:
    for spec in cell.specs(protocol.seeds):
      if runs_lib.status(root, spec, protocol).finished:
        trainer = methods_lib.trainer_of(spec.method)
        run_dir = runs_lib.run_dir(root, spec)
        count += run_files.compress_progress(trainer.progress_path(run_dir))
  return count


def run(
  workdir: str,
  protocol: protocol_lib.Protocol,
  execution: methods_lib.Execution = methods_lib.Execution(),
  log: Callable[[str], None] = print,
  cells: Sequence[Cell] = CELLS,
  poll_seconds: float = 30.0,
) -> dict[str, Any]:
  """Trains the cells in order, the runs of each in order; resumable.

  Several runners may share `workdir` (`runs.ensure_runs`' locks): each
  trains the runs of the current cell that no other holds, in order. One
  whose cell has only runs that other runners hold goes on to the next
  cell rather than wait with a core idle, so the cells still start in
  their order of priority; at each cell's start it first takes an earlier
  cell's run that no runner holds any more (its runner stopped or died),
  and after the last cell it waits for the runs others hold and takes over
  any whose runner dies. A PPO run keeps one
  core busy, so during the 'ppo' cell a second runner on a 2-core machine
  trains two at once (docs/reproduce.md). The progress file is rewritten,
  and every finished run's progress CSV compressed (`compress_finished`),
  at the start and after every run. `poll_seconds`: how often a runner left with only other
  runners' runs looks at them again.
  """
  root = os.path.join(workdir, protocol.name)

  def after_each_run(_=None) -> None:
    compress_finished(root, protocol, cells)
    write_progress(root, protocol, workdir)

  after_each_run()

  def ensure(specs: Sequence[runs_lib.RunSpec], wait_for_others: bool):
    runs_lib.ensure_runs(
      root,
      specs,
      protocol,
      execution,
      log,
      poll_seconds,
      after_each=after_each_run,
      wait_for_others=wait_for_others,
    )

  for k, cell in enumerate(cells):
    log(f'cell {cell.name!r} ({cell.claims}):')
    # An earlier cell's run left unfinished (its runner stopped or died
    # while this one worked ahead) comes first.
    earlier = [
      spec
      for before in cells[:k]
      for spec in before.specs(protocol.seeds)
      if not runs_lib.status(root, spec, protocol).finished
    ]
    ensure(earlier + cell.specs(protocol.seeds), wait_for_others=False)
  held = [
    spec
    for cell in cells
    for spec in cell.specs(protocol.seeds)
    if not runs_lib.status(root, spec, protocol).finished
  ]
  if held:
    log(
      'waiting for the runs other runners hold: '
      f'{", ".join(spec.name for spec in held)}'
    )
    ensure(held, wait_for_others=True)
  return write_progress(root, protocol, workdir)
