r"""Opens a rat_suite task in dm_control's interactive viewer.

    python -m rat_suite.scripts.view --task=planks
    python -m rat_suite.scripts.view --task=flat --controller=joint --policy=zero

The default policy is the zero action: with the 'bezier' controller that is
the paper's template (pure Bezier) gait, so the rat walks. `--policy=none`
leaves the actions to the viewer's own sliders. `--checkpoint` runs a trained
ARS policy.
"""

from absl import app
from absl import flags

import rat_suite
from rat_suite import evaluation
from rat_suite import scripts

_TASK = flags.DEFINE_enum('task', 'flat', list(rat_suite.ALL), 'Task to view.')
_CONTROLLER = flags.DEFINE_string(
  'controller',
  'bezier',
  "Action interface: 'bezier', 'rahme', 'foot_position' or 'joint'.",
)
_POLICY = flags.DEFINE_enum(
  'policy',
  'zero',
  ['zero', 'none'],
  'Policy that drives the rat when no checkpoint is given.',
)
_CHECKPOINT = flags.DEFINE_string(
  'checkpoint', None, 'An ARS checkpoint to run instead of --policy.'
)
_SEED = flags.DEFINE_integer('seed', 0, 'Environment seed.')


def main(argv):
  del argv
  # Imported here so that the loader above is testable where no display exists.
  from dm_control import viewer  # pylint: disable=g-import-not-at-top

  with scripts.usage_errors():
    environment_loader, agent = evaluation.viewer_inputs(
      _TASK.value,
      _CONTROLLER.value,
      _POLICY.value,
      _CHECKPOINT.value,
      _SEED.value,
    )
  viewer.launch(environment_loader, policy=agent)


if __name__ == '__main__':
  app.run(main)
