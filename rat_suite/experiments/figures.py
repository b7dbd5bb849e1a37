"""The experiments' figures, from plain data, headless (matplotlib's Agg).

Every function takes what `paper` measured and a PNG path, so that each is
drawn again from the results without running anything.
"""

from collections.abc import Mapping
from collections.abc import Sequence
import io
import os
from typing import Any

import numpy as np

from rat_suite.common import run_files


def _pyplot():
  try:
    import matplotlib  # pylint: disable=g-import-not-at-top
  except ImportError as error:
    raise SystemExit(
      "The figures need matplotlib: pip install -e '.[plot]'"
    ) from error
  matplotlib.use('Agg')
  from matplotlib import pyplot  # pylint: disable=g-import-not-at-top

  return pyplot


PNG_COLOURS = 128
"""A PNG figure's palette: a third of the bytes of full colour, the lines
and shaded spreads alike to the eye (results/ stays under 25 MB)."""


def _write_figure(figure, file, file_format: str) -> None:
  if file_format != 'png':
    figure.savefig(file, dpi=110, format=file_format)
    return
  from PIL import Image  # pylint: disable=g-import-not-at-top

  buffer = io.BytesIO()
  figure.savefig(buffer, dpi=110, format='png')
  buffer.seek(0)
  with Image.open(buffer) as image:
    palette = image.convert('RGB').quantize(colors=PNG_COLOURS)
  palette.save(file, format='png', optimize=True)


def _save(figure, path: str, tight: bool = True) -> None:
  """The figure as the file at `path` (its format by the extension; a PNG
  with a palette of `PNG_COLOURS`), atomically: a stop or a full disk
  leaves the last figure whole. `tight`: lay it out first (False where
  the caller has, leaving room for a legend)."""
  if tight:
    figure.tight_layout()
  file_format = os.path.splitext(path)[1].lstrip('.') or 'png'
  try:
    run_files.write_atomically(
      path, lambda f: _write_figure(figure, f, file_format), binary=True
    )
  finally:
    _pyplot().close(figure)


def training_curves(
  curves: Sequence[Mapping[str, Any]],
  baselines: Mapping[str, float | None],
  path: str,
  labels: Mapping[str, str],
  colors: Mapping[str, str],
  x_key: str = 'epochs',
  log_x: bool = False,
  x_label: str | None = None,
) -> None:
  """Fig. 5: per scene, each method's mean over seeds of the maximum advance
  per epoch, shaded +-1 std; the pure Bezier gait's test advance dashed.

  Args:
    curves: Dicts of method, task, `x_key`, mean, std.
    baselines: Scene -> the pure Bezier gait's mean test advance.
    path: The PNG to write.
    labels: Method -> name in the legend.
    colors: Method -> colour.
    x_key: 'epochs', or 'steps' (environment steps, the axis that ARS and
      PPO share).
    log_x: A logarithmic x axis, for curves whose spans differ tenfold or
      more (the paper's PPO budget against its ARS runs').
    x_label: The x axis' name where it is not the `x_key`'s ('epoch', or
      'environment steps').
  """
  plt = _pyplot()
  tasks = list(dict.fromkeys(c['task'] for c in curves))
  columns = min(2, len(tasks))
  rows = int(np.ceil(len(tasks) / columns))
  figure, axes = plt.subplots(
    rows, columns, squeeze=False, figsize=(5.2 * columns, 3.6 * rows)
  )
  for ax, task in zip(axes.flat, tasks):
    for c in (c for c in curves if c['task'] == task):
      epochs = np.asarray(c[x_key])
      mean, std = np.asarray(c['mean']), np.asarray(c['std'])
      color = colors.get(c['method'])
      ax.plot(
        epochs,
        mean,
        color=color,
        lw=1.6,
        label=labels.get(c['method'], c['method']),
      )
      ax.fill_between(
        epochs, mean - std, mean + std, color=color, alpha=0.2, lw=0
      )
    if baselines.get(task) is not None:
      ax.axhline(
        baselines[task],
        color='k',
        ls='--',
        lw=1.2,
        label=labels.get('pure_bezier', 'pure Bezier'),
      )
    ax.set_title(task)
    if x_key == 'epochs':
      ax.xaxis.get_major_locator().set_params(integer=True)
      ax.set_xlabel(x_label or 'epoch')
      ax.set_ylabel(
        'max advance per epoch (m)'
        if x_label is None
        else 'max advance of the training episodes (m)'
      )
    else:
      ax.set_xlabel('environment steps' + (' (log scale)' if log_x else ''))
      ax.set_ylabel('max advance of the training episodes (m)')
    if log_x:
      ax.set_xscale('log')
    ax.grid(alpha=0.3)
  for ax in list(axes.flat)[len(tasks) :]:
    ax.axis('off')
  # One legend of every method drawn, below the panels: inside one it hid
  # the curves it named (PPO's under flat's legend).
  handles: dict[str, Any] = {}
  for ax in axes.flat[: len(tasks)]:
    for handle, label in zip(*ax.get_legend_handles_labels()):
      handles.setdefault(label, handle)
  columns_of_legend = min(4, len(handles)) or 1
  legend_rows = int(np.ceil(len(handles) / columns_of_legend))
  figure.legend(
    list(handles.values()),
    list(handles),
    loc='lower center',
    ncol=columns_of_legend,
    fontsize=8,
    frameon=False,
  )
  # The panels leave the legend its height (0.22 inch a row) at the foot.
  figure.tight_layout(
    rect=(0, (0.1 + 0.22 * legend_rows) / figure.get_figheight(), 1, 1)
  )
  _save(figure, path, tight=False)


def _label_text(label) -> str:
  return (
    label
    if isinstance(label, str)
    else ('-' if label is None else f'{label:.2f}')
  )


def transfer_grid(
  rows: Sequence[Mapping[str, Any]], scenes: Sequence[str], path: str
) -> None:
  """Table IV as a grid: trained on (rows) x tested on (columns), coloured
  by the mean final advance, with the cell's label written in it."""
  plt = _pyplot()
  grid = np.full((len(scenes), len(scenes)), np.nan)
  text = {}
  for row in rows:
    i, j = scenes.index(row['trained_on']), scenes.index(row['tested_on'])
    grid[i, j] = np.nan if row['mean'] is None else row['mean']
    paper = row.get('paper')
    text[i, j] = (
      f'{_label_text(row["label"])}\n({_label_text(paper)})'
      if paper is not None
      else _label_text(row['label'])
    )
  figure, ax = plt.subplots(figsize=(6, 4.6))
  image = ax.imshow(grid, cmap='viridis')
  for (i, j), t in text.items():
    ax.text(j, i, t, ha='center', va='center', fontsize=8, color='w')
  ax.set_xticks(range(len(scenes)), scenes)
  ax.set_yticks(range(len(scenes)), scenes)
  ax.set_xlabel('tested on')
  ax.set_ylabel('trained on')
  ax.set_title("Final advance (m); the paper's in brackets")
  figure.colorbar(image, ax=ax, label='mean final advance (m)')
  _save(figure, path)


def _bars(ax, groups, series, values, errors, labels, colors, ylabel):
  width = 0.8 / max(1, len(series))
  x = np.arange(len(groups))
  for k, name in enumerate(series):
    v = np.array([np.nan if a is None else a for a in values[name]], float)
    e = np.array([0 if a is None else a for a in errors[name]], float)
    ax.bar(
      x + (k - (len(series) - 1) / 2) * width,
      v,
      width,
      yerr=e,
      label=labels.get(name, name),
      color=colors.get(name),
      alpha=0.85,
      capsize=2,
    )
  ax.set_xticks(x, groups)
  ax.set_ylabel(ylabel)
  ax.grid(alpha=0.3, axis='y')


def obstacle_bars(
  rows: Sequence[Mapping[str, Any]],
  scenes: Sequence[str],
  methods: Sequence[str],
  path: str,
  labels: Mapping[str, str],
  colors: Mapping[str, str],
) -> None:
  """Table V: maximum advance and obstacle clearance per scene and method,
  bars of the mean over seeds with +-1 std."""
  plt = _pyplot()
  figure, axes = plt.subplots(1, 2, figsize=(11, 3.8))
  clearance_scenes = [
    s
    for s in scenes
    if any(
      r['tested_on'] == s and r['max_obstacle_clearance'] is not None
      for r in rows
    )
  ]
  for ax, key, scale, ylabel, groups in (
    (axes[0], 'max_advance', 1.0, 'maximum advance (m)', scenes),
    (
      axes[1],
      'max_obstacle_clearance',
      100.0,
      'maximum obstacle clearance (cm)',
      clearance_scenes,
    ),
  ):
    values: dict[str, list[float | None]] = {m: [] for m in methods}
    errors: dict[str, list[float | None]] = {m: [] for m in methods}
    for scene in groups:
      for m in methods:
        row = next(
          r for r in rows if r['tested_on'] == scene and r['method'] == m
        )
        cell = row[key]
        mean = (
          None
          if cell is None or cell['mean'] is None
          else (cell['mean'] * scale)
        )
        std = (
          None
          if cell is None or cell['std_over_seeds'] is None
          else (cell['std_over_seeds'] * scale)
        )
        values[m].append(mean)
        errors[m].append(std)
    _bars(ax, groups, methods, values, errors, labels, colors, ylabel)
  axes[0].legend(fontsize=8)
  axes[0].set_title('trained on random, tested on each scene')
  axes[1].set_title('swinging foot above the obstacle under it')
  _save(figure, path)


def stability_bars(
  rows: Sequence[Mapping[str, Any]],
  measures: Sequence[str],
  path: str,
  labels: Mapping[str, str],
  colors: Mapping[str, str],
) -> None:
  """Table VI: each measure on flat, grouped by training scene and method."""
  plt = _pyplot()
  trained = list(dict.fromkeys(r['trained_on'] for r in rows))
  methods = list(dict.fromkeys(r['method'] for r in rows))
  figure, axes = plt.subplots(
    1, len(measures), figsize=(3.4 * len(measures), 3.4)
  )
  for ax, measure in zip(np.atleast_1d(axes), measures):
    values: dict[str, list[float | None]] = {m: [] for m in methods}
    errors: dict[str, list[float | None]] = {m: [] for m in methods}
    for t in trained:
      for m in methods:
        cell = next(
          r for r in rows if r['trained_on'] == t and r['method'] == m
        )[measure]
        values[m].append(cell['mean'])
        errors[m].append(cell['std_over_seeds'])
    _bars(
      ax,
      [f'trained {t}' for t in trained],
      methods,
      values,
      errors,
      labels,
      colors,
      'm' if measure == 'max_lateral_offset' else 'm/s^2',
    )
    ax.set_title(measure.replace('_', ' '), fontsize=9)
  np.atleast_1d(axes)[0].legend(fontsize=8)
  _save(figure, path)


def montage(
  strips: Sequence[tuple[str, Sequence[tuple[int, np.ndarray]], float]],
  path: str,
) -> None:
  """Fig. 6: one row of pictures per method, the time under each.

  Args:
    strips: (label, [(step, image)], seconds per step) per row.
    path: The PNG to write.
  """
  from PIL import Image  # pylint: disable=g-import-not-at-top
  from PIL import ImageDraw  # pylint: disable=g-import-not-at-top

  margin, caption = 130, 18
  height, width = strips[0][1][0][1].shape[:2]
  columns = max(len(frames) for _, frames, _ in strips)
  sheet = Image.new(
    'RGB', (margin + columns * width, len(strips) * (height + caption)), 'white'
  )
  draw = ImageDraw.Draw(sheet)
  for r, (label, frames, dt) in enumerate(strips):
    top = r * (height + caption)
    draw.text((6, top + height // 2), label, fill='black')
    for c, (step, image) in enumerate(frames):
      left = margin + c * width
      sheet.paste(Image.fromarray(np.asarray(image, np.uint8)), (left, top))
      draw.text(
        (left + 4, top + height + 3), f't = {step * dt:.1f} s', fill='black'
      )
  # A palette keeps the rendered pictures a few hundred KB (results/ < 10 MB).
  sheet.quantize(colors=255).save(path, optimize=True)


def foot_paths(
  paths: Sequence[tuple[str, str, np.ndarray, np.ndarray]],
  profile: tuple[np.ndarray, np.ndarray],
  path: str,
) -> None:
  """Fig. 7: each method's front-left foot path (x, height) over the terrain.

  Args:
    paths: (label, colour, x, z) per method, z the foot's lowest point.
    profile: (x, height) of the terrain along the foot's line.
    path: The PNG to write.
  """
  side_paths(
    [(None, [one]) for one in paths],
    profile,
    path,
    'front-left foot, planks (test episode 0)',
  )


def side_paths(
  panels: Sequence[
    tuple[str | None, Sequence[tuple[str, str, np.ndarray, np.ndarray]]]
  ],
  profile: tuple[np.ndarray, np.ndarray],
  path: str,
  title: str,
) -> None:
  """Paths seen from the side (x, height) over the terrain, a panel each.

  Args:
    panels: (heading or None, [(label, colour, x, z)]) per panel.
    profile: (x, height) of the terrain along the paths' line.
    path: The PNG to write.
    title: Above the first panel.
  """
  plt = _pyplot()
  figure, axes = plt.subplots(
    len(panels), 1, figsize=(10, 2.2 * len(panels)), sharex=True, squeeze=False
  )
  xs, heights = profile
  for ax, (heading, lines) in zip(axes[:, 0], panels):
    ax.fill_between(xs, 0.0, heights * 100, color='0.75', lw=0, label='terrain')
    for label, color, x, z in lines:
      ax.plot(x, z * 100, color=color, lw=0.8, label=label)
    if heading is not None:
      ax.text(0.01, 0.92, heading, transform=ax.transAxes, fontsize=8, va='top')
    ax.set_ylabel('height (cm)')
    ax.legend(fontsize=8, loc='upper right')
    ax.grid(alpha=0.3)
  axes[-1, 0].set_xlabel('x along the path (m)')
  axes[0, 0].set_title(title)
  _save(figure, path)


def ablation_bars(rows: Sequence[Mapping[str, Any]], path: str) -> None:
  """The ablation: each factor's rows as bars of the mean test advance on
  'random' (+-1 std over seeds), the baselines first in every group."""
  plt = _pyplot()
  factors = list(dict.fromkeys(r['factor'] for r in rows))
  figure, axes = plt.subplots(
    len(factors), 1, squeeze=False, figsize=(7.5, 1.1 + 0.9 * len(rows) / 2)
  )
  for ax, factor in zip(axes[:, 0], factors):
    group = [r for r in rows if r['factor'] == factor]
    cells = [r['advance_random'] for r in group]
    means = [c['mean'] if c['mean'] is not None else 0.0 for c in cells]
    stds = [c['std_over_seeds'] or 0.0 for c in cells]
    colors = [
      'tab:red'
      if r['method'] == 'ours'
      else 'tab:blue'
      if r['method'] == 'rahme'
      else 'tab:gray'
      for r in group
    ]
    y = np.arange(len(group))
    ax.barh(y, means, xerr=stds, color=colors, alpha=0.8)
    ax.set_yticks(y)
    ax.set_yticklabels([r['method'] for r in group], fontsize=7)
    ax.invert_yaxis()
    ax.set_title(factor, fontsize=9)
    ax.grid(alpha=0.3, axis='x')
  axes[-1, 0].set_xlabel("advance on the 'random' test terrains (m)")
  _save(figure, path)


def curriculum_levels(
  runs: Sequence[Mapping[str, Any]],
  path: str,
  scene_heights: Mapping[str, float],
) -> None:
  """Each curriculum run's obstacle height (cm) against epoch, one line per
  seed (its mean over the last 20 epochs; each epoch's level faint behind
  it: a level that moves every epoch is a solid band), a panel per training
  task; the scene's own height dotted.

  Args:
    runs: Dicts of label (the method's), task, seed, epochs, heights
      (metres).
    path: The PNG to write.
    scene_heights: Task -> the height of its obstacles as designed.
  """
  pyplot = _pyplot()
  panels = sorted({(r['label'], r['task']) for r in runs})
  figure, axes = pyplot.subplots(
    1, len(panels), figsize=(5 * len(panels), 3.2), squeeze=False
  )
  for ax, (label, task) in zip(axes[0], panels):
    chosen = (r for r in runs if (r['label'], r['task']) == (label, task))
    for k, run in enumerate(chosen):
      heights = 100 * np.asarray(run['heights'], dtype=np.float64)
      color = f'C{k}'
      ax.step(
        run['epochs'],
        heights,
        where='post',
        color=color,
        alpha=0.2,
        linewidth=0.6,
      )
      window = min(20, len(heights))
      # Sums in order (not np.convolve's BLAS dot).
      total = np.concatenate([[0.0], np.cumsum(heights)])
      running = (total[window:] - total[:-window]) / window
      ax.plot(
        run['epochs'][window - 1 :],
        running,
        color=color,
        linewidth=1.5,
        label=f'seed {run["seed"]} (mean of 20 epochs)',
      )
    if task in scene_heights:
      ax.axhline(
        100 * scene_heights[task],
        color='k',
        linestyle=':',
        linewidth=1,
        label='the scene as designed',
      )
    ax.set_title(f'{label} on {task}', fontsize=9)
    ax.set_xlabel('epoch')
    ax.set_ylabel('tallest obstacles (cm)')
    ax.legend(fontsize=7)
  _save(figure, path)
