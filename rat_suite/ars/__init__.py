"""Numeric core of the ARS V2-t trainer (numpy only; no simulator here).

normalizer  running observation statistics (per-rollout batch + exact merge)
policy      Eq. 8 linear tanh policy and its allocation-free step function
update      the ARS update rule, direction sampling, perturbations
seeding     seeds derived from (run_seed, epoch, direction): worker-count free
checkpoint  atomic .npz checkpoints (the last and the best policy)
"""

from rat_suite.ars.checkpoint import (
    CheckpointError,
    CheckpointMismatchError,
    TrainerState,
    load_checkpoint,
    save_checkpoint,
)
from rat_suite.ars.normalizer import (
    DEFAULT_STD_FLOOR,
    ObservationStats,
    empty_stats,
    inverse_std,
    merge_all,
    merge_stats,
    normalization_arrays,
    normalize,
    stats_from_batch,
)
from rat_suite.ars.policy import LinearPolicy, init_theta, policy_action
from rat_suite.ars.seeding import (
    TERRAIN_SCHEDULES,
    direction_seed,
    evaluation_terrain_seed,
    terrain_seed,
)
from rat_suite.ars.update import (
    STEP_ALONG_CHOICES,
    UpdateResult,
    ars_update,
    direction,
    epoch_directions,
    perturbation,
    perturbed_theta,
    sample_directions,
    select_top_directions,
)

__all__ = [
    'CheckpointError',
    'CheckpointMismatchError',
    'DEFAULT_STD_FLOOR',
    'LinearPolicy',
    'ObservationStats',
    'STEP_ALONG_CHOICES',
    'TERRAIN_SCHEDULES',
    'TrainerState',
    'UpdateResult',
    'ars_update',
    'direction',
    'direction_seed',
    'empty_stats',
    'epoch_directions',
    'evaluation_terrain_seed',
    'init_theta',
    'inverse_std',
    'load_checkpoint',
    'merge_all',
    'merge_stats',
    'normalization_arrays',
    'normalize',
    'perturbation',
    'perturbed_theta',
    'policy_action',
    'sample_directions',
    'save_checkpoint',
    'select_top_directions',
    'stats_from_batch',
    'terrain_seed',
]
