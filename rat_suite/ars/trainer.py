"""The ARS v2-top training loop (Algorithm 1), resumable and reproducible.

An epoch: N directions delta_i; for each, a rollout of theta + noise * delta_i
and one of theta - noise * delta_i on the same terrain; K evaluation
rollouts of theta itself on the run's fixed validation episodes
(`config.ars.validation_episodes`, `seeding.validation_seed`), whose mean
advance chooses the best policy; then the update of
`update.ars_update` and the merge of the training rollouts' state statistics
into the normaliser, in direction order.

Everything random is derived from (config.seed, epoch, direction) by
`seeding`, so the same config gives the same weights whatever the backend or
number of workers, and a killed run resumed from its last checkpoint
continues bit for bit. Each epoch ends with an atomic checkpoint
(`checkpoint.npz`) and a row of `progress.csv` in the work directory.

A run that stops (SIGTERM or SIGINT in a script, `stops`; a file that cannot
be written, `run_files.WriteError`) ends its workers, keeps the last
complete checkpoint, and notes on the exception the epoch it stopped in.
"""

from collections.abc import Callable
import dataclasses
import json
import math
import os
import time
from typing import Any, cast

import ml_collections
import numpy as np

from rat_suite.ars import backends
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import config as config_lib
from rat_suite.ars import curriculum as curriculum_lib
from rat_suite.ars import normalizer
from rat_suite.ars import policy
from rat_suite.ars import rollouts
from rat_suite.ars import update
from rat_suite.common import run_files
from rat_suite.common import seeding
from rat_suite.common import stops

CHECKPOINT_NAME = 'checkpoint.npz'
PROGRESS_NAME = 'progress.csv'
CONFIG_NAME = 'config.json'

PROGRESS_FIELDS = (
  'epoch',
  'mean_return',
  'max_return',
  'max_advance',
  'eval_return',
  'eval_advance',
  'eval_fell',
  'sigma_r',
  'steps',
  'total_steps',
  'epoch_time_s',
  'wall_time_s',
)

CURRICULUM_FIELDS = (
  'curriculum_level',
  'curriculum_value',
  'curriculum_passed',
)
"""progress.csv's columns of a run with a curriculum (`curriculum`): the
level the epoch trained at, its environment value, and the share of the
epoch's training rollouts that passed."""


def progress_fields(config: ml_collections.ConfigDict) -> tuple[str, ...]:
  """progress.csv's columns for `config`'s run."""
  if curriculum_lib.Curriculum.from_config(config) is None:
    return PROGRESS_FIELDS
  return PROGRESS_FIELDS + CURRICULUM_FIELDS


@dataclasses.dataclass(frozen=True)
class EpochLog:
  """One row of progress.csv."""

  epoch: int
  mean_return: float
  max_return: float
  max_advance: float
  eval_return: float
  eval_advance: float
  eval_fell: bool
  sigma_r: float
  steps: int
  total_steps: int
  epoch_time_s: float
  wall_time_s: float
  curriculum_level: int | None = None
  curriculum_value: float | None = None
  curriculum_passed: float | None = None

  def as_row(self) -> dict:
    row = dataclasses.asdict(self)
    if self.curriculum_level is None:
      for name in CURRICULUM_FIELDS:
        del row[name]
    return row


def validation_episodes(config: ml_collections.ConfigDict) -> int:
  """Evaluation rollouts per epoch; 1 for a config from before the setting."""
  return int(config.ars.get('validation_episodes', 1))


def epoch_jobs(
  config: ml_collections.ConfigDict, epoch: int, level: float | None = None
) -> list[backends.RolloutJob]:
  """The rollouts of an epoch: (+, -) per direction, then the validation ones.

  The training rollouts run at the curriculum's `level` (its environment
  value; None: no curriculum). The validation rollouts run theta itself on
  the same validation episodes at every epoch, never on a training or test
  episode (`seeding`), and at no level; they add nothing to the
  normaliser, so that choosing "best" leaves training as it would be
  without it.
  """
  jobs = []
  for i in range(config.ars.num_directions):
    seed = seeding.terrain_seed(config.seed, epoch, i, config.terrain_schedule)
    jobs.append(backends.RolloutJob(i, +1, seed, level=level))
    jobs.append(backends.RolloutJob(i, -1, seed, level=level))
  for k in range(validation_episodes(config)):
    jobs.append(
      backends.RolloutJob(
        -1, 0, seeding.validation_seed(config.seed, k), collect_stats=False
      )
    )
  return jobs


def check_same_run(
  saved_json: str, config: ml_collections.ConfigDict, path: str
) -> None:
  """A checkpoint resumes only the run it came from."""
  run_files.check_same_run(
    json.loads(saved_json),
    config,
    path,
    config_lib.RESUMABLE_CHANGES,
    checkpoint_lib.CheckpointMismatchError,
  )


def initial_state(
  config: ml_collections.ConfigDict,
  obs_size: int,
  action_size: int,
  twin_fingerprint: str = '',
) -> checkpoint_lib.TrainerState:
  theta = policy.init_theta(obs_size, action_size)
  stats = normalizer.empty_stats(obs_size)
  curriculum = curriculum_lib.Curriculum.from_config(config)
  return checkpoint_lib.TrainerState(
    curriculum_level=0 if curriculum is None else curriculum.start_level,
    epoch=0,
    theta=theta,
    stats=stats,
    best_theta=theta,
    best_stats=stats,
    best_distance=-math.inf,
    best_epoch=-1,
    config_json=run_files.config_json(config),
    controller_name=str(config.get('controller', '')),
    task_name=str(config.get('task', '')),
    twin_fingerprint=twin_fingerprint,
  )


def run_epoch(
  state: checkpoint_lib.TrainerState,
  config: ml_collections.ConfigDict,
  backend: backends.Backend,
) -> tuple[checkpoint_lib.TrainerState, EpochLog]:
  """One epoch of Algorithm 1: rollouts, update, normaliser merge."""
  started = time.perf_counter()
  epoch = state.epoch
  ars = config.ars
  directions = update.epoch_directions(
    config.seed, epoch, ars.num_directions, state.theta.shape
  )
  payload = backends.EpochPayload(
    theta=np.asarray(state.theta),
    stats=state.stats,
    directions=directions,
    noise=ars.noise,
    std_floor=ars.std_floor,
  )
  curriculum = curriculum_lib.Curriculum.from_config(config)
  level = state.curriculum_level
  level_value = None if curriculum is None else curriculum.value(level)
  jobs = epoch_jobs(config, epoch, level_value)
  results = backend.run(payload, jobs)
  num_training = 2 * ars.num_directions
  training, validation = results[:num_training], results[num_training:]
  if curriculum is None:
    passed, next_level = None, level
  else:
    passed = curriculum_lib.passed_share(
      [r.metric for r in training], curriculum.pass_metric
    )
    next_level = curriculum_lib.next_level(level, passed, curriculum)
  rewards_plus = np.array([r.total_reward for r in training[0::2]])
  rewards_minus = np.array([r.total_reward for r in training[1::2]])
  step = update.ars_update(
    state.theta,
    directions,
    rewards_plus,
    rewards_minus,
    ars.step_size,
    ars.top_directions,
    step_along=ars.step_along,
    noise=ars.noise,
    reward_std=ars.reward_std,
  )
  # Training rollouts collect their states' statistics (`epoch_jobs`).
  training_stats = cast(
    list[normalizer.ObservationStats],
    [r.observation_stats for r in training],
  )
  stats = normalizer.merge_all(state.stats, training_stats)

  # The mean over the same validation episodes every epoch: epochs compare
  # like with like, and no test episode has a say.
  eval_advance = float(np.mean([r.metric for r in validation]))
  if eval_advance > state.best_distance:
    # The evaluation ran theta as it was at the start of this epoch.
    best: dict[str, Any] = dict(
      best_theta=state.theta,
      best_stats=state.stats,
      best_distance=eval_advance,
      best_epoch=epoch,
    )
  else:
    best = {}
  elapsed = time.perf_counter() - started
  steps = int(sum(r.steps for r in results))
  new_state = dataclasses.replace(
    state,
    epoch=epoch + 1,
    theta=step.theta,
    stats=stats,
    wall_time_s=state.wall_time_s + elapsed,
    curriculum_level=next_level,
    **best,
  )
  returns = np.concatenate([rewards_plus, rewards_minus])
  log = EpochLog(
    epoch=epoch,
    mean_return=float(returns.mean()),
    max_return=float(returns.max()),
    max_advance=float(max(r.metric for r in results)),
    eval_return=float(np.mean([r.total_reward for r in validation])),
    eval_advance=eval_advance,
    eval_fell=any(r.terminated for r in validation),
    sigma_r=step.sigma_r,
    steps=steps,
    total_steps=steps,  # Made cumulative by `train`.
    epoch_time_s=elapsed,
    wall_time_s=new_state.wall_time_s,
    curriculum_level=None if curriculum is None else level,
    curriculum_value=level_value,
    curriculum_passed=passed,
  )
  return new_state, log


def format_log(log: EpochLog, num_epochs: int) -> str:
  """The console line of an epoch, with an estimate of the time left."""
  remaining = num_epochs - log.epoch - 1
  eta_s = remaining * log.epoch_time_s
  eta = (
    f'{eta_s / 3600:.1f} h'
    if eta_s >= 3600
    else f'{eta_s / 60:.1f} min'
    if eta_s >= 60
    else f'{eta_s:.0f} s'
  )
  fell = ' (fell)' if log.eval_fell else ''
  level = (
    ''
    if log.curriculum_level is None
    else f'level {log.curriculum_level} ({log.curriculum_value:g}, '
    f'{log.curriculum_passed:.0%} passed) | '
  )
  return (
    f'epoch {log.epoch + 1:4d}/{num_epochs} | return mean '
    f'{log.mean_return:8.1f} max {log.max_return:8.1f} | max advance '
    f'{log.max_advance:5.2f} m | eval {log.eval_advance:5.2f} m{fell} | '
    f'{level}{log.steps / 1e3:6.0f}k steps in {log.epoch_time_s:5.1f} s | '
    f'left {eta}'
  )


def train(
  config: ml_collections.ConfigDict,
  workdir: str,
  hooks: rollouts.EnvironmentHooks,
  *,
  backend: backends.Backend | None = None,
  log: Callable[[str], None] = print,
  max_epochs_this_call: int | None = None,
) -> checkpoint_lib.TrainerState:
  """Trains, resuming from `workdir/checkpoint.npz` when it exists.

  Args:
    config: The ARS settings of `config.ars_config()` (plus any settings of
      the environment, saved with the run), validated here.
    workdir: Where the checkpoint, progress.csv and config.json go.
    hooks: The environment (see `rollouts.EnvironmentHooks`).
    backend: Runs the rollouts; None builds `config.backend`.
    log: Receives one line per epoch.
    max_epochs_this_call: Stop after this many epochs even if the run is not
      finished (the checkpoint lets a later call resume).

  Returns:
    The state after the last epoch run.
  """
  config_lib.validate_config(config)
  with run_files.writing(workdir):
    os.makedirs(workdir, exist_ok=True)
  checkpoint_path = os.path.join(workdir, CHECKPOINT_NAME)
  progress_path = os.path.join(workdir, PROGRESS_NAME)

  probe = hooks.make_env()  # Builds once in this process: checks settings.
  obs_size, action_size = rollouts.sizes(probe, hooks)
  fingerprint = hooks.fingerprint(probe) if hooks.fingerprint else ''
  probe.close()

  if os.path.exists(checkpoint_path):
    state = checkpoint_lib.load_checkpoint(
      checkpoint_path,
      expected_obs_size=obs_size,
      expected_action_size=action_size,
    )
    check_same_run(state.config_json, config, checkpoint_path)
    run_files.check_same_twin(
      state.twin_fingerprint,
      fingerprint,
      checkpoint_path,
      checkpoint_lib.CheckpointMismatchError,
    )
    # Keep the (resumable) changes of this call, for example more epochs.
    state = dataclasses.replace(
      state, config_json=run_files.config_json(config)
    )
    log(f'Resuming {checkpoint_path} after epoch {state.epoch}.')
  else:
    state = initial_state(config, obs_size, action_size, fingerprint)
  saved_epochs = state.epoch  # What the checkpoint holds, for a stop's note.
  own_backend = backend is None
  try:
    run_files.write_config(os.path.join(workdir, CONFIG_NAME), config)
    rows = run_files.read_progress(progress_path, 'epoch', state.epoch)
    total_steps = int(rows[-1]['total_steps']) if rows else 0
    if backend is None:
      backend = backends.make_backend(
        config.backend, hooks, config.num_workers, config.ray_address, log=log
      )
    epochs_run = 0
    while state.epoch < config.ars.num_epochs:
      if (
        max_epochs_this_call is not None and epochs_run >= max_epochs_this_call
      ):
        break
      state, epoch_log = run_epoch(state, config, backend)
      total_steps += epoch_log.steps
      epoch_log = dataclasses.replace(epoch_log, total_steps=total_steps)
      # The progress row first: a run killed between the two writes resumes
      # from the older checkpoint and drops the row of the lost epoch. A stop
      # waits for both (`stops.deferred`).
      with stops.deferred():
        rows.append(epoch_log.as_row())
        run_files.write_progress(progress_path, progress_fields(config), rows)
        with run_files.writing(checkpoint_path):
          checkpoint_lib.save_checkpoint(checkpoint_path, state)
        saved_epochs = state.epoch
      log(format_log(epoch_log, config.ars.num_epochs))
      epochs_run += 1
  except BaseException as error:
    if own_backend and backend is not None:
      backend.terminate()
    if isinstance(error, stops.Stopped) or stops.is_file_system_error(error):
      error.add_note(
        stops.run_note('epoch', config.ars.num_epochs, saved_epochs, workdir)
      )
    raise
  if own_backend:
    backend.close()
  return state
