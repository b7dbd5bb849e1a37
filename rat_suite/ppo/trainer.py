"""The PPO training loop: SB3's PPO, one update at a time, resumable.

Each update is one `model.learn` call of `n_steps` x B environment steps:
SB3 collects the rollout and runs its `n_epochs` passes. Between updates the
loop writes a row of `progress.csv` and the checkpoint (`ppo_checkpoint.zip`,
see `rat_suite.ppo.checkpoint`) and prints one line, as the ARS trainer does
per epoch. Running the same command again resumes after the last update
saved; a checkpoint of another config is refused.

A resumed run is not bit for bit the run that would have gone on: the
interrupted episodes are lost (the environment restarts them, on terrains
seeded by the number of updates done) and PyTorch's sampling stream is
re-seeded the same way. The checkpoint's `resumed_after_updates` lists
where, and the experiments' results show it beside the run.

A run that stops (SIGTERM or SIGINT in a script, `rat_suite.common.stops`; a
file that cannot be written) keeps the last complete checkpoint and notes on
the exception the update it stopped in, as the ARS trainer does.
"""

from collections.abc import Callable
import dataclasses
import io
import json
import math
import os
import time

import ml_collections
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common import callbacks
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common import utils as sb3_utils
from stable_baselines3.common import vec_env as sb3_vec_env
import torch

from rat_suite import twin
from rat_suite.common import run_files
from rat_suite.common import stops
from rat_suite.ppo import checkpoint as checkpoint_lib
from rat_suite.ppo import config as config_lib
from rat_suite.ppo import policy as policy_lib

PROGRESS_NAME = 'progress.csv'
CONFIG_NAME = 'config.json'

PROGRESS_FIELDS = (
  'update',
  'episodes',
  'mean_return',
  'mean_advance',
  'max_advance',
  'falls',
  'mean_episode_steps',
  'approx_kl',
  'clip_fraction',
  'value_loss',
  'policy_std',
  'steps',
  'total_steps',
  'update_time_s',
  'wall_time_s',
)


@dataclasses.dataclass(frozen=True)
class UpdateLog:
  """One row of progress.csv: the update and the episodes that ended in it.

  Episode figures are NaN for an update in which no episode ended.
  """

  update: int
  episodes: int
  mean_return: float
  mean_advance: float
  max_advance: float
  falls: int
  mean_episode_steps: float
  approx_kl: float
  clip_fraction: float
  value_loss: float
  policy_std: float
  steps: int
  total_steps: int
  update_time_s: float
  wall_time_s: float

  def as_row(self) -> dict:
    return dataclasses.asdict(self)


@dataclasses.dataclass
class TrainResult:
  """Where a `train` call stopped."""

  updates: int
  total_steps: int
  model: PPO
  vec_normalize: sb3_vec_env.VecNormalize


class _EpisodeCollector(callbacks.BaseCallback):
  """Keeps the `infos[i]['episode']` of the episodes that end."""

  def __init__(self) -> None:
    super().__init__()
    self.episodes: list[dict] = []

  def _on_step(self) -> bool:
    for info in self.locals['infos']:
      if 'episode' in info:
        self.episodes.append(info['episode'])
    return True


def _new_model(
  config: ml_collections.ConfigDict, env: sb3_vec_env.VecEnv
) -> PPO:
  ppo = config.ppo
  return PPO(
    policy_lib.TanhMeanPolicy,
    env,
    learning_rate=ppo.learning_rate,
    n_steps=ppo.n_steps,
    batch_size=ppo.batch_size,
    n_epochs=ppo.n_epochs,
    gamma=ppo.gamma,
    gae_lambda=ppo.gae_lambda,
    clip_range=ppo.clip_range,
    normalize_advantage=ppo.normalize_advantage,
    ent_coef=ppo.ent_coef,
    vf_coef=ppo.vf_coef,
    max_grad_norm=ppo.max_grad_norm,
    policy_kwargs=dict(
      net_arch=dict(pi=list(ppo.net_arch), vf=list(ppo.net_arch)),
      activation_fn=torch.nn.Tanh,
      log_std_init=ppo.log_std_init,
      tanh_mean=ppo.tanh_mean,
      learn_std=ppo.learn_std,
    ),
    # Seeded by `train` (see there): SB3's own seeding would also reseed
    # the environment's terrains with plain seed + i.
    seed=None,
    device='cpu',
    verbose=0,
  )


def _torch_seed(run_seed: int, updates_done: int) -> int:
  # A stream of its own (spawn key 101, apart from ARS's seeding tags), so a
  # resumed run does not replay the samples of its first updates.
  sequence = np.random.SeedSequence(
    entropy=run_seed, spawn_key=(101, updates_done)
  )
  return int(sequence.generate_state(1, dtype=np.uint32)[0])


def _count(n: int) -> str:
  return (
    f'{n / 1e6:.2f}M' if n >= 1e6 else f'{n / 1e3:.0f}k' if n >= 1e4 else str(n)
  )


def _duration(seconds: float) -> str:
  return (
    f'{seconds / 3600:.1f} h'
    if seconds >= 3600
    else f'{seconds / 60:.1f} min'
    if seconds >= 60
    else f'{seconds:.0f} s'
  )


def format_log(log: UpdateLog, num_updates: int) -> str:
  """The console line of an update, with an estimate of the time left."""
  left = (num_updates - log.update - 1) * log.update_time_s
  if log.episodes:
    episodes = (
      f'{log.episodes:3d} episodes: return mean '
      f'{log.mean_return:8.1f} | advance mean {log.mean_advance:5.2f}'
      f' max {log.max_advance:5.2f} m | falls {log.falls}'
    )
  else:
    episodes = 'no episode ended'
  return (
    f'update {log.update + 1:4d}/{num_updates} | {episodes} | '
    f'{_count(log.total_steps)} steps, {_count(log.steps)} in '
    f'{log.update_time_s:5.1f} s ({log.steps / log.update_time_s:6.0f}/s)'
    f' | left {_duration(left)}'
  )


def _update_log(
  update: int,
  episodes: list[dict],
  values: dict,
  steps: int,
  total_steps: int,
  update_time_s: float,
  wall_time_s: float,
  policy_std: float,
) -> UpdateLog:
  nan = math.nan
  returns = [e['r'] for e in episodes]
  advances = [
    e['advance_distance'] for e in episodes if 'advance_distance' in e
  ]
  return UpdateLog(
    update=update,
    episodes=len(episodes),
    mean_return=float(np.mean(returns)) if returns else nan,
    mean_advance=float(np.mean(advances)) if advances else nan,
    max_advance=float(np.max(advances)) if advances else nan,
    falls=int(sum(bool(e.get('fell', False)) for e in episodes)),
    mean_episode_steps=(
      float(np.mean([e['l'] for e in episodes])) if episodes else nan
    ),
    approx_kl=float(values.get('train/approx_kl', nan)),
    clip_fraction=float(values.get('train/clip_fraction', nan)),
    value_loss=float(values.get('train/value_loss', nan)),
    policy_std=policy_std,
    steps=steps,
    total_steps=total_steps,
    update_time_s=update_time_s,
    wall_time_s=wall_time_s,
  )


def train(
  config: ml_collections.ConfigDict,
  workdir: str,
  make_env: Callable[[int], sb3_vec_env.VecEnv],
  *,
  log: Callable[[str], None] = print,
  max_updates_this_call: int | None = None,
) -> TrainResult:
  """Trains PPO, resuming from `workdir/ppo_checkpoint.zip` when it exists.

  Args:
    config: A config with a `ppo` section (`config.ppo_config()`) and `seed`;
      the whole config is saved with the run and compared on resume.
    workdir: Where the checkpoint, progress.csv and config.json go.
    make_env: `make_env(updates_done)` builds the VecEnv (not normalised:
      VecNormalize is added here), seeding its first episodes from the
      number of updates already done.
    log: Receives one line per update.
    max_updates_this_call: Stop after this many updates even if the run is
      not finished (a later call resumes).

  Returns:
    Where it stopped, with the model and its normalised environment.
  """
  ppo = config.ppo
  with run_files.writing(workdir):
    os.makedirs(workdir, exist_ok=True)
  checkpoint_path = os.path.join(workdir, checkpoint_lib.CHECKPOINT_NAME)
  progress_path = os.path.join(workdir, PROGRESS_NAME)
  torch.set_num_threads(ppo.torch_threads)

  saved = None
  if os.path.exists(checkpoint_path):
    saved = checkpoint_lib.load(checkpoint_path)
    run_files.check_same_run(
      saved.config,
      config,
      checkpoint_path,
      config_lib.RESUMABLE_CHANGES,
      checkpoint_lib.CheckpointError,
    )
  updates_done = saved.meta['updates'] if saved else 0
  total_steps = saved.meta['total_steps'] if saved else 0
  wall_time_s = saved.meta['wall_time_s'] if saved else 0.0
  # Where the run was resumed (the module doc: not bit for bit): the
  # results show it beside the run.
  resumed_after_updates = (
    list(saved.meta.get('resumed_after_updates', [])) if saved else []
  )

  env = make_env(updates_done)
  config_lib.validate_ppo(config, env.num_envs)
  # The twin of the rat's batched environment (`rat_suite.twin`); '' for a
  # VecEnv without one.
  batched = getattr(env, 'batched_env', None)
  fingerprint = twin.fingerprint_of_env(batched) if batched is not None else ''
  if saved:
    run_files.check_same_twin(
      saved.meta.get('twin_fingerprint', ''),
      fingerprint,
      checkpoint_path,
      checkpoint_lib.CheckpointError,
    )
  vec_normalize = sb3_vec_env.VecNormalize(
    env,
    training=True,
    norm_obs=ppo.norm_obs,
    norm_reward=ppo.norm_reward,
    clip_obs=ppo.clip_obs,
    gamma=ppo.gamma,
  )
  sb3_utils.set_random_seed(_torch_seed(config.seed, updates_done))
  if saved:
    checkpoint_lib.restore_normalization(vec_normalize, saved.normalization)
    model = PPO.load(
      io.BytesIO(saved.model_zip), env=vec_normalize, device='cpu'
    )
    # The saved last observation belongs to episodes that no longer exist:
    # the first update starts new ones.
    model._last_obs = None  # pylint: disable=protected-access
    log(
      f'Resuming {checkpoint_path} after update {updates_done} '
      f'({total_steps} steps).'
    )
  else:
    model = _new_model(config, vec_normalize)
  model.set_logger(sb3_logger.Logger(folder=None, output_formats=[]))

  run_files.write_config(os.path.join(workdir, CONFIG_NAME), config)
  rows = run_files.read_progress(progress_path, 'update', updates_done)
  steps_per_update = ppo.n_steps * env.num_envs
  num_updates = math.ceil(ppo.total_steps / steps_per_update)
  if saved:  # Saved only by an update: a finished run's call adds nothing.
    resumed_after_updates.append(int(updates_done))
  obs_shape, action_shape = env.observation_space.shape, env.action_space.shape
  if obs_shape is None or action_shape is None:
    raise ValueError('PPO needs an environment with box spaces.')
  meta_base = dict(
    config=json.loads(run_files.config_json(config)),
    controller_name=str(config.get('controller', '')),
    task_name=str(config.get('task', '')),
    twin_fingerprint=fingerprint,
    resumed_after_updates=resumed_after_updates,
    obs_size=int(obs_shape[0]),
    action_size=int(action_shape[0]),
    versions={
      'stable_baselines3': _version('stable_baselines3'),
      'torch': torch.__version__,
    },
  )
  collector = _EpisodeCollector()
  updates_run = 0
  saved_updates = updates_done  # What the checkpoint holds, for a stop.
  try:
    while updates_done < num_updates:
      if (
        max_updates_this_call is not None
        and updates_run >= max_updates_this_call
      ):
        break
      started = time.perf_counter()
      collector.episodes = []
      model.learn(
        total_timesteps=steps_per_update,
        callback=collector,
        reset_num_timesteps=False,
        progress_bar=False,
      )
      elapsed = time.perf_counter() - started
      steps = model.num_timesteps - total_steps
      total_steps = model.num_timesteps
      wall_time_s += elapsed
      update_log = _update_log(
        updates_done,
        collector.episodes,
        dict(model.logger.name_to_value),
        steps,
        total_steps,
        elapsed,
        wall_time_s,
        float(torch.exp(model.policy.log_std).mean()),
      )
      updates_done += 1
      updates_run += 1
      # The progress row first: a run killed between the two writes resumes
      # from the older checkpoint and drops the row of the lost update. A
      # stop waits for both (`stops.deferred`).
      with stops.deferred():
        rows.append(update_log.as_row())
        run_files.write_progress(progress_path, PROGRESS_FIELDS, rows)
        with run_files.writing(checkpoint_path):
          checkpoint_lib.save(
            checkpoint_path,
            dict(
              meta_base,
              updates=updates_done,
              total_steps=total_steps,
              wall_time_s=wall_time_s,
            ),
            model,
            checkpoint_lib.normalization_of(vec_normalize),
          )
        saved_updates = updates_done
      log(format_log(update_log, num_updates))
  except BaseException as error:
    if isinstance(error, stops.Stopped) or stops.is_file_system_error(error):
      error.add_note(
        stops.run_note('update', num_updates, saved_updates, workdir)
      )
    raise
  finally:
    vec_normalize.close()
  return TrainResult(
    updates=updates_done,
    total_steps=total_steps,
    model=model,
    vec_normalize=vec_normalize,
  )


def _version(package: str) -> str:
  from importlib import metadata  # pylint: disable=g-import-not-at-top

  try:
    return metadata.version(package)
  except metadata.PackageNotFoundError:
    return 'unknown'


def load_policy(
  path: str,
) -> tuple[policy_lib.DeterministicPolicy, checkpoint_lib.PPOCheckpoint]:
  """The deterministic policy of a PPO checkpoint, and the checkpoint."""
  saved = checkpoint_lib.load(path)
  model = PPO.load(io.BytesIO(saved.model_zip), device='cpu')
  return policy_lib.DeterministicPolicy(
    model.policy, saved.normalization
  ), saved
