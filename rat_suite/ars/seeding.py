"""Seeds derived from coordinates, so that results never depend on workers.

Every random quantity of a run is a pure function of (run_seed, purpose,
epoch, direction index): a worker handed "epoch 7, direction 3" recreates the
direction and terrain any other worker would. No random-generator state is
shared, forked or saved.

Each seed comes from `np.random.SeedSequence(entropy=run_seed,
spawn_key=(purpose, ...))`; the purpose tag keeps the streams of directions,
training terrain and evaluation terrain apart even at equal coordinates. The
seeds are plain Python ints in [0, 2**32), accepted by
`np.random.default_rng`, `np.random.RandomState` and dm_control's `seed=` /
`random_state=` arguments.

Terrain schedules (which rollouts share one random terrain):

  'per_epoch': every rollout of an epoch, both signs of every direction,
    shares one terrain, drawn afresh each epoch: the paper's reading of its
    Section III-B ("in each epoch, we generate a random terrain"). All 2N
    rewards of an epoch are then comparable.
  'per_direction': the + and - rollouts of one direction share one terrain,
    different directions see different terrains: more terrain variety per
    epoch, while each r+ - r- still compares like with like. (The authors'
    code drew a new terrain at every reset, so + and - differed: a defect.)
"""

import numpy as np

TERRAIN_SCHEDULES = ('per_epoch', 'per_direction')
"""The allowed `schedule` values of `terrain_seed`."""

# Purpose tags, the first spawn-key word. Never renumber them: that would
# change every seed of every run.
_DIRECTION = 0
_TERRAIN_PER_EPOCH = 1
_TERRAIN_PER_DIRECTION = 2
_EVALUATION_TERRAIN = 3


def _index(value: int, name: str) -> int:
  # bool is an int subclass, and `epoch=True` is a bug, not epoch 1.
  if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or
      value < 0):
    raise ValueError(f'{name} must be a non-negative integer, got {value!r}.')
  return int(value)


def _seed(run_seed: int, *spawn_key: int) -> int:
  sequence = np.random.SeedSequence(
      entropy=_index(run_seed, 'run_seed'), spawn_key=spawn_key)
  return int(sequence.generate_state(1, dtype=np.uint32)[0])


def direction_seed(run_seed: int, epoch: int, direction_index: int) -> int:
  """Seed of exploration direction `direction_index` of epoch `epoch`."""
  return _seed(run_seed, _DIRECTION, _index(epoch, 'epoch'),
               _index(direction_index, 'direction_index'))


def terrain_seed(run_seed: int, epoch: int, direction_index: int,
                 schedule: str) -> int:
  """Seed of the training terrain of both rollouts of one direction.

  There is deliberately no sign argument: the + and - rollouts of a direction
  always share their terrain.

  Args:
    run_seed: The run's seed.
    epoch: Epoch index, from 0.
    direction_index: Direction index within the epoch, from 0.
    schedule: One of `TERRAIN_SCHEDULES` (see the module doc).

  Returns:
    A seed in [0, 2**32).

  Raises:
    ValueError: for an unknown schedule or a negative or non-integer index.
  """
  epoch = _index(epoch, 'epoch')
  direction_index = _index(direction_index, 'direction_index')
  if schedule == 'per_epoch':
    return _seed(run_seed, _TERRAIN_PER_EPOCH, epoch)
  if schedule == 'per_direction':
    return _seed(run_seed, _TERRAIN_PER_DIRECTION, epoch, direction_index)
  raise ValueError(f'Unknown terrain schedule {schedule!r}; allowed: '
                   f'{", ".join(TERRAIN_SCHEDULES)}.')


def evaluation_terrain_seed(run_seed: int, evaluation_index: int = 0) -> int:
  """Seed of an evaluation terrain, from a stream apart from training's.

  The trainer's per-epoch evaluation rollout should use index 0 at every
  epoch, so that "best distance" compares epochs on the same terrain; an
  evaluation script running K episodes uses indices 0 to K - 1.
  """
  return _seed(run_seed, _EVALUATION_TERRAIN,
               _index(evaluation_index, 'evaluation_index'))
