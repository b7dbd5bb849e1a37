r"""Trains a rat_suite policy with ARS v2-top.

    python -m rat_suite.scripts.train --config=configs/ars_bezier.py \
        --config.task=random --workdir=runs/ars_bezier_random

Prints one line per epoch (returns, maximum advance, evaluation distance,
time left) and writes to the work directory: `checkpoint.npz` (atomic, every
epoch), `progress.csv`, `config.json`. Run the same command again to resume a
stopped run where it stopped; raise `--config.ars.num_epochs` to go on.

SIGTERM or Ctrl-C stops it cleanly (docs/stops.md): the rollout workers end,
the last checkpoint stays, one line on stderr says where it stopped and the
command that resumes, and the exit status is 128 + the signal's number (143,
130). A file that cannot be written (a full disk) stops it with one line
naming the file and the cause, and exit status 1.
"""

from absl import app
from absl import flags

from rat_suite import scripts
from rat_suite import training
from rat_suite.ars import trainer
from rat_suite.common import stops

_CONFIG = scripts.define_config_file(
  'config',
  'configs/ars_bezier.py',
  'An ARS config file (see configs/); '
  'a task may follow it: configs/ars_bezier.py:flat.',
)
_WORKDIR = flags.DEFINE_string(
  'workdir', None, 'Directory for the checkpoint and logs.', required=True
)
_MAX_EPOCHS = flags.DEFINE_integer(
  'max_epochs_this_call',
  None,
  'Stop after this many epochs (resume later with the same command).',
)


def main(argv):
  del argv
  with stops.script_exit('rat_suite.scripts.train'):
    _train()


def _train():
  config = _CONFIG.value
  print(
    f'Training {config.controller!r} on {config.task!r} for '
    f'{config.ars.num_epochs} epochs ({config.ars.num_directions} '
    f'directions, {config.env.episode_steps} steps an episode, backend '
    f'{config.backend!r}); work directory {_WORKDIR.value}.',
    flush=True,
  )
  state = training.train(
    config,
    _WORKDIR.value,
    log=lambda line: print(line, flush=True),
    max_epochs_this_call=_MAX_EPOCHS.value,
  )
  print(
    f'Done {state.epoch} epochs; best evaluation distance '
    f'{state.best_distance:.3f} m at epoch {state.best_epoch + 1}. '
    f'Evaluate: python -m rat_suite.scripts.evaluate '
    f'--checkpoint={_WORKDIR.value}/{trainer.CHECKPOINT_NAME}',
    flush=True,
  )


if __name__ == '__main__':
  app.run(main, flags_parser=scripts.parse_flags)
