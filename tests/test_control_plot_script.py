"""The foot-trajectory plot script: its data, and one run if matplotlib is."""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

from rat_suite.scripts import plot_foot_trajectories


def test_leg_segments_join_for_the_template():
  stance, swing = plot_foot_trajectories.leg_segments(
    np.zeros(12), 'authors', 0.03, 'none', leg=0, samples=400
  )
  assert stance.shape == swing.shape == (201, 2)
  np.testing.assert_allclose(stance[-1], swing[0], atol=1e-12)  # Lift-off.
  np.testing.assert_allclose(swing[-1], stance[0], atol=1e-12)  # Touch-down.


def test_script_writes_a_png(tmp_path: pathlib.Path):
  pytest.importorskip('matplotlib')
  output = tmp_path / 'feet.png'
  subprocess.run(
    [
      sys.executable,
      '-m',
      'rat_suite.scripts.plot_foot_trajectories',
      f'--output={output}',
      '--samples=40',
    ],
    check=True,
    capture_output=True,
    timeout=120,
    cwd=pathlib.Path(__file__).resolve().parent.parent,
  )
  assert output.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
