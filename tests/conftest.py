"""Shared test settings: headless rendering, no display needed."""

import os

os.environ.setdefault('MUJOCO_GL', 'egl')
