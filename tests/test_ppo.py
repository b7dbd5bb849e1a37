"""The PPO baselines: the SB3 VecEnv, training with resume, evaluation."""

import csv
import os
import pathlib
import subprocess
import sys

import dm_env
from dm_env import specs
import numpy as np
import pytest

# The PPO baselines are an optional extra: without it this file skips, and
# `pip install -e '.[test]' && python -m pytest -q` passes
# (tests/test_optional_extras.py checks it with the modules hidden).
PPO_EXTRA = "needs the 'ppo' extra: pip install -e '.[ppo]'"
for _module in ('torch', 'stable_baselines3', 'gymnasium'):
  pytest.importorskip(_module, reason=PPO_EXTRA)

from rat_suite import evaluation  # noqa: E402
from rat_suite import twin  # noqa: E402
from rat_suite.ppo import checkpoint as checkpoint_lib  # noqa: E402
from rat_suite.ppo import rat_env  # noqa: E402
from rat_suite.ppo import trainer  # noqa: E402
from rat_suite.ppo import vec_env  # noqa: E402
from rat_suite.tasks import layout  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _tiny_config(controller='joint', task='flat'):
  """A few thousand steps: 2 rats, 200-step episodes, 1000 steps an update."""
  config = rat_env.default_config(controller, task)
  config.env.episode_steps = 200
  config.env.batch_size = 2
  config.ppo.n_steps = 500
  config.ppo.batch_size = 1000
  config.ppo.n_epochs = 10
  config.ppo.total_steps = 2000
  return config


@pytest.mark.parametrize('controller', ['joint', 'foot_position'])
def test_wrapper_spaces_match_the_specs(controller):
  config = _tiny_config(controller)
  venv = rat_env.make_vec_env(config)
  env = venv.batched_env
  action_spec = env.action_spec()
  assert venv.num_envs == action_spec.shape[0] == 2
  assert venv.action_space.shape == action_spec.shape[1:] == (8,)
  np.testing.assert_array_equal(venv.action_space.low, -1.0)
  np.testing.assert_array_equal(venv.action_space.high, 1.0)
  # The flat Eq. 6 state: 8 previous actions + 15 sensor values.
  assert venv.observation_space.shape == (layout.state_size(8),) == (23,)
  observation = venv.reset()
  assert observation.shape == (2, 23) and observation.dtype == np.float32
  assert venv.observation_space.contains(observation[0])
  venv.close()


def test_wrapper_steps_match_the_dm_env():
  config = _tiny_config()
  config.env.episode_steps = 4
  venv = rat_env.make_vec_env(config)
  twin = rat_env.env_factory(config)()  # The same rats, driven directly.
  seeds = list(venv._seeds)  # pylint: disable=protected-access
  states = venv.reset()
  time_step = twin.reset(seeds=seeds)
  np.testing.assert_array_equal(
    states, layout.flat_state(time_step.observation).astype(np.float32)
  )
  rng = np.random.default_rng(0)
  for t in range(10):
    actions = rng.uniform(-1, 1, (2, 8))
    states, rewards, dones, infos = venv.step(actions.astype(np.float32))
    time_step = twin.step(actions.astype(np.float32).astype(np.float64))
    expected = layout.flat_state(time_step.observation).astype(np.float32)
    np.testing.assert_array_equal(rewards, time_step.reward.astype(np.float32))
    last = time_step.step_type == dm_env.StepType.LAST
    np.testing.assert_array_equal(dones, last)
    if not last.any():
      np.testing.assert_array_equal(states, expected)
      continue
    assert last.all() and (t + 1) % 4 == 0
    for i in range(2):
      np.testing.assert_array_equal(
        infos[i]['terminal_observation'], expected[i]
      )
      assert infos[i]['TimeLimit.truncated']  # The step limit, discount 1.
      assert infos[i]['episode']['l'] == 4
      assert infos[i]['episode']['advance_distance'] == pytest.approx(
        twin.episode_metrics(i).advance_distance
      )
    # The dm_env restarts on its next step, ignoring the action: the
    # wrapper's new first state is that FIRST step's.
    restart = twin.step(np.zeros((2, 8)))
    assert (restart.step_type == dm_env.StepType.FIRST).all()
    np.testing.assert_array_equal(
      states, layout.flat_state(restart.observation).astype(np.float32)
    )
  venv.close()
  twin.close()


class _FallingEnv(dm_env.Environment):
  """Two episodes of an EnvPool-style dm_env: rat 0 falls at step 2, rat 1
  reaches its step limit at step 3."""

  def __init__(self):
    self.t = np.zeros(2, dtype=int)

  def observation_spec(self):
    return {'x': specs.Array((2, 1), np.float64)}

  def action_spec(self):
    return specs.BoundedArray((2, 1), np.float64, -1.0, 1.0)

  def _time_step(self, ids, step_type, discount):
    return dm_env.TimeStep(
      np.asarray(step_type),
      np.ones(len(ids)),
      np.asarray(discount, float),
      {'x': self.t[ids, None].astype(float)},
    )

  def reset(self, env_id=None, seeds=None):
    ids = np.arange(2) if env_id is None else np.asarray(env_id)
    self.t[ids] = 0
    return self._time_step(
      ids, [dm_env.StepType.FIRST] * len(ids), np.ones(len(ids))
    )

  def step(self, action, env_id=None):
    self.t += 1
    fell, limit = self.t[0] == 2, self.t[1] == 3
    step_type = [
      dm_env.StepType.LAST if end else dm_env.StepType.MID
      for end in (fell, limit)
    ]
    return self._time_step(np.arange(2), step_type, [0.0 if fell else 1.0, 1.0])


def test_a_fall_is_terminal_and_a_step_limit_truncates():
  venv = vec_env.BatchedVecEnv(_FallingEnv(), lambda o: o['x'])
  venv.reset()
  _, _, dones, infos = venv.step(np.zeros((2, 1)))
  assert not dones.any()
  states, _, dones, infos = venv.step(np.zeros((2, 1)))
  assert dones.tolist() == [True, False]
  assert infos[0]['TimeLimit.truncated'] is False  # discount 0: a fall
  assert infos[0]['terminal_observation'].tolist() == [2.0]
  assert states[0].tolist() == [0.0]  # Reset at once.
  _, _, dones, infos = venv.step(np.zeros((2, 1)))
  assert dones.tolist() == [False, True]
  assert infos[1]['TimeLimit.truncated'] is True
  assert infos[1]['episode']['l'] == 3 and infos[1]['episode']['r'] == 3.0


def _rows(workdir):
  with open(os.path.join(workdir, trainer.PROGRESS_NAME), newline='') as f:
    return list(csv.DictReader(f))


def test_train_save_load_and_resume(tmp_path):
  config = _tiny_config()
  workdir = str(tmp_path / 'run')
  lines = []
  first = rat_env.train(
    config, workdir, log=lines.append, max_updates_this_call=1
  )
  assert (first.updates, first.total_steps) == (1, 1000)
  path = os.path.join(workdir, checkpoint_lib.CHECKPOINT_NAME)
  saved = checkpoint_lib.load(path)
  assert saved.meta['total_steps'] == 1000 and saved.meta['obs_size'] == 23
  # The twin it trained on (rat_suite.twin), and a resume on another refused.
  fingerprint = saved.meta['twin_fingerprint']
  assert fingerprint == twin.fingerprint_of_env(
    first.vec_normalize.venv.batched_env
  )
  with pytest.MonkeyPatch.context() as patch:
    patch.setattr(twin, 'TWIN_REVISION', twin.TWIN_REVISION + 1)
    with pytest.raises(
      checkpoint_lib.CheckpointError, match=f'trained on twin {fingerprint};'
    ):
      rat_env.train(config, workdir, log=lines.append)
  np.testing.assert_array_equal(
    saved.normalization['obs_mean'], first.vec_normalize.obs_rms.mean
  )
  weights = {k: v.clone() for k, v in first.model.policy.state_dict().items()}
  assert [r['total_steps'] for r in _rows(workdir)] == ['1000']
  assert lines[0].startswith('update    1/2 |') and '1000 steps' in lines[0]

  # The std stays the authors' 0.5: frozen, not trained.
  assert float(first.model.policy.log_std.exp().mean()) == pytest.approx(0.5)

  # Another config is refused; a longer budget is a resumable change.
  other = _tiny_config()
  other.ppo.learning_rate = 3e-4
  with pytest.raises(checkpoint_lib.CheckpointError, match='learning_rate'):
    rat_env.train(other, workdir, log=lines.append)
  resumed = rat_env.train(config, workdir, log=lines.append)
  assert any(line.startswith('Resuming') for line in lines)
  assert (resumed.updates, resumed.total_steps) == (2, 2000)
  # The checkpoint says where the run was resumed (not bit for bit).
  assert saved.meta['resumed_after_updates'] == []
  assert checkpoint_lib.load(path).meta['resumed_after_updates'] == [1]
  assert [r['total_steps'] for r in _rows(workdir)] == ['1000', '2000']
  # 500 steps a rat an update: at least 2 whole 200-step episodes each.
  assert all(int(r['episodes']) >= 4 for r in _rows(workdir))
  # The resumed model started from the saved weights and trained on.
  after = resumed.model.policy.state_dict()
  assert any(
    not np.array_equal(weights[k].numpy(), after[k].numpy()) for k in weights
  )
  # Done: a further call trains nothing.
  again = rat_env.train(config, workdir, log=lines.append)
  assert again.total_steps == 2000


def test_ppo_policy_evaluates_deterministically(tmp_path):
  config = _tiny_config('foot_position')
  config.ppo.total_steps = 1000
  workdir = str(tmp_path / 'run')
  result = rat_env.train(config, workdir, log=lambda line: None)
  path = os.path.join(workdir, checkpoint_lib.CHECKPOINT_NAME)
  policy = evaluation.from_checkpoint(path)
  assert isinstance(policy, evaluation.PpoPolicy)
  assert policy.controller == 'foot_position'
  assert 'batch_size' not in policy.task_kwargs
  # The same normalised state as training's VecNormalize.
  states = np.random.default_rng(1).normal(size=(3, 23)).astype(np.float32)
  np.testing.assert_allclose(
    policy.actor.normalize(states),
    result.vec_normalize.normalize_obs(states),
  )
  expected, _ = result.model.predict(
    result.vec_normalize.normalize_obs(states), deterministic=True
  )
  # The same actor as SB3's, in float64 and fixed order
  # (`ppo.policy.DeterministicPolicy`) against torch's float32: apart by
  # float32's rounding, no more.
  np.testing.assert_allclose(
    policy.actions(states, 8), expected, rtol=0, atol=1e-6
  )
  runs = [
    evaluation.evaluate(policy, task, episodes=2, episode_steps=60)
    for task in ('random', 'random')
  ]
  assert [e.as_dict() for e in runs[0]] == [e.as_dict() for e in runs[1]]
  assert [e.steps for e in runs[0]] == [60, 60]


def test_train_ppo_evaluate_and_plot_from_the_command_line(tmp_path):
  pytest.importorskip('matplotlib')  # In the 'test' extra.
  workdir = tmp_path / 'run'
  env = dict(os.environ, MUJOCO_GL='egl')

  def run(*args):
    return subprocess.run(
      [sys.executable, '-m', *args],
      cwd=ROOT,
      env=env,
      capture_output=True,
      text=True,
      timeout=300,
      check=False,
    )

  result = run(
    'rat_suite.scripts.train_ppo',
    '--config=configs/ppo_joint.py:flat',
    f'--workdir={workdir}',
    '--config.env.episode_steps=100',
    '--config.env.batch_size=2',
    '--config.ppo.n_steps=250',
    '--config.ppo.batch_size=500',
    '--config.ppo.n_epochs=2',
    '--config.ppo.total_steps=1000',
  )
  assert result.returncode == 0, result.stderr
  assert (
    'update    2/2 |' in result.stdout and 'ppo_checkpoint.zip' in result.stdout
  )
  result = run(
    'rat_suite.scripts.evaluate',
    f'--checkpoint={workdir}/ppo_checkpoint.zip',
    '--task=flat',
    '--episode_steps=20',
  )
  assert result.returncode == 0, result.stderr
  assert '(PPO, last)' in result.stdout
  output = tmp_path / 'curve.png'
  result = run(
    'rat_suite.scripts.plot_training',
    f'--workdirs={workdir}',
    f'--output={output}',
  )
  assert result.returncode == 0, result.stderr
  assert output.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
