"""Test episodes of a policy, and traces of its feet over the terrain.

Two loops, over the same episodes (`seeding.test_seed`):

- `measure_test_episodes`: the batched environment through
  `rat_suite.evaluation.evaluate`: distances, falls, deviation, lateral
  offset and accelerometer std (Tables IV-VI, Fig. 5's baseline);
- `trace_episode`: the composer environment, one step at a time, recording
  what the batched environment does not: each foot's position, whether it
  touches anything, and the terrain height under it (`arena.ground_height`),
  for Table V's clearance and Fig. 7's foot path; and pictures (Fig. 6).

Both reset the environment with the episode's seed after a first reset
(as `BatchedLocomotion` does), so episode i is the same episode in both;
tests/test_reproduce.py checks that their distances agree.

Results are cached as JSON beside the run, keyed by everything that decides
them, so a rerun recomputes nothing that is still valid: the policy (its
run's summary, with the twin fingerprint), the episodes, and
`MEASURE_REVISION`, the revision of the code that measures. An entry of
another revision is stale: it is measured again, never reused.
"""

from collections.abc import Sequence
import dataclasses
import json
import os
from typing import Any

from dm_control.mujoco import engine
import numpy as np

import rat_suite
from rat_suite import evaluation
from rat_suite import metrics
from rat_suite.common import run_files
from rat_suite.common import seeding
from rat_suite.experiments import protocol as protocol_lib

MEASURE_REVISION = 2
"""Raised by hand when code changes what a measure gives for the same
policy and episodes (the golden evaluation of tests/test_golden_run.py fails
until it is). 1: the entries before it was recorded (numpy's BLAS and SIMD
arithmetic, a trace's "fell" from the last step); 2: fixed-order arithmetic
(`common.fixed_order`) and one "fell" (the episode had a fall)."""

FRONT_LEFT = 0
"""Index of the front-left foot in the walker's [FL, FR, RL, RR] order."""


def protocol_policy(
  policy: evaluation.Policy, protocol: protocol_lib.Protocol
) -> evaluation.Policy:
  """`policy` under the protocol's test conditions (start noise, steps).

  Trained runs carry them in their config already; a fixed policy gets them
  here, so that every method meets the same episodes.
  """
  kwargs = dict(policy.task_kwargs)
  kwargs.update(protocol.task_settings())
  return policy.with_task_kwargs(kwargs)


def _key(
  protocol: protocol_lib.Protocol, policy_id: str, task: str, episodes: int
) -> dict[str, Any]:
  return {
    'measure_revision': MEASURE_REVISION,
    'policy': policy_id,
    'task': task,
    'episodes': episodes,
    'evaluation_seed': protocol.evaluation_seed,
    'start_noise': protocol.start_noise,
    'episode_steps': protocol.episode_steps,
    'settle_steps': protocol.settle_steps,
  }


def _cached(path: str, key: dict[str, Any]):
  if not os.path.exists(path):
    return None
  with open(path) as f:
    saved = json.load(f)
  return saved['value'] if saved.get('key') == key else None


def _store(path: str, key: dict[str, Any], value) -> None:
  # Atomically: a full disk or a stop leaves the old entry and no temporary.
  os.makedirs(os.path.dirname(path), exist_ok=True)
  run_files.write_atomically(
    path,
    lambda f: json.dump(
      {'key': key, 'value': value}, f, indent=1, sort_keys=True
    ),
  )


def measure_test_episodes(
  policy: evaluation.Policy,
  policy_id: str,
  task: str,
  protocol: protocol_lib.Protocol,
  cache_dir: str,
) -> list[dict[str, Any]]:
  """The metrics (`EpisodeMetrics.as_dict`) of the protocol's test episodes.

  Args:
    policy: What to run; put under the protocol's conditions here.
    policy_id: Names this exact policy in the cache (e.g. its checkpoint's
      epoch), so that a retrained run is measured again.
    task: The scene to test on.
    protocol: Gives the test episodes.
    cache_dir: Folder of the cache file `<task>.json`.
  """
  key = _key(protocol, policy_id, task, protocol.test_episodes)
  path = os.path.join(cache_dir, f'{task}.json')
  value = _cached(path, key)
  if value is None:
    episodes = evaluation.evaluate(
      protocol_policy(policy, protocol),
      task,
      protocol.test_episodes,
      protocol.evaluation_seed,
    )
    value = [e.as_dict() for e in episodes]
    _store(path, key, value)
  return value


@dataclasses.dataclass(frozen=True)
class Camera:
  """A side view that follows the rat along x (Fig. 6's montage)."""

  width: int = 320
  height: int = 240
  distance: float = 0.7
  azimuth: float = 90.0  # Looks along +y: the rat walks left to right.
  elevation: float = -15.0
  lead: float = 0.05  # Metres ahead of the torso the view centres on.


@dataclasses.dataclass(frozen=True)
class EpisodeTrace:
  """What one episode did, after its start and after each step.

  Attributes:
    seed: The episode's seed.
    dt: Seconds per step.
    torso: (T + 1, 3) torso positions.
    feet: (T + 1, 4, 3) lowest point of each foot sphere, [FL, FR, RL, RR].
    ground: (T + 1, 4) terrain height directly under each foot.
    touching: (T + 1, 4) whether each foot's touch sensor reads above 0.
    fell: Whether the episode had a fall (`Locomotion.fell`, as the test
      episodes' `EpisodeMetrics.fell`).
    frames: (step, (height, width, 3) uint8 image) pairs, if asked for.
  """

  seed: int
  dt: float
  torso: np.ndarray
  feet: np.ndarray
  ground: np.ndarray
  touching: np.ndarray
  fell: bool
  frames: tuple[tuple[int, np.ndarray], ...] = ()

  @property
  def steps(self) -> int:
    return len(self.torso) - 1

  @property
  def advance_distance(self) -> float:
    return float(self.torso[-1, 0] - self.torso[0, 0])

  def clearances(self) -> np.ndarray:
    """(T + 1, 4) `metrics.obstacle_clearances` of the feet."""
    return metrics.obstacle_clearances(
      self.feet[..., 2], self.ground, self.touching
    )

  def summary(self) -> dict[str, Any]:
    per_foot = self.clearances()
    foot_max = [
      float(np.nanmax(c)) if np.any(np.isfinite(c)) else None
      for c in per_foot.T
    ]
    clearance = metrics.max_obstacle_clearance(
      self.feet[..., 2], self.ground, self.touching
    )
    return {
      'seed': self.seed,
      'steps': self.steps,
      'fell': self.fell,
      'advance_distance': self.advance_distance,
      'max_obstacle_clearance': (None if np.isnan(clearance) else clearance),
      'max_obstacle_clearance_per_foot': foot_max,
    }


def _camera(physics, camera: Camera) -> engine.MovableCamera:
  # The rat is small: the offscreen buffer must hold the whole picture.
  visual = physics.model.vis.global_
  visual.offwidth = max(visual.offwidth, camera.width)
  visual.offheight = max(visual.offheight, camera.height)
  return engine.MovableCamera(physics, height=camera.height, width=camera.width)


def trace_episode(
  policy: evaluation.Policy,
  task: str,
  seed: int,
  frame_steps: Sequence[int] = (),
  camera: Camera = Camera(),
) -> EpisodeTrace:
  """Runs one episode of `policy` in the composer environment, recording.

  Args:
    policy: What to run, with its task settings (see `protocol_policy`).
    task: A name of `rat_suite.ALL`.
    seed: The episode's seed (e.g. `seeding.test_seed(0, i)`).
    frame_steps: Steps after which to take a picture with `camera`; steps
      past the episode's end show its last state.
    camera: The view of the pictures.

  Returns:
    The episode's `EpisodeTrace`.
  """
  env = rat_suite.load(
    task,
    controller=policy.controller,
    controller_config=policy.controller_config or None,
    **policy.task_kwargs,
  )
  env.reset()  # Compiles, as BatchedLocomotion does before any seeded reset.
  env.random_state.seed(seed)
  time_step = env.reset()
  act = evaluation.dm_env_policy(policy, env.action_spec())
  physics = env.physics
  walker = env.task.walker
  arena = env.task.arena
  foot_ids = physics.bind(walker.ground_contact_geoms).element_id
  radii = physics.model.geom_size[foot_ids, 0].copy()
  touch = physics.bind(walker.foot_touch_sensors)
  root = physics.bind(walker.root_body)
  wanted = sorted(set(int(s) for s in frame_steps))
  viewer = _camera(physics, camera) if wanted else None
  torso, feet, ground, touching, frames = [], [], [], [], []

  def record():
    centres = physics.data.geom_xpos[foot_ids]
    lowest = centres.copy()
    lowest[:, 2] -= radii
    torso.append(root.xpos.copy())
    feet.append(lowest)
    ground.append([arena.ground_height(x, y) for x, y, _ in centres])
    touching.append(np.asarray(touch.sensordata).reshape(-1) > 0)

  def picture(step: int):
    assert viewer is not None  # Made whenever there are frame steps.
    x = float(root.xpos[0])
    viewer.set_pose(
      lookat=np.array([x + camera.lead, 0.0, 0.03]),
      distance=camera.distance,
      azimuth=camera.azimuth,
      elevation=camera.elevation,
    )
    frames.append((step, viewer.render().copy()))

  step = 0
  record()
  while wanted and wanted[0] <= step:
    picture(wanted.pop(0))
  while not time_step.last():
    time_step = env.step(act(time_step))
    step += 1
    record()
    while wanted and wanted[0] <= step:
      picture(wanted.pop(0))
  for late in wanted:
    picture(late)
  fell = env.task.fell
  dt = float(env.control_timestep())
  env.close()
  return EpisodeTrace(
    seed=int(seed),
    dt=dt,
    torso=np.array(torso),
    feet=np.array(feet),
    ground=np.array(ground),
    touching=np.array(touching),
    fell=fell,
    frames=tuple(frames),
  )


def trace_test_episodes(
  policy: evaluation.Policy,
  policy_id: str,
  task: str,
  protocol: protocol_lib.Protocol,
  cache_dir: str,
) -> list[dict[str, Any]]:
  """`EpisodeTrace.summary` of the first `protocol.trace_episodes` test
  episodes (the clearance of Table V), cached in `<cache_dir>/<task>.json`."""
  key = _key(protocol, policy_id, task, protocol.trace_episodes)
  path = os.path.join(cache_dir, f'{task}.json')
  value = _cached(path, key)
  if value is None:
    policy = protocol_policy(policy, protocol)
    value = [
      trace_episode(
        policy, task, seeding.test_seed(protocol.evaluation_seed, i)
      ).summary()
      for i in range(protocol.trace_episodes)
    ]
    _store(path, key, value)
  return value
