r"""Evaluates a trained policy (or a fixed gait) on one or more tasks.

    python -m rat_suite.scripts.evaluate --checkpoint=runs/x/checkpoint.npz \
        --task=planks --episodes=4
    python -m rat_suite.scripts.evaluate --policy=pure_bezier \
        --task=flat,planks,hills,logs

Prints, per episode and task: advance distance, maximum advance, maximum
lateral offset, whether the rat fell, and the std of the accelerometer per
axis (Table VI); then the same as JSON (also written to --json_output).
Definitions: rat_suite/metrics.py. The episodes are test episodes
(`seeding.test_seed`), apart from those that trained the policy or chose it
as the run's best; every policy meets the same ones for the same --seed.
"""

import json
import sys

from absl import app
from absl import flags
import ml_collections

import rat_suite
from rat_suite import evaluation
from rat_suite import scripts
from rat_suite import training
from rat_suite.common import maths_library
from rat_suite.common import run_files

_CHECKPOINT = flags.DEFINE_string(
  'checkpoint', None, 'An ARS checkpoint (checkpoint.npz).'
)
_WHICH = flags.DEFINE_enum(
  'which', 'best', ['best', 'last'], 'Which policy of the checkpoint.'
)
_POLICY = flags.DEFINE_enum(
  'policy',
  None,
  list(evaluation.FIXED_POLICIES),
  "A fixed gait instead of a checkpoint: pure_bezier (the paper's "
  'benchmark) or zero (the zero action of --controller).',
)
_CONTROLLER = flags.DEFINE_string(
  'controller', 'bezier', 'Action interface of a fixed --policy.'
)
_TASKS = flags.DEFINE_list(
  'task', ['flat'], f'Tasks, comma-separated; from {rat_suite.ALL}.'
)
_EPISODES = flags.DEFINE_integer('episodes', 1, 'Episodes per task.')
_SEED = flags.DEFINE_integer(
  'seed',
  0,
  'Evaluation seed: episode i runs on test episode '
  'seeding.test_seed(seed, i), never a training or validation one.',
)
_STEPS = flags.DEFINE_integer(
  'episode_steps',
  None,
  'Steps an episode; default: the training setting '
  "(5000 = 10 s for the paper's).",
)
_NOISE = flags.DEFINE_float(
  'initial_joint_noise',
  None,
  'Std (rad) of noise on the initial joint '
  'angles. The fixed scenes are deterministic: without noise, repeated '
  'episodes there are identical.',
)
_WALKER = flags.DEFINE_string(
  'walker_json',
  None,
  "The rat's settings as a JSON object, e.g. "
  '\'{"servo_max_speed": 6.5}\'; default: those of the training run (or '
  "the model's own for a fixed --policy).",
)
_JSON = flags.DEFINE_string('json_output', None, 'Also write the JSON here.')


def main(argv):
  del argv
  with scripts.usage_errors():
    evaluation.check_tasks(_TASKS.value)
    policy = evaluation.chosen_policy(
      _CHECKPOINT.value, _POLICY.value, _CONTROLLER.value, _WHICH.value
    )
  if _WALKER.value is not None:
    try:
      walker_kwargs = json.loads(_WALKER.value)
    except json.JSONDecodeError as error:
      raise app.UsageError(f'--walker_json is not JSON: {error}') from None
    _check_walker(walker_kwargs)
    policy = policy.with_task_kwargs(
      dict(policy.task_kwargs, walker_kwargs=walker_kwargs)
    )
  if _NOISE.value is not None:
    policy = policy.with_task_kwargs(
      dict(policy.task_kwargs, initial_joint_noise=_NOISE.value)
    )
  note = maths_library.mismatch_note()
  if note is not None:
    print(f'Note: {note}', file=sys.stderr)
  report = {
    'policy': policy.label,
    'controller': policy.controller,
    'seed': _SEED.value,
    'tasks': {},
  }
  rows = []
  for task in _TASKS.value:
    episodes = evaluation.evaluate(
      policy, task, _EPISODES.value, _SEED.value, _STEPS.value
    )
    rows += [(f'{task} #{i}', e) for i, e in enumerate(episodes)]
    report['tasks'][task] = {
      'summary': evaluation.summary(episodes),
      'episodes': [e.as_dict() for e in episodes],
    }
  print(f'Policy: {policy.label}, controller {policy.controller!r}')
  print(evaluation.format_table(rows))
  text = evaluation.to_json(report)
  print(text)
  if _JSON.value:
    run_files.write_text_atomically(_JSON.value, text + '\n')


def _check_walker(walker_kwargs) -> None:
  """A usage error for --walker_json settings the rat lacks or refuses,
  before any episode runs."""
  from rat_suite.walkers import rat  # pylint: disable=g-import-not-at-top

  if not isinstance(walker_kwargs, dict):
    raise app.UsageError(
      f'--walker_json must be a JSON object, got {_WALKER.value!r}.'
    )
  try:
    # The training config's rule for unknown settings, then the rat's own.
    training.walker_settings(
      ml_collections.ConfigDict({'walker': walker_kwargs})
    )
    rat.Rat(**walker_kwargs)
  except ValueError as error:
    raise app.UsageError(f'--walker_json: {error}') from None


if __name__ == '__main__':
  app.run(main)
