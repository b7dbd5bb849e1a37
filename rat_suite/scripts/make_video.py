r"""Makes a short video of a trained policy (or a fixed gait) on each scene.

    MUJOCO_GL=egl python -m rat_suite.scripts.make_video \
        --checkpoint=results/short/policies/ours/random/seed_0/checkpoint.npz \
        --task=flat,planks,hills,logs,random --output_dir=videos
    MUJOCO_GL=egl python -m rat_suite.scripts.make_video --policy=pure_bezier \
        --task=planks --seconds=4

Writes `<output_dir>/<label>_<task>.mp4` when imageio is installed, else a
gif (Pillow). Each video is test episode --episode of the scene
(`seeding.test_seed(--seed, --episode)`), with the protocol's start noise,
filmed from the side by a camera that follows the rat. Videos stay out of
results/ unless tiny: git keeps every version of a binary file.
"""

import os

from absl import app
from absl import flags

from rat_suite import evaluation
from rat_suite import scripts
from rat_suite.common import seeding
from rat_suite.experiments import measure
from rat_suite.experiments import protocol as protocol_lib
from rat_suite.experiments import video

_CHECKPOINT = flags.DEFINE_string(
  'checkpoint', None, 'An ARS checkpoint (checkpoint.npz).'
)
_POLICY = flags.DEFINE_enum(
  'policy',
  None,
  list(evaluation.FIXED_POLICIES),
  'A fixed gait instead of a checkpoint.',
)
_LABEL = flags.DEFINE_string(
  'label',
  None,
  "File name prefix; default: the checkpoint's run folder or the policy name.",
)
_TASKS = flags.DEFINE_list(
  'task',
  ['flat', 'planks', 'hills', 'logs', 'random'],
  'Scenes, comma-separated.',
)
_OUTPUT = flags.DEFINE_string('output_dir', 'videos', 'Where videos go.')
_FORMAT = flags.DEFINE_enum(
  'format', 'mp4', ['mp4', 'gif'], 'mp4 (needs imageio; else gif) or gif.'
)
_FPS = flags.DEFINE_float('fps', 10.0, 'Frames per simulated second.')
_SECONDS = flags.DEFINE_float(
  'seconds', None, 'Simulated seconds; default the episode.'
)
_SEED = flags.DEFINE_integer('seed', 0, 'Evaluation seed of the test stream.')
_EPISODE = flags.DEFINE_integer('episode', 0, 'Test episode index.')
# 640 x 480: what a rat does at a 3 cm log is readable (320 x 240 was not).
_WIDTH = flags.DEFINE_integer(
  'width', 640, 'Frame width in pixels.', lower_bound=16
)
_HEIGHT = flags.DEFINE_integer(
  'height', 480, 'Frame height in pixels.', lower_bound=16
)


def main(argv):
  del argv
  with scripts.usage_errors():
    evaluation.check_tasks(_TASKS.value)
    policy = evaluation.chosen_policy(_CHECKPOINT.value, _POLICY.value)
  label = _LABEL.value or (
    os.path.basename(os.path.dirname(os.path.abspath(_CHECKPOINT.value)))
    if _CHECKPOINT.value
    else _POLICY.value
  )
  # The test conditions of the experiments (start noise), not the training's.
  policy = measure.protocol_policy(policy, protocol_lib.get('short'))
  camera = measure.Camera(width=_WIDTH.value, height=_HEIGHT.value)
  os.makedirs(_OUTPUT.value, exist_ok=True)
  for task in _TASKS.value:
    path = os.path.join(_OUTPUT.value, f'{label}_{task}.{_FORMAT.value}')
    written = video.record(
      policy,
      task,
      seeding.test_seed(_SEED.value, _EPISODE.value),
      path,
      _FPS.value,
      _SECONDS.value,
      camera,
    )
    print(f'{task}: {written}')


if __name__ == '__main__':
  app.run(main)
