"""The same bits on any machine: committed policies under other kernels.

Each case evaluates a committed checkpoint in a fresh process under a
setting that changes what numpy's BLAS, numpy's SIMD dispatch or PyTorch's
kernels would compute (OpenBLAS's kernel, numpy's instruction set, ATen's),
and asks for the same episode metrics, bit for bit (JSON floats round-trip
exactly). Before `rat_suite.common.fixed_order` an OpenBLAS kernel alone
moved theta after two epochs and turned test episodes into others.

docs/twin.md ("What repeats bit for bit") says what these settings cover and
what they cannot (another libm, another MuJoCo release).
"""

import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
ARS_CHECKPOINT = ROOT / 'results/paper/runs/ours/random/seed_0/checkpoint.npz'
PPO_CHECKPOINT = (
  ROOT / 'results/paper/runs/ppo_end/flat/seed_0/ppo_checkpoint.zip'
)

# numpy 2.x's names for its dispatched levels above the x86-64-v2 baseline;
# names a CPU lacks are ignored, so one string serves every machine.
NUMPY_BASELINE_ONLY = 'X86_V3,X86_V4,AVX512_ICL,AVX512_SPR'

SETTINGS = {
  'openblas_prescott': {'OPENBLAS_CORETYPE': 'Prescott'},
  'openblas_haswell': {'OPENBLAS_CORETYPE': 'Haswell'},
  'numpy_baseline_numba_generic': {
    'NPY_DISABLE_CPU_FEATURES': NUMPY_BASELINE_ONLY,
    'NUMBA_CPU_NAME': 'generic',
  },
}


def _evaluate(checkpoint: pathlib.Path, task: str, steps: int, env: dict):
  command = [
    sys.executable,
    '-m',
    'rat_suite.scripts.evaluate',
    f'--checkpoint={checkpoint}',
    f'--task={task}',
    '--episodes=2',
    f'--episode_steps={steps}',
    '--initial_joint_noise=0.05',
  ]
  process = subprocess.run(
    command,
    check=False,
    cwd=ROOT,
    env=dict(os.environ, MUJOCO_GL='egl', **env),
    capture_output=True,
    text=True,
    timeout=600,
  )
  assert process.returncode == 0, process.stderr[-2000:]
  # The JSON follows the table: from the first line that opens it.
  text = process.stdout
  return json.loads(text[text.index('\n{') + 1 :])


def _episodes(result) -> list:
  """The per-episode metrics of the JSON (not its settings block)."""
  return [task['episodes'] for task in result['tasks'].values()]


def test_an_ars_policy_gives_the_same_episodes_under_every_setting():
  results = {
    name: _episodes(_evaluate(ARS_CHECKPOINT, 'random', 1500, env))
    for name, env in SETTINGS.items()
  }
  first = next(iter(results.values()))
  assert first and all(first)
  for name, episodes in results.items():
    assert episodes == first, f'{name} differs from {next(iter(results))}'


def test_a_ppo_policy_gives_the_same_episodes_under_every_setting():
  pytest.importorskip('torch', reason='needs the ppo extra')
  settings = {
    'default': {},
    'prescott_aten_default': {
      'OPENBLAS_CORETYPE': 'Prescott',
      'ATEN_CPU_CAPABILITY': 'default',
      'NPY_DISABLE_CPU_FEATURES': NUMPY_BASELINE_ONLY,
    },
  }
  results = [
    _episodes(_evaluate(PPO_CHECKPOINT, 'flat', 600, env))
    for env in settings.values()
  ]
  assert results[0] and results[0] == results[1]
