"""Tags that group rat_suite tasks."""

PAPER_SCENE = 'paper_scene'
"""The paper's four test scenes (Fig. 4): flat, planks, hills, logs."""

RANDOMISED = 'randomised'
"""Terrain drawn anew for every episode (the paper's environment randomisation)."""

OBSTACLES = 'obstacles'
"""Scenes with something to climb over."""
