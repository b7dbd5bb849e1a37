r"""Plots training curves (Fig. 5 style) from one or more work directories.

    python -m rat_suite.scripts.plot_training \
        --workdirs=runs/ars_bezier_flat,runs/ars_bezier_random \
        --baseline=1.234 --output=training_curves.png

Per epoch: the maximum advance distance over the epoch's rollouts (solid)
and the evaluation rollout's distance (thin); --baseline draws the pure
Bezier gait's distance as a dashed line (measure it with
`python -m rat_suite.scripts.evaluate --policy=pure_bezier`). Needs
matplotlib (`pip install -e '.[plot]'`).
"""

import csv
import os

from absl import app
from absl import flags

_WORKDIRS = flags.DEFINE_list('workdirs', None, 'Training work directories.',
                              required=True)
_BASELINE = flags.DEFINE_float('baseline', None,
                               'Pure Bezier distance (m) to draw dashed.')
_OUTPUT = flags.DEFINE_string('output', 'training_curves.png', 'PNG to write.')


def read_progress(workdir: str) -> dict[str, list[float]]:
  """The columns of `workdir/progress.csv` as float lists."""
  path = os.path.join(workdir, 'progress.csv')
  if not os.path.exists(path):
    raise FileNotFoundError(f'No progress.csv in {workdir!r}: is it a '
                            'training work directory?')
  with open(path, newline='') as f:
    rows = list(csv.DictReader(f))
  if not rows:
    raise ValueError(f'{path} has no epochs yet.')
  return {key: [float(row[key] == 'True') if row[key] in ('True', 'False')
                else float(row[key]) for row in rows] for key in rows[0]}


def main(argv):
  del argv
  try:
    import matplotlib  # pylint: disable=g-import-not-at-top
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt  # pylint: disable=g-import-not-at-top
  except ImportError as error:
    raise SystemExit("plot_training needs matplotlib: pip install -e '.[plot]'"
                     ) from error
  figure, axes = plt.subplots(figsize=(8, 4.5))
  for workdir in _WORKDIRS.value:
    progress = read_progress(workdir)
    epochs = [e + 1 for e in progress['epoch']]
    label = os.path.basename(os.path.normpath(workdir))
    line, = axes.plot(epochs, progress['max_advance'], lw=1.8,
                      label=f'{label}: max advance per epoch')
    axes.plot(epochs, progress['eval_advance'], lw=0.8, alpha=0.7,
              color=line.get_color(), label=f'{label}: evaluation rollout')
  if _BASELINE.value is not None:
    axes.axhline(_BASELINE.value, ls='--', color='k', lw=1,
                 label=f'pure Bezier ({_BASELINE.value:.2f} m)')
  axes.set_xlabel('epoch')
  axes.set_ylabel('advance distance in 10 s (m)')
  axes.grid(alpha=0.3)
  axes.legend(fontsize=8)
  figure.tight_layout()
  figure.savefig(_OUTPUT.value, dpi=120)
  print(f'Wrote {_OUTPUT.value}')


if __name__ == '__main__':
  app.run(main)
