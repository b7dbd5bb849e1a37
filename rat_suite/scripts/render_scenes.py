r"""Renders a picture of every rat_suite scene, headless.

    MUJOCO_GL=egl python -m rat_suite.scripts.render_scenes
    MUJOCO_GL=egl python -m rat_suite.scripts.render_scenes --scenes=logs \
        --output_dir=/tmp/scenes --walk_steps=2500

For each scene it writes `<scene>.png` (an oblique view from behind and to
the rat's right, showing the obstacles ahead of it) and `<scene>_side.png`
(a low view from the side, showing the obstacles' profile and the rat's
height over them). The rat stands at its start after `env.reset()`, or has
walked `--walk_steps` control steps of the template (zero-action) gait.

Without a display `rat_suite` chooses EGL when MUJOCO_GL is unset; with one,
`MUJOCO_GL=egl` in the shell renders headless all the same (dm_control picks
its OpenGL backend when first imported, before this module runs).
"""

from collections.abc import Sequence
import dataclasses
import os
import pathlib
import struct
import zlib

from absl import app
from absl import flags
from dm_control.mujoco import engine
import numpy as np

import rat_suite

_SCENES = ('flat', 'planks', 'hills', 'logs', 'random')


def _define_flags() -> None:
  """Defines the command-line flags; only when run as a program, so that
  tests can import this module beside other scripts that define flags of
  the same names."""
  flags.DEFINE_string('output_dir', 'images', 'Folder the PNGs are written to.')
  flags.DEFINE_list('scenes', list(_SCENES), 'Scenes to render.')
  flags.DEFINE_integer('width', 1280, 'Image width in pixels.')
  flags.DEFINE_integer('height', 720, 'Image height in pixels.')
  flags.DEFINE_integer('seed', 0, 'Environment seed (the random terrain).')
  flags.DEFINE_integer(
    'walk_steps', 0, 'Control steps of the template gait before the picture.'
  )


@dataclasses.dataclass(frozen=True)
class View:
  """A free camera: where it looks, from how far, from which direction."""

  lookat: tuple[float, float, float]
  distance: float
  azimuth: float  # Degrees; 90 looks along +y (from the rat's right side).
  elevation: float  # Degrees; negative looks down.


# Oblique views frame the obstacles with the rat at the near end; side views
# look across the path, low, to show heights.
VIEWS = {
  'flat': (
    View((0.25, 0.0, 0.02), 0.75, 60, -25),
    View((0.1, 0.0, 0.03), 0.55, 90, -5),
  ),
  'planks': (
    View((0.45, 0.0, 0.0), 1.1, 55, -28),
    View((0.45, 0.0, 0.03), 0.95, 90, -4),
  ),
  'hills': (
    View((0.95, 0.0, 0.0), 1.9, 55, -22),
    View((0.95, 0.0, 0.04), 1.7, 90, -3),
  ),
  'logs': (
    View((0.55, 0.0, 0.0), 1.2, 55, -28),
    View((0.6, 0.0, 0.03), 1.05, 90, -4),
  ),
  'random': (
    View((0.75, 0.0, 0.0), 1.5, 50, -32),
    View((0.35, 0.0, 0.01), 0.85, 50, -8),
  ),
}


def write_png(path: os.PathLike, image: np.ndarray) -> None:
  """Writes an (height, width, 3) uint8 RGB image as a PNG file.

  A few lines of zlib, so that rendering needs no imaging library (dm_control
  does not install one).
  """
  image = np.ascontiguousarray(image, dtype=np.uint8)
  if image.ndim != 3 or image.shape[2] != 3:
    raise ValueError(
      f'Expected an (height, width, 3) image, got {image.shape}.'
    )
  height, width, _ = image.shape
  # Each row starts with filter type 0 (none).
  rows = np.concatenate(
    [np.zeros((height, 1), np.uint8), image.reshape(height, width * 3)], axis=1
  )

  def chunk(kind: bytes, payload: bytes) -> bytes:
    return (
      struct.pack('>I', len(payload))
      + kind
      + payload
      + struct.pack('>I', zlib.crc32(kind + payload) & 0xFFFFFFFF)
    )

  header = struct.pack('>IIBBBBB', width, height, 8, 2, 0, 0, 0)
  with open(path, 'wb') as f:
    f.write(
      b'\x89PNG\r\n\x1a\n'
      + chunk(b'IHDR', header)
      + chunk(b'IDAT', zlib.compress(rows.tobytes(), 6))
      + chunk(b'IEND', b'')
    )


def _camera(physics, view: View, width: int, height: int):
  camera = engine.MovableCamera(physics, height=height, width=width)
  camera.set_pose(
    lookat=np.asarray(view.lookat),
    distance=view.distance,
    azimuth=view.azimuth,
    elevation=view.elevation,
  )
  return camera


def render_scene(
  name: str, width: int, height: int, seed: int, walk_steps: int
) -> dict[str, np.ndarray]:
  """The two pictures of scene `name`, as {suffix: (height, width, 3) uint8}."""
  env = rat_suite.load(name, seed=seed, terminate_on_fall=False)
  env.reset()
  action = np.zeros(env.action_spec().shape)
  for _ in range(walk_steps):
    env.step(action)
  physics = env.physics
  # The rat is small: make the offscreen buffer big enough for the picture.
  global_visual = physics.model.vis.global_
  global_visual.offwidth = max(global_visual.offwidth, width)
  global_visual.offheight = max(global_visual.offheight, height)
  images = {}
  for suffix, view in zip(('', '_side'), VIEWS[name]):
    images[suffix] = _camera(physics, view, width, height).render().copy()
  env.close()
  return images


def render_all(
  names: Sequence[str],
  output_dir: str,
  width: int,
  height: int,
  seed: int,
  walk_steps: int,
) -> list[pathlib.Path]:
  """Renders every scene in `names` into `output_dir`; returns the paths."""
  unknown = [n for n in names if n not in VIEWS]
  if unknown:
    raise ValueError(f'No view for {unknown}; scenes: {", ".join(VIEWS)}.')
  folder = pathlib.Path(output_dir)
  folder.mkdir(parents=True, exist_ok=True)
  paths = []
  for name in names:
    for suffix, image in render_scene(
      name, width, height, seed, walk_steps
    ).items():
      path = folder / f'{name}{suffix}.png'
      write_png(path, image)
      paths.append(path)
  return paths


def main(argv):
  del argv
  values = flags.FLAGS
  for path in render_all(
    values.scenes,
    values.output_dir,
    values.width,
    values.height,
    values.seed,
    values.walk_steps,
  ):
    print(path)


if __name__ == '__main__':
  _define_flags()
  app.run(main)
