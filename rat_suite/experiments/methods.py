"""The methods the experiments compare, as one table.

A `Method` names an action interface and how it gets its policy: a
`Trainer` (`ArsTrainer`, `PpoTrainer`), or a fixed policy of
`rat_suite.evaluation` (the pure Bezier gait). The experiments ask a method
only for the calls of `Trainer`, so a new learner joins every table and
figure by adding a row, as PPO does:

    class PpoTrainer(methods.Trainer):
      ...  # config, epochs_done, train, policy, progress, policy_files

    methods.register(methods.Method(
        name='ppo_end', label='PPO-end', controller='joint',
        trainer=PpoTrainer(), color='tab:brown'))

and listing its name in the experiments that should show it
(`paper.PPO_METHODS`, `paper.FIG5_METHODS`). A method may also be another
one with a few settings changed (`Method.overrides`): the ablation's
variants (`experiments/ablation.py`).
"""

import abc
from collections.abc import Callable
import dataclasses
import math
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from rat_suite import evaluation
from rat_suite import training
from rat_suite.ars import backends
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import trainer as ars_trainer
from rat_suite.common import run_files
from rat_suite.experiments import protocol as protocol_lib

if TYPE_CHECKING:  # `runs` builds on this module.
  from rat_suite.experiments import runs


@dataclasses.dataclass(frozen=True)
class Execution:
  """Where rollouts run: settings of the run, not of what it computes."""

  backend: str = 'process'
  num_workers: int = 0
  ray_address: str = ''


class Trainer(abc.ABC):
  """How a learned method trains a run and hands back its policy.

  A run is one (method, training task, seed) in its own folder; `train`
  must resume from whatever it left there, so that a killed run continues.
  """

  def seconds_left(
    self, task: str, protocol: protocol_lib.Protocol, epochs_left: float
  ) -> float:
    """Estimated wall time of `epochs_left` epochs of a run on `task` on 2
    cores (the runner's time estimates only): an ARS run's epochs by
    `protocol.estimate_seconds`."""
    return protocol_lib.estimate_seconds(protocol, [(task, epochs_left)])

  @abc.abstractmethod
  def epochs_done(
    self,
    spec: 'runs.RunSpec',
    protocol: protocol_lib.Protocol,
    run_dir: str,
  ) -> int:
    """Epochs of run `spec` already in `run_dir`; raises if they belong to
    another run."""

  @abc.abstractmethod
  def train(
    self,
    spec: 'runs.RunSpec',
    protocol: protocol_lib.Protocol,
    execution: Execution,
    run_dir: str,
    log: Callable[[str], None],
  ) -> None:
    """Trains (or resumes) run `spec` to `protocol.num_epochs` epochs."""

  @abc.abstractmethod
  def policy(self, run_dir: str) -> evaluation.Policy:
    """The run's chosen policy (for ARS the validation-best one)."""

  @abc.abstractmethod
  def progress_path(self, run_dir: str) -> str:
    """The run's progress CSV (`run_files.progress_rows` finds it plain or
    compressed)."""

  @abc.abstractmethod
  def progress(self, run_dir: str) -> dict[str, np.ndarray]:
    """Per-epoch columns; at least 'epoch' and 'max_advance' (Fig. 5)."""

  @abc.abstractmethod
  def summary(self, run_dir: str) -> dict[str, Any]:
    """Small facts of the run for the results: epochs, wall time, best."""

  @abc.abstractmethod
  def policy_files(self, run_dir: str) -> list[str]:
    """The files that hold the trained policy (copied into results/)."""


class ArsTrainer(Trainer):
  """ARS through `rat_suite.training`, one work directory per run."""

  def config(
    self,
    spec: 'runs.RunSpec',
    protocol: protocol_lib.Protocol,
    execution: Execution = Execution(),
  ):
    """Run `spec`'s training config: its method's config file plus the
    protocol's settings."""
    method = get(spec.method)
    config = training.default_config(method.controller, spec.task)
    _set_run(config, spec.seed, protocol)
    config.ars.num_epochs = protocol.num_epochs
    config.ars.validation_episodes = protocol.validation_episodes
    if protocol.num_directions is not None:
      config.ars.num_directions = protocol.num_directions
    if protocol.top_directions is not None:
      config.ars.top_directions = protocol.top_directions
    config.backend = execution.backend
    config.num_workers = execution.num_workers
    config.ray_address = execution.ray_address
    # All of an epoch's rollouts in one batch per worker: the validation
    # rollouts would otherwise spill into a second, nearly empty batch.
    workers = (
      1
      if execution.backend == 'serial'
      else execution.num_workers or backends.default_num_workers()
    )
    config.env.batch_size = math.ceil(protocol.rollouts_per_epoch / workers)
    apply_overrides(config, method.overrides)
    return config

  def _checkpoint(self, run_dir: str) -> str:
    return os.path.join(run_dir, ars_trainer.CHECKPOINT_NAME)

  def epochs_done(self, spec, protocol, run_dir) -> int:
    path = self._checkpoint(run_dir)
    if not os.path.exists(path):
      return 0
    state = checkpoint_lib.load_checkpoint(path)
    # A finished run is skipped without `train`'s own check: make it here,
    # so that a changed protocol never passes off an old run as its own.
    ars_trainer.check_same_run(
      state.config_json, self.config(spec, protocol), path
    )
    return state.epoch

  def train(self, spec, protocol, execution, run_dir, log):
    training.train(self.config(spec, protocol, execution), run_dir, log=log)

  def policy(self, run_dir):
    return evaluation.from_checkpoint(self._checkpoint(run_dir), 'best')

  def progress_path(self, run_dir):
    return os.path.join(run_dir, ars_trainer.PROGRESS_NAME)

  def progress(self, run_dir):
    return read_progress(self.progress_path(run_dir))

  def summary(self, run_dir):
    state = checkpoint_lib.load_checkpoint(self._checkpoint(run_dir))
    return {
      'epochs': state.epoch,
      'wall_time_s': state.wall_time_s,
      'best_epoch': state.best_epoch,
      'best_validation_advance': state.best_distance,
      'twin_fingerprint': state.twin_fingerprint,
    }

  def policy_files(self, run_dir):
    return [self._checkpoint(run_dir)]


PPO_STEPS_PER_SECOND = 4000.0
"""A PPO run's environment steps per second in one process here
(docs/ppo.md), for the time estimates only."""


def ars_budget_steps(protocol: protocol_lib.Protocol) -> int:
  """Environment steps of an ARS run of `protocol`: every rollout of every
  epoch, the validation ones included (the ARS progress' `total_steps`)."""
  return (
    protocol.num_epochs
    * protocol.rollouts_per_epoch
    * protocol.steps_per_episode
  )


def ppo_budget_steps(protocol: protocol_lib.Protocol) -> int:
  """Environment steps of a PPO run of `protocol`: its `ppo_episodes`
  episodes, or like for like the ARS run's steps (`ars_budget_steps`)."""
  if protocol.ppo_episodes is not None:
    return protocol.ppo_episodes * protocol.steps_per_episode
  return ars_budget_steps(protocol)


def budget_steps(method: str, protocol: protocol_lib.Protocol) -> int:
  """Environment steps a run of `method` takes under `protocol`: a PPO
  learner's `ppo_budget_steps`, an ARS one's `ars_budget_steps`."""
  if isinstance(get(method).trainer, PpoTrainer):
    return ppo_budget_steps(protocol)
  return ars_budget_steps(protocol)


def _set_run(config, seed: int, protocol: protocol_lib.Protocol) -> None:
  """What every learner's run takes from the protocol: its seed, the start
  noise and the episode's length and settling."""
  config.seed = int(seed)
  for name, value in protocol.task_settings().items():
    config.env[name] = value


class PpoTrainer(Trainer):
  """Stable-Baselines3's PPO (`rat_suite.ppo`), one work directory per run.

  Like for like with the ARS runs of the same protocol: the same task
  settings and start noise, and the same number of environment steps
  (`ars_budget_steps`), unless the protocol sets its own PPO budget in
  episodes (`ppo_budget_steps`; 'paper': the paper's 500). A PPO run keeps
  its last policy: it has no validation episodes to choose a best one
  with, so its test episodes are still never seen in training or choice.
  `epochs_done` counts the ARS epochs' worth of steps done, so the runner's
  bookkeeping is the same.
  Needs the `[ppo]` extra; runs in one process (PPO's rollouts are one
  batched environment), whatever the `Execution`.
  """

  def seconds_left(
    self, task: str, protocol: protocol_lib.Protocol, epochs_left: float
  ) -> float:
    """The run's steps left (its budget's share of `epochs_left`) at
    `PPO_STEPS_PER_SECOND`, whatever the task."""
    del task  # PPO's speed is measured on flat and random alike.
    steps = ppo_budget_steps(protocol) * epochs_left / protocol.num_epochs
    return steps / PPO_STEPS_PER_SECOND

  def config(
    self,
    spec: 'runs.RunSpec',
    protocol: protocol_lib.Protocol,
    execution: Execution = Execution(),
  ):
    """Run `spec`'s PPO config: its method's config file plus the
    protocol's settings and the ARS run's step budget."""
    del execution  # One process; see the class docstring.
    from rat_suite.ppo import rat_env  # pylint: disable=g-import-not-at-top

    method = get(spec.method)
    config = rat_env.default_config(method.controller, spec.task)
    _set_run(config, spec.seed, protocol)
    config.ppo.total_steps = ppo_budget_steps(protocol)
    apply_overrides(config, method.overrides)
    return config

  def _checkpoint(self, run_dir: str) -> str:
    from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top

    return os.path.join(run_dir, ppo_checkpoint.CHECKPOINT_NAME)

  def epochs_done(self, spec, protocol, run_dir) -> int:
    from rat_suite.common import run_files  # pylint: disable=g-import-not-at-top
    from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top
    from rat_suite.ppo import config as ppo_config  # pylint: disable=g-import-not-at-top

    path = self._checkpoint(run_dir)
    if not os.path.exists(path):
      return 0
    saved = ppo_checkpoint.load(path)
    config = self.config(spec, protocol)
    run_files.check_same_run(
      saved.config,
      config,
      path,
      ppo_config.RESUMABLE_CHANGES,
      ppo_checkpoint.CheckpointError,
    )
    steps = int(saved.meta['total_steps'])
    if steps >= config.ppo.total_steps:
      return protocol.num_epochs
    return steps * protocol.num_epochs // config.ppo.total_steps

  def train(self, spec, protocol, execution, run_dir, log):
    from rat_suite.ppo import rat_env  # pylint: disable=g-import-not-at-top

    rat_env.train(self.config(spec, protocol, execution), run_dir, log=log)

  def policy(self, run_dir):
    return evaluation.from_ppo_checkpoint(self._checkpoint(run_dir))

  def progress_path(self, run_dir):
    from rat_suite.ppo import trainer as ppo_trainer  # pylint: disable=g-import-not-at-top

    return os.path.join(run_dir, ppo_trainer.PROGRESS_NAME)

  def progress(self, run_dir):
    progress = read_progress(self.progress_path(run_dir))
    progress['epoch'] = progress.get('update', np.zeros(0)) + 1
    return progress

  def summary(self, run_dir):
    from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top

    meta = ppo_checkpoint.load(self._checkpoint(run_dir)).meta
    summary = {
      'updates': int(meta['updates']),
      'total_steps': int(meta['total_steps']),
      'wall_time_s': float(meta['wall_time_s']),
      'best_validation_advance': None,
      'twin_fingerprint': meta.get('twin_fingerprint', ''),
    }
    # Only where there is one: the summary is part of the measurement
    # cache's key, which a run never resumed keeps as it was.
    if meta.get('resumed_after_updates'):
      summary['resumed_after_updates'] = list(meta['resumed_after_updates'])
    return summary

  def policy_files(self, run_dir):
    return [self._checkpoint(run_dir)]


def apply_overrides(config, overrides) -> None:
  """Sets each ('a.b', value) of a method's `overrides` in `config`; a path
  the config lacks is an error, not a silent new field."""
  for path, value in overrides:
    parent = config
    *parents, leaf = path.split('.')
    for part in parents:
      parent = parent[part]
    if leaf not in parent:
      raise ValueError(
        f'Method override {path!r}: the config has no such field.'
      )
    parent[leaf] = value


def read_progress(path: str) -> dict[str, np.ndarray]:
  """The numeric columns of a progress.csv, plain or compressed (True/False
  as 1/0)."""
  rows = run_files.progress_rows(path)
  if rows is None:
    raise FileNotFoundError(
      f'No progress CSV at {path} (nor {path}{run_files.COMPRESSED_SUFFIX}).'
    )
  if not rows:
    return {'epoch': np.zeros(0), 'max_advance': np.zeros(0)}
  return {
    key: np.array(values)
    for key, values in run_files.progress_numbers(rows).items()
  }


@dataclasses.dataclass(frozen=True)
class Method:
  """One row of the method table.

  Attributes:
    name: Short name, used in folder names and results.
    label: Name in tables and figures.
    controller: The action interface (`rat_suite.control.interfaces`).
    trainer: How it learns; None for a fixed policy.
    fixed_policy: A name of `evaluation.FIXED_POLICIES` when `trainer` is None.
    config_file: The configs/ file whose config the runs start from.
    color: Its matplotlib colour in every figure.
    overrides: ('a.b', value) settings applied to the config file's config
      (an ablation's one change); folder names keep runs of two variants
      apart.
  """

  name: str
  label: str
  controller: str
  trainer: Trainer | None = None
  fixed_policy: str | None = None
  config_file: str | None = None
  color: str = 'k'
  overrides: tuple[tuple[str, Any], ...] = ()

  @property
  def trained(self) -> bool:
    return self.trainer is not None

  def fixed(self) -> evaluation.Policy:
    """The fixed policy of a method without a trainer."""
    if self.trainer is not None:
      raise ValueError(f'{self.name} is trained, not fixed.')
    assert self.fixed_policy is not None  # A method without a trainer has it.
    return evaluation.fixed_policy(self.fixed_policy, self.controller)


_ARS = ArsTrainer()

METHODS: dict[str, Method] = {}


def register(method: Method) -> Method:
  """Adds a method to `METHODS` (a new learner's hook; see module doc)."""
  if method.name in METHODS:
    raise ValueError(f'A method named {method.name!r} exists already.')
  if (method.trainer is None) == (method.fixed_policy is None):
    raise ValueError('A method has either a trainer or a fixed_policy.')
  METHODS[method.name] = method
  return method


register(
  Method(
    'ours',
    'Ours (ARS + Bezier)',
    'bezier',
    _ARS,
    config_file='configs/ars_bezier.py',
    color='tab:red',
  )
)
register(
  Method(
    'rahme',
    'Rahme et al.',
    'rahme',
    _ARS,
    config_file='configs/ars_rahme.py',
    color='tab:blue',
  )
)
register(
  Method(
    'ars_end',
    'ARS-end',
    'joint',
    _ARS,
    config_file='configs/ars_joint.py',
    color='tab:green',
  )
)
register(
  Method(
    'ars_pos',
    'ARS-pos',
    'foot_position',
    _ARS,
    config_file='configs/ars_foot_position.py',
    color='tab:purple',
  )
)
register(
  Method(
    'pure_bezier',
    'Pure Bezier',
    'bezier',
    fixed_policy='pure_bezier',
    color='k',
  )
)
_PPO = PpoTrainer()
register(
  Method(
    'ppo_end',
    'PPO-end',
    'joint',
    _PPO,
    config_file='configs/ppo_joint.py',
    color='tab:brown',
  )
)
register(
  Method(
    'ppo_pos',
    'PPO-pos',
    'foot_position',
    _PPO,
    config_file='configs/ppo_foot_position.py',
    color='tab:pink',
  )
)
# A probe of the physics, not a method of the paper: ours on a servo
# without NeRmo's torque, speed and gear-train limits (docs/twin.md), a
# twin of its own. The campaign's 'logs_probe' cell asks with it whether the
# servo or the generator's reach stops ours at the 3 cm logs.
register(
  dataclasses.replace(
    METHODS['ours'],
    name='ours_ideal_servo',
    label='Ours, ideal servo (probe)',
    color='tab:orange',
    overrides=(('walker.servo', 'ideal'),),
  )
)


# Beyond the paper (issue 33): ours with the terrain curriculum
# (`training.curriculum_settings`), on NeRmo's servo and the frozen twin.
register(
  dataclasses.replace(
    METHODS['ours'],
    name='ours_curriculum',
    label='Ours, terrain curriculum',
    color='tab:olive',
    overrides=training.curriculum_settings(),
  )
)
# Issue 33's levers, one at a time against 'ours_curriculum' (which
# oscillates between 1 and 1.5 cm logs): a level held until it is passed
# (never down), and steps of 0.25 cm instead of 0.5 cm.
register(
  dataclasses.replace(
    METHODS['ours_curriculum'],
    name='ours_curriculum_hold',
    label='Ours, curriculum held until passed',
    color='tab:gray',
    overrides=training.curriculum_settings()
    + (('curriculum.demote_share', 0.0),),
  )
)
register(
  dataclasses.replace(
    METHODS['ours_curriculum'],
    name='ours_curriculum_fine',
    label='Ours, curriculum in 0.25 cm steps',
    color='tab:purple',
    overrides=tuple(
      (
        path,
        training.CURRICULUM_FINE_LEVELS
        if path == 'curriculum.levels'
        else value,
      )
      for path, value in training.curriculum_settings()
    ),
  )
)
# The generator's height range (k, metres: Table II's ranges scale with it)
# one step up, 3 cm to 3.5 cm, with the same curriculum: the lever the short
# probes of docs/results.md ("The terrain curriculum") picked.
register(
  dataclasses.replace(
    METHODS['ours_curriculum'],
    name='ours_curriculum_k35',
    label='Ours, curriculum, k = 3.5 cm',
    color='darkgoldenrod',
    overrides=training.curriculum_settings()
    + (('controller_config.k', 0.035),),
  )
)
# The paper's own actuators (`rat_constants.AUTHORS_SERVO`) with its contact
# solver's 5 noslip iterations: a twin of its own, to tell how much of the
# gap to the paper's distances is the actuator.
register(
  dataclasses.replace(
    METHODS['ours'],
    name='ours_authors_servo',
    label="Ours, the authors' servo",
    color='tab:cyan',
    overrides=(('walker.servo', 'authors'), ('arena.noslip_iterations', 5)),
  )
)


def trainer_of(name: str) -> Trainer:
  """The trainer of the method `name`; a ValueError for a fixed policy,
  which has none (every run is of a trained method)."""
  trainer = get(name).trainer
  if trainer is None:
    raise ValueError(
      f'{name!r} is a fixed policy: it has no trainer and no runs.'
    )
  return trainer


def labels() -> dict[str, str]:
  """Each method's name in tables and figures, by its short name."""
  return {name: m.label for name, m in METHODS.items()}


def colors() -> dict[str, str]:
  """Each method's matplotlib colour in every figure, by its short name."""
  return {name: m.color for name, m in METHODS.items()}


def get(name: str) -> Method:
  """The named method; a ValueError lists the names."""
  if name not in METHODS:
    raise ValueError(f'Unknown method {name!r}; known: {", ".join(METHODS)}.')
  return METHODS[name]
