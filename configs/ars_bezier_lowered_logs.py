"""The paper's method on the logs scene with its four tall logs lowered: the
short lever probes of issue 33 (docs/results.md, "The terrain curriculum").

    python -m rat_suite.scripts.train --config=configs/ars_bezier_lowered_logs.py:0.02 \
        --config.ars.num_epochs=40 --config.num_workers=1 --workdir=runs/logs_at_2cm

The number after the colon is the tall logs' proud height in metres (the
scene's: 0.03); the three low logs stay at 1 cm. `arena.proud_heights` is a
list, which absl's config flags cannot override from the command line, so
the height comes in here. Validation episodes run on the lowered scene too.
"""

from rat_suite import training

LOW_LOGS = (0.01,) * 3
"""The scene's three 1 cm logs, as designed."""


def get_config(tall_height: str = '0.03'):
  config = training.default_config('bezier', 'logs')
  height = float(tall_height)
  if not 0.0 < height <= config.arena.radius:
    raise ValueError(
      f"The tall logs' proud height must be in (0, {config.arena.radius:g}] "
      f'm (the log radius), got {tall_height!r}.'
    )
  config.arena.proud_heights = list(LOW_LOGS) + [height] * 4
  return config
