r"""Prints how fast rat_suite runs on this machine, in one go.

    python -m rat_suite.scripts.benchmark --task=flat

Figures (all on one core unless said otherwise):
1. raw `mujoco.mj_step` physics steps/s on the task's compiled model, driven
   by the template gait's servo targets (so the feet really make contact);
2. the composer environment's control steps/s (`env.step`, zero action) and
   the physics steps/s they imply;
3. the training rollout path (`RolloutEngine`: policy + trajectory generator
   + IK + physics) in steps/s;
4. each path's rate as a fraction of the raw physics rate, and the mean
   time of `env.reset()`;
5. the wall time of one ARS epoch (N directions x 2 + 1 evaluation episodes)
   with 1 worker and with every core, and the speed-up.
"""

import time

from absl import app
from absl import flags
import mujoco
import numpy as np

import rat_suite
from rat_suite import rollout
from rat_suite.ars import backends
from rat_suite.ars import config as config_lib
from rat_suite.ars import trainer

_TASK = flags.DEFINE_enum('task', 'flat', list(rat_suite.ALL), 'Task.')
_CONTROLLER = flags.DEFINE_string('controller', 'bezier', 'Action interface.')
_STEPS = flags.DEFINE_integer('steps', 5000, 'Steps per rate measurement.')
_REPEATS = flags.DEFINE_integer('repeats', 3,
                                'Rate measurements; the best is reported.')
_EPOCH = flags.DEFINE_bool('epoch', True, 'Also time ARS epochs.')
_DIRECTIONS = flags.DEFINE_integer('num_directions', 16,
                                   'ARS directions N of the timed epoch.')
_EPISODE_STEPS = flags.DEFINE_integer('episode_steps', 5000,
                                      'Steps per episode of the timed epoch.')
_WORKERS = flags.DEFINE_integer('num_workers', 0,
                                'Workers of the parallel epoch (0: all cores).')


def _best_rate(function, steps: int, repeats: int) -> float:
  """Steps per second of the fastest of `repeats` calls of function()."""
  best = float('inf')
  for _ in range(repeats):
    start = time.perf_counter()
    function()
    best = min(best, time.perf_counter() - start)
  return steps / best


def raw_physics_rate(env, steps: int, repeats: int) -> float:
  """mj_step alone, replaying the template gait's servo targets."""
  controller = env.task.controller
  dt = env.control_timestep()
  zero = np.zeros(controller.action_size)
  targets = np.array([controller.joint_targets(zero, t * dt)
                      for t in range(steps)])
  ids = env.task.index.actuator_ids
  n_substeps = int(round(dt / env.physics.model.opt.timestep))

  def run():
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    for t in range(steps):
      data.ctrl[ids] = targets[t]
      mujoco.mj_step(model, data, n_substeps)
  # Reset time (50 settling steps) is included but small against `steps`.
  return _best_rate(run, steps * n_substeps, repeats)


def composer_rate(env, steps: int, repeats: int) -> float:
  zero = np.zeros(env.action_spec().shape)

  def run():
    env.reset()
    for _ in range(steps):
      env.step(zero)
  return _best_rate(run, steps, repeats)


def engine_rate(engine: rollout.RolloutEngine, steps: int,
                repeats: int) -> float:
  theta = np.zeros((engine.state_size, engine.action_size))
  from rat_suite.ars import normalizer  # pylint: disable=g-import-not-at-top
  stats = normalizer.empty_stats(engine.state_size)
  return _best_rate(lambda: engine.run(theta, stats, seed=0, max_steps=steps),
                    steps, repeats)


def reset_time(env, repeats: int = 20) -> float:
  """Mean seconds of `env.reset()` (terrain, placement, settling steps)."""
  env.reset()
  start = time.perf_counter()
  for _ in range(repeats):
    env.reset()
  return (time.perf_counter() - start) / repeats


def epoch_time(config, backend) -> float:
  state = trainer.initial_state(config, *_sizes(config))
  start = time.perf_counter()
  trainer.run_epoch(state, config, backend)
  return time.perf_counter() - start


def _sizes(config):
  env = config_lib.env_config(config).make()
  engine = rollout.RolloutEngine(env)
  return engine.state_size, engine.action_size


def main(argv):
  del argv
  steps, repeats = _STEPS.value, _REPEATS.value
  env = rat_suite.load(_TASK.value, controller=_CONTROLLER.value,
                       episode_steps=steps)
  env.reset()
  n_substeps = int(round(env.control_timestep() /
                         env.physics.model.opt.timestep))
  reset_s = reset_time(env)
  raw = raw_physics_rate(env, steps, repeats)
  composer = composer_rate(env, steps, repeats)
  engine = engine_rate(rollout.RolloutEngine(
      rat_suite.load(_TASK.value, controller=_CONTROLLER.value,
                     episode_steps=steps)), steps, repeats)
  model = env.physics.model
  print(f'task {_TASK.value!r}, controller {_CONTROLLER.value!r}: '
        f'{model.nbody} bodies, {model.ngeom} geoms, {model.nv} dofs, '
        f'{n_substeps} physics step(s) per control step')
  print(f'env.reset():                  {reset_s * 1e3:10.2f} ms (mean of 20; '
        f'includes {env.task.settle_steps} settling steps)')
  print(f'raw mujoco.mj_step:           {raw:10.0f} physics steps/s')
  print(f'composer env.step:            {composer:10.0f} control steps/s = '
        f'{composer * n_substeps:8.0f} physics steps/s '
        f'({composer * n_substeps / raw:.2f} of raw)')
  print(f'training rollout (engine):    {engine:10.0f} control steps/s = '
        f'{engine * n_substeps:8.0f} physics steps/s '
        f'({engine * n_substeps / raw:.2f} of raw, '
        f'{engine / composer:.1f}x composer)')
  if not _EPOCH.value:
    return
  config = config_lib.default_config(_CONTROLLER.value)
  config.task = _TASK.value
  config.env.episode_steps = _EPISODE_STEPS.value
  config.ars.num_directions = _DIRECTIONS.value
  config.ars.top_directions = min(config.ars.top_directions,
                                  _DIRECTIONS.value)
  env_config = config_lib.env_config(config)
  episodes = 2 * _DIRECTIONS.value + 1
  with backends.SerialBackend(env_config) as serial:
    one = epoch_time(config, serial)
  with backends.ProcessPoolBackend(env_config, _WORKERS.value) as pool:
    epoch_time(config, pool)  # Warm-up: workers build their environments.
    many = epoch_time(config, pool)
    workers = pool.num_workers
  print(f'ARS epoch ({episodes} episodes x {_EPISODE_STEPS.value} steps): '
        f'{one:6.2f} s with 1 worker, {many:6.2f} s with {workers} workers '
        f'({one / many:.2f}x); the paper\'s code: about 46 s in one process')


if __name__ == '__main__':
  app.run(main)
