r"""Plots training curves (Fig. 5 style) from one or more work directories.

    python -m rat_suite.scripts.plot_training \
        --workdirs=runs/ars_bezier_flat,runs/ars_bezier_random \
        --baseline=1.234 --output=training_curves.png

Per epoch of an ARS run: the maximum advance distance over the epoch's
rollouts (solid) and the evaluation rollout's distance (thin). Per update of a
PPO run (`train_ppo`): the mean advance of the training episodes that ended in
the update (solid) and their maximum (thin); updates in which no episode
ended have no point. --baseline draws the pure Bezier gait's distance as a
dashed line (measure it with
`python -m rat_suite.scripts.evaluate --policy=pure_bezier`). The x axis is
environment steps (Fig. 5's form, and the only axis that ARS and PPO share)
when any run is PPO's, else epochs; --x_axis chooses. Needs matplotlib
(`pip install -e '.[plot]'`).
"""

import math
import os

from absl import app
from absl import flags

from rat_suite.common import run_files

_WORKDIRS = flags.DEFINE_list(
  'workdirs', None, 'Training work directories.', required=True
)
_BASELINE = flags.DEFINE_float(
  'baseline', None, 'Pure Bezier distance (m) to draw dashed.'
)
_OUTPUT = flags.DEFINE_string('output', 'training_curves.png', 'PNG to write.')
_X_AXIS = flags.DEFINE_enum(
  'x_axis',
  'auto',
  ['auto', 'epoch', 'steps'],
  'epoch (ARS runs only) or environment steps; auto: steps when any run is '
  'a PPO run.',
)


def read_progress(workdir: str) -> dict[str, list[float]]:
  """The columns of `workdir/progress.csv` (or a finished campaign run's
  compressed copy) as float lists."""
  path = os.path.join(workdir, 'progress.csv')
  rows = run_files.progress_rows(path)
  if rows is None:
    raise FileNotFoundError(
      f'No progress.csv in {workdir!r}: is it a training work directory?'
    )
  if not rows:
    raise ValueError(f'{path} has no epochs yet.')
  return run_files.progress_numbers(rows)


def is_ppo(progress: dict[str, list[float]]) -> bool:
  """A PPO run's progress (rows per update) rather than ARS's (per epoch)."""
  return 'update' in progress


def curves(
  progress: dict[str, list[float]], x_axis: str
) -> tuple[list[float], list[float], list[float], tuple[str, str]]:
  """x, the solid and the thin curve of a run, and their labels."""
  if is_ppo(progress):
    if x_axis == 'epoch':
      raise ValueError('A PPO run has updates, not epochs: use --x_axis=steps.')
    keep = [
      i for i, v in enumerate(progress['mean_advance']) if not math.isnan(v)
    ]

    def pick(key):
      return [progress[key][i] for i in keep]

    return (
      pick('total_steps'),
      pick('mean_advance'),
      pick('max_advance'),
      ('PPO, mean advance of the episodes ended', 'their maximum'),
    )
  x = (
    [e + 1 for e in progress['epoch']]
    if x_axis == 'epoch'
    else progress['total_steps']
  )
  return (
    x,
    progress['max_advance'],
    progress['eval_advance'],
    ('max advance per epoch', 'evaluation rollout'),
  )


def main(argv):
  del argv
  try:
    import matplotlib  # pylint: disable=g-import-not-at-top

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  except ImportError as error:
    raise SystemExit(
      "plot_training needs matplotlib: pip install -e '.[plot]'"
    ) from error
  figure, axes = plt.subplots(figsize=(8, 4.5))
  runs = [(workdir, read_progress(workdir)) for workdir in _WORKDIRS.value]
  x_axis = _X_AXIS.value
  if x_axis == 'auto':
    x_axis = 'steps' if any(is_ppo(p) for _, p in runs) else 'epoch'
  for workdir, progress in runs:
    try:
      x, solid, thin, (solid_label, thin_label) = curves(progress, x_axis)
    except ValueError as error:
      raise app.UsageError(f'{workdir}: {error}') from None
    label = os.path.basename(os.path.normpath(workdir))
    (line,) = axes.plot(x, solid, lw=1.8, label=f'{label}: {solid_label}')
    axes.plot(
      x,
      thin,
      lw=0.8,
      alpha=0.7,
      color=line.get_color(),
      label=f'{label}: {thin_label}',
    )
  if _BASELINE.value is not None:
    axes.axhline(
      _BASELINE.value,
      ls='--',
      color='k',
      lw=1,
      label=f'pure Bezier ({_BASELINE.value:.2f} m)',
    )
  axes.set_xlabel('epoch' if x_axis == 'epoch' else 'environment steps')
  axes.set_ylabel('advance distance in 10 s (m)')
  axes.grid(alpha=0.3)
  axes.legend(fontsize=8)
  figure.tight_layout()
  figure.savefig(_OUTPUT.value, dpi=120)
  print(f'Wrote {_OUTPUT.value}')


if __name__ == '__main__':
  app.run(main)
