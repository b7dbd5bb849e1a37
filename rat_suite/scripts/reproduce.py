r"""Reproduces one of the paper's experiments (or all), resumably.

    MUJOCO_GL=egl python -m rat_suite.scripts.reproduce --experiment=table4 \
        --workdir=runs/reproduce --protocol=short
    python -m rat_suite.scripts.reproduce --experiment=all \
        --workdir=runs/reproduce --protocol=short --dry_run

Experiments: fig5, table4, table5, table6, fig6, fig7, ppo, ablation (see
`rat_suite.experiments.paper`). Training runs live in
`<workdir>/<protocol>/runs/<method>/<task>/seed_<n>/`; a rerun skips the
finished ones and resumes the unfinished ones from their checkpoints, and
experiments share runs (Table IV's are Fig. 5's). Results (JSON, CSV, PNG and
the policies) go to --results_dir, by default `results/<protocol>`, the
committed ones; `all` trains every run and measures every experiment before
it writes any results (then all of them at once, a stop waiting for the
last file), so a stopped `all` leaves the committed results as they were.
--dry_run lists the runs and the estimated time left.
The protocol, its seed streams and the time estimates: docs/reproduce.md.

Without a display rat_suite renders fig6's pictures with EGL.

SIGTERM or Ctrl-C stops it cleanly (docs/stops.md): the training workers
end, the lock files are released, the last checkpoint of the run in training
stays, one line on stderr says where it stopped and the command that
resumes, and the exit status is 128 + the signal's number (143, 130). A file
that cannot be written (a full disk) stops it with one line naming the file
and the cause, and exit status 1.
"""

import os

from absl import app
from absl import flags

from rat_suite.ars import backends
from rat_suite.common import stops
from rat_suite.experiments import methods
from rat_suite.experiments import paper
from rat_suite.experiments import pipeline
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import runs

_EXPERIMENT = flags.DEFINE_enum(
  'experiment',
  None,
  list(paper.EXPERIMENTS) + ['all'],
  'The experiment to reproduce; all runs them in order.',
  required=True,
)
_WORKDIR = flags.DEFINE_string(
  'workdir', None, 'Folder of the training runs and caches.', required=True
)
_PROTOCOL = flags.DEFINE_enum(
  'protocol',
  'short',
  list(protocol_lib.PROTOCOLS),
  'short (15 epochs a run) or paper (500); --dry_run gives the time.',
)
_RESULTS = flags.DEFINE_string(
  'results_dir', None, 'Where results go; default results/<protocol>.'
)
_BACKEND = flags.DEFINE_enum(
  'backend',
  'process',
  list(backends.BACKENDS),
  'Where the rollouts of training run.',
)
_WORKERS = flags.DEFINE_integer(
  'num_workers', 0, 'Rollout workers; 0: every core.'
)
_RAY = flags.DEFINE_string('ray_address', '', "Ray cluster ('' starts one).")
_DRY_RUN = flags.DEFINE_bool(
  'dry_run', False, 'List the runs and the time left; train nothing.'
)


def plan(names, protocol: protocol_lib.Protocol, root: str) -> list[str]:
  """Lines that say, per experiment, which runs are done and the time left."""
  lines, counted = [], set()
  total = 0.0
  for name in names:
    seconds = 0.0
    specs = paper.required_runs(name, protocol.seeds)
    done = 0
    for spec in specs:
      current = runs.status(root, spec, protocol)
      done += current.finished
      if spec not in counted:
        counted.add(spec)
        seconds += methods.trainer_of(spec.method).seconds_left(
          spec.task, protocol, protocol.num_epochs - current.epochs_done
        )
    total += seconds
    lines.append(
      f'{name}: {done}/{len(specs)} runs finished; about '
      f'{protocol_lib.format_seconds(seconds)} of training left '
      'beyond the experiments before it'
    )
  lines.append(
    f'all listed: about {protocol_lib.format_seconds(total)} of '
    'training, plus a few minutes of tests'
  )
  return lines


def main(argv):
  del argv
  with stops.script_exit('rat_suite.scripts.reproduce'):
    _reproduce()


def _reproduce():
  protocol = protocol_lib.get(_PROTOCOL.value)
  names = (
    list(paper.EXPERIMENTS)
    if _EXPERIMENT.value == 'all'
    else [_EXPERIMENT.value]
  )
  root = os.path.join(_WORKDIR.value, protocol.name)
  print(protocol.summary_line())
  if _DRY_RUN.value:
    print('\n'.join(plan(names, protocol, root)))
    return
  ctx = pipeline.Context(
    protocol=protocol,
    root=root,
    results_dir=_RESULTS.value or os.path.join('results', protocol.name),
    execution=methods.Execution(_BACKEND.value, _WORKERS.value, _RAY.value),
  )
  pipeline.run_experiments(names, ctx)


if __name__ == '__main__':
  app.run(main)
