r"""How fast the servos turn: peak and 99th-percentile joint speeds.

    python -m rat_suite.scripts.joint_speeds --task=flat,planks,hills,logs
    python -m rat_suite.scripts.joint_speeds --walker_json='{"servo_gear_efficiency": 1}'

Two drives, each for --steps control steps on each task (composer env):

- `pure_bezier`: the paper's benchmark gait (the 'bezier' controller's
  template action);
- `bang_bang`: the 'joint' controller's targets at the ends of their ranges,
  every servo's end drawn at random (seed --seed) every --switch_steps
  steps: the hardest a policy can drive the servos.

Each line gives the fastest joint's peak speed and the 99th percentile over
steps of the fastest joint's speed (`metrics.peak_joint_speeds`,
`metrics.fastest_joint_speed_p99`: the gait-realism report's), in rad/s
and as a ratio to the servo's no-load speed. docs/twin.md quotes its output.
"""

import json

from absl import app
from absl import flags

from rat_suite.common import run_files
from rat_suite.experiments import joint_speeds

_TASKS = flags.DEFINE_list('task', ['flat'], 'Tasks to drive the rat on.')
_DRIVES = flags.DEFINE_list(
  'drive', list(joint_speeds.DRIVES), 'pure_bezier and/or bang_bang.'
)
_STEPS = flags.DEFINE_integer('steps', 5000, 'Control steps of each drive.')
_SWITCH = flags.DEFINE_integer(
  'switch_steps', 50, 'bang_bang: steps between new random ends.'
)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the episode and the ends.')
_WALKER = flags.DEFINE_string(
  'walker_json', '{}', 'Walker settings as JSON, e.g. {"servo": "ideal"}.'
)
_JSON = flags.DEFINE_string('json_output', None, 'Also write the JSON here.')


def _line(row: dict) -> str:
  ratio = (
    f' ({row["peak_ratio"]:.2f} / {row["p99_ratio"]:.2f} of no-load)'
    if row['peak_ratio'] is not None
    else ''
  )
  return (
    f'{row["task"]:>7} {row["drive"]:>11}: peak {row["peak_rad_s"]:.2f}, '
    f'p99 {row["p99_rad_s"]:.2f} rad/s{ratio}'
  )


def main(argv):
  del argv
  walker_kwargs = json.loads(_WALKER.value)
  rows = []
  for task in _TASKS.value:
    for name in _DRIVES.value:
      row = joint_speeds.drive(
        task, name, _STEPS.value, _SWITCH.value, _SEED.value, walker_kwargs
      )
      print(_line(row))
      rows.append(row)
  if _JSON.value:
    run_files.write_text_atomically(
      _JSON.value,
      json.dumps({'walker': walker_kwargs, 'rows': rows}, indent=1) + '\n',
    )


if __name__ == '__main__':
  app.run(main)
