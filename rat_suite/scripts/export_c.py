r"""Exports a trained policy to C99 for the robot's microcontroller.

    python -m rat_suite.scripts.export_c \
        --checkpoint=runs/ars_bezier_random/checkpoint.npz --output_dir=rat_c

Writes rat_policy.h and rat_policy.c: the normaliser, theta, the policy, the
gait clock, the controller's foot curve and the IK, as constant tables and
float arithmetic (no heap, only <math.h>). The header documents the call, the
state vector and the joint order; docs/export_c.md has
the build, the control loop and the measured footprint.
"""

from absl import app
from absl import flags

from rat_suite import scripts
from rat_suite.common import stops
from rat_suite.export import c_policy

_CHECKPOINT = flags.DEFINE_string(
  'checkpoint', None, 'An ARS checkpoint (checkpoint.npz).'
)
_OUTPUT_DIR = flags.DEFINE_string(
  'output_dir', None, 'Folder for rat_policy.h and rat_policy.c.'
)
_WHICH = flags.DEFINE_enum(
  'which',
  'best',
  ['best', 'last'],
  'The policy with the best evaluation distance, or the last one.',
)
_PRECISION = flags.DEFINE_enum(
  'precision',
  'float',
  list(c_policy.PRECISIONS),
  'Arithmetic of the tables and the step: float (a Cortex-M4F has a '
  'single-precision FPU only) or double.',
)
_EXAMPLE = flags.DEFINE_boolean(
  'example',
  False,
  'Also write rat_policy_example.c: a host program with '
  'the control loop that prints the time a step takes.',
)

flags.mark_flags_as_required(['checkpoint', 'output_dir'])


def main(argv):
  del argv
  with stops.script_exit('rat_suite.scripts.export_c'):
    _export()


def _export() -> None:
  # Both are required flags: absl refuses a run without them.
  checkpoint, output_dir = str(_CHECKPOINT.value), str(_OUTPUT_DIR.value)
  with scripts.usage_errors():
    policy = c_policy.policy_from_checkpoint(checkpoint, _WHICH.value)
  paths = c_policy.write_files(
    policy, output_dir, _PRECISION.value, _EXAMPLE.value
  )
  for line in policy.source:
    print(line)
  settings = policy.settings
  print(
    f'controller {settings.controller!r}, state '
    f'{policy.theta.shape[0]}, action {policy.theta.shape[1]}, '
    f'{_PRECISION.value}'
  )
  for path in paths:
    print('wrote', path)


if __name__ == '__main__':
  app.run(main)
