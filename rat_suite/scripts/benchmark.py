r"""Prints how fast rat_suite runs on this machine, in one go.

    python -m rat_suite.scripts.benchmark --task=flat

Figures (all on one core unless said otherwise):
1. raw `mujoco.mj_step` physics steps/s on the task's compiled model, driven
   by the template gait's servo targets (so the feet really make contact);
2. the composer environment's control steps/s (`env.step`, zero action) and
   the physics steps/s they imply;
3. the training path: ARS rollouts through the batched dm_env
   (`rat_suite.batched`: policy + trajectory generator + IK + physics for
   B rats in lockstep) in steps/s per core;
4. each path's rate as a fraction of the raw physics rate, and the mean
   time of `env.reset()`;
5. raw `mj_step` in as many processes at once as the epoch has workers, each
   with its own model, over the same --floor_seconds: the sum of their rates
   is what the machine's cores give the physics together (shared cores, a
   shared memory bus and turbo make it less than workers x one core);
6. the wall time of one ARS epoch (N directions x 2 + 1 evaluation episodes)
   with 1 worker (one batch of them all) and with every core (a batch of its
   share each), the best of --epoch_repeats interleaved, the speed-up, and
   the floor that raw physics sets: the epoch's physics steps over the
   measured sum of 5, and, beside it, over workers x the one-core rate of 1.

Rates are measured in interleaved rounds, the best of each kept, so that the
ratios compare figures taken side by side.
"""

import dataclasses
import multiprocessing
import queue
import threading
import time

from absl import app
from absl import flags
import mujoco
import numpy as np

import rat_suite
from rat_suite import training
from rat_suite.ars import backends
from rat_suite.ars import normalizer
from rat_suite.ars import rollouts
from rat_suite.ars import trainer

_TASK = flags.DEFINE_enum('task', 'flat', list(rat_suite.ALL), 'Task.')
_CONTROLLER = flags.DEFINE_string('controller', 'bezier', 'Action interface.')
_STEPS = flags.DEFINE_integer('steps', 5000, 'Steps per rate measurement.')
_REPEATS = flags.DEFINE_integer(
  'repeats', 3, 'Rate measurements; the best is reported.'
)
_EPOCH = flags.DEFINE_bool('epoch', True, 'Also time ARS epochs.')
_DIRECTIONS = flags.DEFINE_integer(
  'num_directions', 16, 'ARS directions N of the timed epoch.'
)
_EPISODE_STEPS = flags.DEFINE_integer(
  'episode_steps', 5000, 'Steps per episode of the timed epoch.'
)
_BREAKDOWN = flags.DEFINE_bool(
  'breakdown', False, "Also time each part of a batched step (rollouts' loop)."
)
_EPOCH_REPEATS = flags.DEFINE_integer(
  'epoch_repeats', 3, 'Timed epochs of each kind, interleaved; the best.'
)
_COMPARE = flags.DEFINE_string(
  'compare_task',
  'flat',
  'Also time raw mj_step on this task in the same run, interleaved with the '
  "task's, and print the ratio ('' to skip; skipped when it is the task).",
)
_WORKERS = flags.DEFINE_integer(
  'num_workers', 0, 'Workers of the parallel epoch (0: all cores).'
)
_FLOOR_SECONDS = flags.DEFINE_float(
  'floor_seconds',
  1.0,
  'Seconds of each round of raw mj_step in num_workers processes at once.',
)


def _best_rate(function, steps: int, repeats: int) -> float:
  """Steps per second of the fastest of `repeats` calls of function()."""
  best = float('inf')
  for _ in range(repeats):
    start = time.perf_counter()
    function()
    best = min(best, time.perf_counter() - start)
  return steps / best


def _template_episode(env, steps: int):
  """A function that resets `env` and replays `steps` control steps of the
  template gait's servo targets through mj_step alone (so the feet really
  make contact); and the physics steps it takes."""
  controller = env.task.controller
  dt = env.control_timestep()
  zero = np.zeros(controller.action_size)
  targets = np.array(
    [controller.joint_targets(zero, t * dt) for t in range(steps)]
  )
  ids = env.task.index.actuator_ids
  n_substeps = round(dt / env.physics.model.opt.timestep)

  def run():
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    for t in range(steps):
      data.ctrl[ids] = targets[t]
      mujoco.mj_step(model, data, n_substeps)

  return run, steps * n_substeps


def raw_physics_rate(env, steps: int, repeats: int) -> float:
  """mj_step alone, replaying the template gait's servo targets."""
  run, physics_steps = _template_episode(env, steps)
  # Reset time (50 settling steps) is included but small against `steps`.
  return _best_rate(run, physics_steps, repeats)


_WAIT_S = 120.0  # The longest a barrier or a process's end is waited for.


def _raw_worker(task, controller, steps, seconds, barrier, results) -> None:
  """One process of `ParallelRawPhysics`: its own model, then a round of
  template episodes each time the barrier opens, until told to stop."""
  env = rat_suite.load(task, controller=controller, episode_steps=steps)
  env.reset()
  run, physics_steps = _template_episode(env, steps)
  run()  # Warm-up, outside any round.
  results.put('ready')
  while True:
    barrier.wait()
    if seconds.value < 0:
      break
    # Whole episodes (reset included, as in `raw_physics_rate`) until the
    # round's time is up; the rate over the time they took.
    done, start = 0, time.perf_counter()
    while True:
      run()
      done += physics_steps
      elapsed = time.perf_counter() - start
      if elapsed >= seconds.value:
        break
    results.put(done / elapsed)
  env.close()


class ParallelRawPhysics:
  """Raw mj_step in `processes` processes at once, each with its own model.

  The measured floor of a parallel epoch: W workers on W shared cores do not
  get W times one core's rate, and this measures what they do get. Each
  `measure()` is one round: every process starts at one barrier and runs
  template episodes for `seconds`; the result is the sum of their rates.
  The processes are started ('spawn', as the training pool) and build their
  models before the first round, so no round includes start-up.
  """

  def __init__(
    self, task: str, controller: str, steps: int, processes: int, seconds: float
  ):
    context = multiprocessing.get_context('spawn')
    self._barrier = context.Barrier(processes + 1)
    self._results = context.Queue()
    self._seconds = context.Value('d', seconds)
    self._processes = [
      context.Process(
        target=_raw_worker,
        args=(
          task,
          controller,
          steps,
          self._seconds,
          self._barrier,
          self._results,
        ),
        daemon=True,
      )
      for _ in range(processes)
    ]
    for process in self._processes:
      process.start()
    for _ in self._processes:
      self._get()  # 'ready'

  def _get(self):
    """The next result; an error, not a hang, when a process has died."""
    while True:
      try:
        return self._results.get(timeout=1.0)
      except queue.Empty:
        codes = [p.exitcode for p in self._processes if not p.is_alive()]
        if codes:
          self.close()
          raise RuntimeError(
            f'A raw-physics process ended early (exit codes {codes}).'
          ) from None

  def measure(self) -> list[float]:
    """Each process's physics steps/s in one round, all run at once."""
    self._barrier.wait(timeout=_WAIT_S)
    return [self._get() for _ in self._processes]

  def close(self) -> None:
    self._seconds.value = -1.0
    try:
      self._barrier.wait(timeout=_WAIT_S)
    except threading.BrokenBarrierError:
      pass  # A process has died: the others are ended below.
    for process in self._processes:
      process.join(timeout=_WAIT_S)
      if process.is_alive():
        process.terminate()

  def __enter__(self) -> 'ParallelRawPhysics':
    return self

  def __exit__(self, *exc_info) -> None:
    self.close()


def floor_summary(
  epoch_s: float,
  physics_steps: int,
  workers: int,
  parallel_rate: float,
  one_core_rate: float,
) -> str:
  """The epoch's time against the floor raw physics sets: measured (the sum
  of `workers` processes' rates at once) and `workers` x the one-core rate."""
  measured = physics_steps / parallel_rate
  naive = physics_steps / (workers * one_core_rate)
  return (
    f'raw physics floor {measured:.2f} s measured ({workers} processes of '
    f'mj_step at once), {measured / epoch_s:.2f} of it reached; '
    f'{workers} x one core: {naive:.2f} s, {naive / epoch_s:.2f} of it'
  )


def composer_rate(env, steps: int, repeats: int) -> float:
  zero = np.zeros(env.action_spec().shape)

  def run():
    env.reset()
    for _ in range(steps):
      env.step(zero)

  return _best_rate(run, steps, repeats)


def batched_rate(config, batch_size: int, steps: int, repeats: int) -> float:
  """Rat-steps per second of ARS rollouts through the batched environment."""
  hooks = training.make_hooks(config, batch_size=batch_size)
  env = hooks.make_env()
  obs_size, action_size = rollouts.sizes(env, hooks)
  thetas = np.zeros((batch_size, obs_size, action_size))
  stats = normalizer.empty_stats(obs_size)
  seeds = list(range(batch_size))
  rate = _best_rate(
    lambda: rollouts.run_rollouts(
      env, hooks, thetas, stats, 1e-7, seeds, [True] * batch_size
    ),
    batch_size * steps,
    repeats,
  )
  env.close()
  return rate


def step_breakdown(config, batch_size: int, steps: int) -> list[tuple]:
  """(part, us per batch step, share) of a batched rollout's step, each
  call timed in the loop: where the time beyond the physics goes."""
  import collections  # pylint: disable=g-import-not-at-top

  from rat_suite.ars import policy as policy_lib  # pylint: disable=g-import-not-at-top

  config = config.copy_and_resolve_references()
  config.env.episode_steps = steps + 1
  hooks = training.make_hooks(config, batch_size=batch_size)
  env = hooks.make_env()
  seconds: collections.defaultdict[str, float] = collections.defaultdict(float)

  def timed(owner, name, part):
    function = getattr(owner, name)

    def wrapper(*args, **kwargs):
      start = time.perf_counter()
      out = function(*args, **kwargs)
      seconds[part] += time.perf_counter() - start
      return out

    setattr(owner, name, wrapper)
    return function

  # The step rule's two halves and the physics, wrapped for this
  # measurement only.
  rule = env.rule
  halves = [
    ('before_physics', 'step rule before physics (check, controller, ctrl)'),
    ('after_physics', 'step rule after physics (outcome, record)'),
  ]
  for name, part in halves:
    timed(rule, name, part)
  try:
    timed(env.physics_batch, 'step', 'MuJoCo batch step (physics)')
    timed(env, '_time_step', 'TimeStep and observation dict')
    obs_size, action_size = rollouts.sizes(env, hooks)
    thetas = np.zeros((batch_size, obs_size, action_size))
    mean, inv_std = normalizer.normalization_arrays(
      normalizer.empty_stats(obs_size), 1e-7
    )
    time_step = hooks.reset_with_seeds(
      env, np.arange(batch_size), list(range(batch_size))
    )
    seconds.clear()
    begin = time.perf_counter()
    for _ in range(steps):
      start = time.perf_counter()
      states = hooks.flatten(time_step.observation)
      seconds["the agent's flatten"] += time.perf_counter() - start
      start = time.perf_counter()
      actions = policy_lib.policy_actions(
        thetas, mean[None], inv_std[None], states
      )
      seconds["the agent's policy (Eq. 8)"] += time.perf_counter() - start
      start = time.perf_counter()
      time_step = env.step(actions)
      seconds['env.step'] += time.perf_counter() - start
    total = time.perf_counter() - begin
  finally:
    for name, _ in halves:
      del rule.__dict__[name]  # The instance's wrapper; the class's again.
  inside = sum(
    v for k, v in seconds.items() if k != 'env.step' and ('agent' not in k)
  )
  seconds["env.step's own Python"] = seconds.pop('env.step') - inside
  seconds['the loop'] = total - sum(seconds.values())
  rows = sorted(seconds.items(), key=lambda item: -item[1])
  env.close()
  return [(part, 1e6 * s / steps, s / total) for part, s in rows] + [
    ('total', 1e6 * total / steps, 1.0)
  ]


def reset_time(env, repeats: int = 20) -> float:
  """Mean seconds of `env.reset()` (terrain, placement, settling steps)."""
  env.reset()
  start = time.perf_counter()
  for _ in range(repeats):
    env.reset()
  return (time.perf_counter() - start) / repeats


def epoch_time(config, backend, hooks) -> float:
  env = hooks.make_env()
  sizes = rollouts.sizes(env, hooks)
  env.close()
  state = trainer.initial_state(config, *sizes)
  start = time.perf_counter()
  trainer.run_epoch(state, config, backend)
  return time.perf_counter() - start


@dataclasses.dataclass
class Rates:
  """The best of each rate over the interleaved rounds, steps/s."""

  raw: float
  parallel: float
  parallel_each: list[float]
  """Each process's rate in the round of the best parallel total."""
  composer: float
  batched: float
  compare: float | None


def measure_rates(env, other, config, batch: int, workers: int) -> Rates:
  """Every rate measured once per round, the rounds interleaved, and the
  best of each kept: a burst of the machine's noise then hits one round of
  every figure rather than every round of one."""
  steps = _STEPS.value
  rates: dict[str, list[float]] = {
    'raw': [],
    'parallel': [],
    'compare': [],
    'composer': [],
    'batched': [],
  }
  parallel_each = []  # Each round: every process's rate.
  with ParallelRawPhysics(
    _TASK.value, _CONTROLLER.value, steps, workers, _FLOOR_SECONDS.value
  ) as parallel_raw:
    for _ in range(_REPEATS.value):
      rates['raw'].append(raw_physics_rate(env, steps, 1))
      parallel_each.append(parallel_raw.measure())
      rates['parallel'].append(sum(parallel_each[-1]))
      if other is not None:
        rates['compare'].append(raw_physics_rate(other, steps, 1))
      rates['composer'].append(composer_rate(env, steps, 1))
      rates['batched'].append(batched_rate(config, batch, steps, 1))
  parallel = max(rates['parallel'])
  return Rates(
    raw=max(rates['raw']),
    parallel=parallel,
    parallel_each=parallel_each[rates['parallel'].index(parallel)],
    composer=max(rates['composer']),
    batched=max(rates['batched']),
    compare=max(rates['compare']) if other is not None else None,
  )


def print_rates(
  env, reset_s: float, rates: Rates, batch: int, workers: int
) -> None:
  """The reset's time and the rates side by side, as ratios of the raw
  physics."""
  model = env.physics.model
  n_substeps = _substeps(env)
  raw, composer, engine = rates.raw, rates.composer, rates.batched
  print(
    f'task {_TASK.value!r}, controller {_CONTROLLER.value!r}: '
    f'{model.nbody} bodies, {model.ngeom} geoms, {model.nv} dofs, '
    f'{n_substeps} physics step(s) per control step; best of '
    f'{_REPEATS.value} interleaved rounds'
  )
  print(
    f'env.reset():                  {reset_s * 1e3:10.2f} ms (mean of 20; '
    f'includes {env.task.settle_steps} settling steps)'
  )
  print(f'raw mujoco.mj_step:           {raw:10.0f} physics steps/s')
  print(
    f'raw mujoco.mj_step, {workers} processes at once: '
    f'{rates.parallel:8.0f} physics steps/s in all '
    f'({", ".join(f"{r:.0f}" for r in rates.parallel_each)}; '
    f'{rates.parallel / raw:.2f}x one core)'
  )
  if rates.compare is not None:
    print(
      f'raw mujoco.mj_step on {_COMPARE.value!r}: {rates.compare:6.0f} '
      f'physics steps/s ({rates.compare / raw:.2f}x this task)'
    )
  print(
    f'composer env.step:            {composer:10.0f} control steps/s = '
    f'{composer * n_substeps:8.0f} physics steps/s '
    f'({composer * n_substeps / raw:.2f} of raw)'
  )
  print(
    f'batched ARS rollouts (B={batch:2d}): {engine:7.0f} control steps/s '
    f'per core = {engine * n_substeps:8.0f} physics steps/s '
    f'({engine * n_substeps / raw:.2f} of raw, '
    f'{engine / composer:.1f}x composer)'
  )


def print_epochs(config, batch: int, workers: int, rates: Rates, env) -> None:
  """ARS epochs with one worker and with `workers`, each with the batch its
  training run would use (one worker runs the whole epoch as one batch,
  each of W workers its share), against the parallel physics floor."""
  config.env.episode_steps = _EPISODE_STEPS.value
  episodes = 2 * _DIRECTIONS.value + 1
  hooks = training.make_hooks(config, batch)
  serial_hooks = training.make_hooks(config, episodes)
  ones, manys = [], []
  with backends.SerialBackend(serial_hooks) as serial:
    with backends.ProcessPoolBackend(hooks, workers) as pool:
      epoch_time(config, pool, hooks)  # Warm-up: workers build environments.
      for _ in range(_EPOCH_REPEATS.value):
        ones.append(epoch_time(config, serial, serial_hooks))
        manys.append(epoch_time(config, pool, hooks))
  one, many = min(ones), min(manys)
  physics_steps = episodes * _EPISODE_STEPS.value * _substeps(env)
  print(
    f'ARS epoch ({episodes} episodes x {_EPISODE_STEPS.value} steps, best of '
    f'{_EPOCH_REPEATS.value}): {one:6.2f} s with 1 worker, {many:6.2f} s with '
    f'{workers} workers ({one / many:.2f}x); 500 epochs: '
    f'{500 * many / 60:.1f} min'
  )
  print(
    f'  {workers} workers: '
    + floor_summary(many, physics_steps, workers, rates.parallel, rates.raw)
  )


def _substeps(env) -> int:
  return round(env.control_timestep() / env.physics.model.opt.timestep)


def _load(task: str):
  return rat_suite.load(
    task, controller=_CONTROLLER.value, episode_steps=_STEPS.value
  )


def main(argv):
  del argv
  env = _load(_TASK.value)
  env.reset()
  reset_s = reset_time(env)
  config = training.default_config(_CONTROLLER.value, _TASK.value)
  config.env.episode_steps = _STEPS.value
  config.ars.num_directions = _DIRECTIONS.value
  config.ars.top_directions = min(config.ars.top_directions, _DIRECTIONS.value)
  workers = _WORKERS.value or backends.default_num_workers()
  batch = -(-(2 * _DIRECTIONS.value + 1) // workers)
  other = None
  if _COMPARE.value and _COMPARE.value != _TASK.value:
    other = _load(_COMPARE.value)
  rates = measure_rates(env, other, config, batch, workers)
  print_rates(env, reset_s, rates, batch, workers)
  if _BREAKDOWN.value:
    print(f'one batched step (B={batch}), each part timed in the loop:')
    for part, micros, share in step_breakdown(config, batch, _STEPS.value):
      print(f'  {part:44s} {micros:7.1f} us  {share:4.2f}')
  if _EPOCH.value:
    print_epochs(config, batch, workers, rates, env)


if __name__ == '__main__':
  app.run(main)
