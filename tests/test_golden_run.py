"""The golden run: theta and the normaliser after two short epochs, pinned.

No change to the physics, the step rule or the trainer may move a committed
result unnoticed. Two epochs of ARS (4 directions, 600-step episodes, serial)
on 'flat' and on 'random' must give the committed theta and normaliser
statistics (`tests/fixtures/golden_run.npz`) bit for bit, and the committed
twin fingerprint. A change that must move them (a new twin) raises
`rat_suite.twin.TWIN_REVISION`, regenerates the file with

  python tests/test_golden_run.py

and says in its commit and in docs/twin.md why the results move.

The golden evaluation does the same for measuring: a committed policy's
test episode (the batched environment) and traced episode (the composer
environment) must give the committed metrics bit for bit, under the
committed `measure.MEASURE_REVISION`. A change that must move them raises
the revision (so that every cached measure is measured again) and
regenerates the file the same way.

CI runs this module under several BLAS kernels and SIMD levels (.ci/run):
the bits may not depend on the machine (docs/twin.md). They do depend on
the C maths library's variant, which MuJoCo itself calls: on a machine
whose library is not the committed results' one
(`maths_library.REFERENCE_FINGERPRINT`) the first test below fails and
names it, and the others fail with it.
"""

import json
import os
import pathlib
import sys

import numpy as np
import pytest

from rat_suite import evaluation
from rat_suite import training
from rat_suite import twin
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.common import maths_library
from rat_suite.common import seeding
from rat_suite.experiments import measure
from rat_suite.experiments import protocol as protocol_lib

GOLDEN = os.path.join(os.path.dirname(__file__), 'fixtures', 'golden_run.npz')
TASKS = ('flat', 'random')
ROOT = pathlib.Path(__file__).resolve().parent.parent
GOLDEN_POLICY = ROOT / 'results/paper/runs/ours/random/seed_0/checkpoint.npz'
# That run's test episodes on 'random' as the committed report measured them.
REPORT_CACHE = (
  ROOT / 'results/paper_report/cache/runs/ours/random/seed_0/test/random.json'
)


def _why(advice: str) -> str:
  """A bit-for-bit failure's message: the machine's maths library where it
  is not the committed one (then no code change is to blame), else
  `advice`."""
  return maths_library.mismatch_note() or advice


def test_this_machine_has_the_committed_results_maths_library():
  assert maths_library.fingerprint() == maths_library.REFERENCE_FINGERPRINT, (
    maths_library.mismatch_note()
  )


def golden_config(task: str):
  config = training.default_config('bezier', task)
  config.env.episode_steps = 600
  config.ars.num_epochs = 2
  config.ars.num_directions = 4
  config.ars.top_directions = 2
  config.backend = 'serial'
  config.seed = 7
  return config


def run_golden(task: str, workdir: str) -> checkpoint_lib.TrainerState:
  return training.train(golden_config(task), workdir, log=lambda _: None)


def _arrays(state: checkpoint_lib.TrainerState, task: str) -> dict:
  return {
    f'{task}_theta': state.theta,
    f'{task}_stats_count': np.asarray(state.stats.count, dtype=np.float64),
    f'{task}_stats_mean': state.stats.mean,
    f'{task}_stats_m2': state.stats.m2,
  }


# The golden bits are the compiled kernels' (what every run uses). With
# numba off (NUMBA_DISABLE_JIT=1, as mutation runs set it) the same rules in
# plain Python round differently in the last bits: theta moves by about 7e-12
# after two epochs, so the comparison is meaningless there.
_JIT_OFF = os.environ.get('NUMBA_DISABLE_JIT', '0') not in ('', '0')


@pytest.mark.skipif(_JIT_OFF, reason='the golden bits are the compiled kernels')
@pytest.mark.parametrize('task', TASKS)
def test_two_epochs_give_the_committed_theta_and_normaliser(task, tmp_path):
  golden = np.load(GOLDEN, allow_pickle=False)
  state = run_golden(task, str(tmp_path))
  assert state.epoch == 2
  assert state.twin_fingerprint == str(golden['twin_fingerprint']), (
    'The twin changed (rat_suite.twin): see this module doc.'
  )
  for name, value in _arrays(state, task).items():
    np.testing.assert_array_equal(
      value,
      golden[name],
      err_msg=_why(f'{name} moved: a change to what training computes.'),
    )


def golden_measures() -> str:
  """The committed policy's first test episode on 'random' (1000 steps,
  the protocols' start noise), measured both ways, as JSON."""
  policy = evaluation.from_checkpoint(str(GOLDEN_POLICY)).with_task_kwargs(
    dict(initial_joint_noise=0.05, episode_steps=1000)
  )
  (test,) = evaluation.evaluate(policy, 'random', episodes=1, seed=0)
  trace = measure.trace_episode(policy, 'random', seeding.test_seed(0, 0))
  return json.dumps(
    {'test': test.as_dict(), 'trace': trace.summary()}, sort_keys=True
  )


@pytest.mark.skipif(_JIT_OFF, reason='the golden bits are the compiled kernels')
def test_a_committed_policy_measures_as_committed():
  golden = np.load(GOLDEN, allow_pickle=False)
  assert int(golden['measure_revision']) == measure.MEASURE_REVISION, (
    'MEASURE_REVISION changed: regenerate the golden file (module doc).'
  )
  measured = json.loads(golden_measures())
  assert measured == json.loads(str(golden['measures_json'])), _why(
    'The measures moved: raise measure.MEASURE_REVISION (module doc).'
  )
  # The two environments run the same episode.
  assert measured['test']['fell'] == measured['trace']['fell']
  assert measured['test']['advance_distance'] == pytest.approx(
    measured['trace']['advance_distance'], abs=1e-9
  )


@pytest.mark.skipif(_JIT_OFF, reason='the golden bits are the compiled kernels')
def test_the_reports_cached_episodes_are_a_fresh_evaluation():
  # What a reader who evaluates the committed checkpoint gets: the report's
  # ten test episodes of 5000 steps, bit for bit (JSON floats round-trip).
  cached = json.loads(REPORT_CACHE.read_text())
  assert cached['key']['measure_revision'] == measure.MEASURE_REVISION
  protocol = protocol_lib.get('paper')
  policy = measure.protocol_policy(
    evaluation.from_checkpoint(str(GOLDEN_POLICY)), protocol
  )
  episodes = evaluation.evaluate(
    policy, 'random', protocol.test_episodes, protocol.evaluation_seed
  )
  fresh = json.loads(json.dumps([e.as_dict() for e in episodes]))
  assert fresh == cached['value'], _why(
    "The committed checkpoint's test episodes moved: see the module doc."
  )


def test_the_golden_file_is_this_twin_revision():
  golden = np.load(GOLDEN, allow_pickle=False)
  assert int(golden['twin_revision']) == twin.TWIN_REVISION


def _regenerate() -> None:
  import tempfile  # pylint: disable=g-import-not-at-top

  arrays = {}
  fingerprints = set()
  for task in TASKS:
    with tempfile.TemporaryDirectory() as workdir:
      state = run_golden(task, workdir)
    arrays.update(_arrays(state, task))
    fingerprints.add(state.twin_fingerprint)
  (fingerprint,) = fingerprints  # One twin for every terrain.
  np.savez(
    GOLDEN,
    twin_fingerprint=np.array(fingerprint),
    twin_revision=np.array(twin.TWIN_REVISION),
    measure_revision=np.array(measure.MEASURE_REVISION),
    measures_json=np.array(golden_measures()),
    **arrays,
  )
  print(f'wrote {GOLDEN} for {fingerprint}', file=sys.stderr)


if __name__ == '__main__':
  _regenerate()
