r"""Trains a PPO baseline (PPO-end or PPO-pos) with Stable-Baselines3.

    python -m rat_suite.scripts.train_ppo --config=configs/ppo_joint.py \
        --config.task=random --workdir=runs/ppo_joint_random

Needs the `[ppo]` extra (`pip install -e '.[ppo]'`). Prints one line per PPO
update (the episodes that ended in it: return, advance distance, falls;
environment steps, speed, time left) and writes to the work directory:
`ppo_checkpoint.zip` (atomic, every update: the SB3 model with VecNormalize's
statistics), `progress.csv`, `config.json`. Run the same command again to
resume after the last update saved; raise `--config.ppo.total_steps` to go on.

SIGTERM or Ctrl-C stops it cleanly (docs/stops.md): the last checkpoint
stays, one line on stderr says where it stopped and the command that
resumes, and the exit status is 128 + the signal's number (143, 130). A file
that cannot be written (a full disk) stops it with one line naming the file
and the cause, and exit status 1.
"""

from absl import app
from absl import flags

from rat_suite import scripts
from rat_suite.common import stops
from rat_suite.ppo import checkpoint
from rat_suite.ppo import rat_env

_CONFIG = scripts.define_config_file(
  'config',
  'configs/ppo_joint.py',
  'A PPO config file (configs/ppo_*.py); '
  'a task may follow it: configs/ppo_joint.py:flat.',
)
_WORKDIR = flags.DEFINE_string(
  'workdir', None, 'Directory for the checkpoint and logs.', required=True
)
_MAX_UPDATES = flags.DEFINE_integer(
  'max_updates_this_call',
  None,
  'Stop after this many updates (resume later with the same command).',
)


def main(argv):
  del argv
  with stops.script_exit('rat_suite.scripts.train_ppo'):
    _train()


def _train():
  config = _CONFIG.value
  ppo = config.ppo
  print(
    f'Training PPO on {config.controller!r} on {config.task!r} for '
    f'{ppo.total_steps} steps ({config.env.batch_size} rats x '
    f'{ppo.n_steps} steps an update, {config.env.episode_steps} steps an '
    f'episode); work directory {_WORKDIR.value}.',
    flush=True,
  )
  result = rat_env.train(
    config,
    _WORKDIR.value,
    log=lambda line: print(line, flush=True),
    max_updates_this_call=_MAX_UPDATES.value,
  )
  print(
    f'Done {result.updates} updates, {result.total_steps} steps. '
    f'Evaluate: python -m rat_suite.scripts.evaluate '
    f'--checkpoint={_WORKDIR.value}/{checkpoint.CHECKPOINT_NAME}',
    flush=True,
  )


if __name__ == '__main__':
  app.run(main, flags_parser=scripts.parse_flags)
