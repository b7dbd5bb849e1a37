"""Evaluation by value: the episode loop over episodes that end at different
steps (a scripted batched env in the rat's place), the summary and table of
hand-made episodes, the policies a checkpoint or a name gives, and every
refusal's message.
"""

import json

import dm_env
import numpy as np
import pytest

import rat_suite
from rat_suite import evaluation
from rat_suite import metrics
from rat_suite import training
from rat_suite.ars import checkpoint as checkpoint_lib
from rat_suite.ars import normalizer
from rat_suite.control import fixed_policies
from rat_suite.tasks import layout


def _gait(scale):
  return metrics.GaitRealism(
    peak_joint_speed=1.0 * scale,
    peak_speed_ratio=0.5 * scale,
    peak_joint_speeds=(scale,),
    joint_speed_p99=0.25 * scale,
    dominant_frequency_hz=2.0 * scale,
    airborne_fraction=0.125 * scale,
    foot_slip_m=0.0625 * scale,
    foot_slip_per_foot=(scale,),
    mechanical_energy_j=4.0 * scale,
    mean_power_w=8.0 * scale,
    cost_of_transport=16.0 * scale,
  )


def _episode(advance, fell=False, duration=2.0, gait=None, steps=10):
  return metrics.EpisodeMetrics(
    advance_distance=advance,
    max_advance=advance + 0.5,
    max_lateral_offset=0.25 * advance,
    fell=fell,
    steps=steps,
    duration_s=duration,
    accelerometer_std=(advance, 2 * advance, 3 * advance),
    max_climb=0.125,
    gait=gait,
  )


def test_the_summary_of_three_episodes_by_hand():
  episodes = [
    _episode(1.0, gait=_gait(1.0)),
    _episode(2.0, fell=True, duration=0.0, gait=_gait(3.0)),
    _episode(3.0, fell=True),
  ]
  assert evaluation.summary(episodes) == {
    'episodes': 3,
    'advance_distance': 2.0,
    'max_advance': 2.5,
    'max_lateral_offset': 0.5,
    'falls': 2,
    'accelerometer_std': [2.0, 4.0, 6.0],
    'max_climb': 0.125,
    # 1 / 2, 0 (no duration), 3 / 2.
    'mean_forward_speed': 2.0 / 3.0,
    # Over the two episodes that have a gait.
    'gait': {
      'peak_joint_speed': 2.0,
      'peak_speed_ratio': 1.0,
      'joint_speed_p99': 0.5,
      'dominant_frequency_hz': 4.0,
      'airborne_fraction': 0.25,
      'foot_slip_m': 0.125,
      'mechanical_energy_j': 8.0,
      'mean_power_w': 16.0,
      'cost_of_transport': 32.0,
    },
  }
  summary = evaluation.summary(episodes)
  assert type(summary['falls']) is int
  assert all(type(v) is float for v in summary['accelerometer_std'])
  assert 'gait' not in evaluation.summary([_episode(1.0)])


def test_the_table_and_json_exactly():
  table = evaluation.format_table(
    [('ours 0', _episode(1.25)), ('zero 1', _episode(-0.5, fell=True))]
  )
  header = (
    'episode                  advance m max adv m lateral m  fell acc std x '
    'acc std y acc std z  steps'
  )
  assert table.split('\n') == [
    header,
    '-' * len(header),
    'ours 0                       1.250     1.750     0.312 False     1.250 '
    '    2.500     3.750     10',
    'zero 1                      -0.500     0.000    -0.125  True    -0.500 '
    '   -1.000    -1.500     10',
  ]
  assert evaluation.to_json({'b': [1, 2], 'a': 1}) == (
    '{\n  "a": 1,\n  "b": [\n    1,\n    2\n  ]\n}'
  )


def test_fixed_policies_and_their_refusals():
  zero = evaluation.fixed_policy(
    'zero', 'joint', {'gain': 2}, {'episode_steps': 5}
  )
  assert isinstance(zero, evaluation.ConstantPolicy)
  assert (zero.label, zero.controller, zero.action) == ('zero', 'joint', None)
  assert zero.controller_config == {'gain': 2}
  assert zero.task_kwargs == {'episode_steps': 5}
  np.testing.assert_array_equal(
    zero.actions(np.ones((2, 4)), 3), np.zeros((2, 3))
  )
  for convention in ('authors', 'table_ii'):
    bezier = evaluation.fixed_policy(
      'pure_bezier', controller_config={'convention': convention}
    )
    np.testing.assert_array_equal(
      bezier.action, fixed_policies.pure_bezier_action(convention)
    )
    assert bezier.controller == 'bezier' and bezier.label == 'pure_bezier'
  np.testing.assert_array_equal(
    evaluation.fixed_policy('pure_bezier').action,
    fixed_policies.pure_bezier_action('authors'),
  )
  # The given settings are copied, not shared.
  config = {'convention': 'authors'}
  policy = evaluation.fixed_policy('pure_bezier', 'bezier', config)
  config['convention'] = 'table_ii'
  assert policy.controller_config == {'convention': 'authors'}
  with pytest.raises(ValueError) as caught:
    evaluation.fixed_policy('walk')
  assert str(caught.value) == (
    "Unknown fixed policy 'walk'; allowed: pure_bezier, zero."
  )
  with pytest.raises(ValueError) as caught:
    evaluation.fixed_policy('pure_bezier', 'joint')
  assert str(caught.value) == (
    "The pure Bezier gait runs on the 'bezier' controller, got 'joint'."
  )


def test_a_constant_action_is_repeated_as_float64():
  policy = evaluation.ConstantPolicy('c', 'joint', {}, {}, action=[1, -2])
  actions = policy.actions(np.zeros((3, 5)), 2)
  assert actions.dtype == np.float64
  np.testing.assert_array_equal(actions, [[1.0, -2.0]] * 3)


def test_check_tasks_names_the_unknown_ones():
  evaluation.check_tasks(list(rat_suite.ALL))
  with pytest.raises(ValueError) as caught:
    evaluation.check_tasks(['flat', 'moon', 'mars'])
  assert str(caught.value) == (
    "Unknown task(s) ['moon', 'mars']; valid: flat, planks, hills, logs, "
    'random.'
  )


def _checkpoint(tmp_path, config=None, best_epoch=1):
  config = (
    training.default_config('bezier', 'flat') if config is None else config
  )
  size = 4
  stats = normalizer.ObservationStats(3.0, np.zeros(size), np.ones(size))
  best = normalizer.ObservationStats(5.0, np.ones(size), np.ones(size))
  state = checkpoint_lib.TrainerState(
    epoch=2,
    theta=np.full((size, 2), 1.0),
    stats=stats,
    best_theta=np.full((size, 2), 2.0),
    best_stats=best,
    best_distance=0.5 if best_epoch >= 0 else -np.inf,
    best_epoch=best_epoch,
    config_json=json.dumps(
      config if isinstance(config, dict) else config.to_dict()
    ),
  )
  path = str(tmp_path / 'checkpoint.npz')
  checkpoint_lib.save_checkpoint(path, state)
  return path


def test_a_checkpoints_policies_and_settings(tmp_path):
  config = training.default_config('bezier', 'flat')
  config.ars.std_floor = 0.03
  config.env.episode_steps = 77
  config.controller_config.convention = 'table_ii'
  path = _checkpoint(tmp_path, config)
  best = evaluation.from_checkpoint(path)
  assert isinstance(best, evaluation.LinearPolicy)
  assert best.label == f'{path} (best)'
  np.testing.assert_array_equal(best.theta, np.full((4, 2), 2.0))
  assert best.stats.count == 5.0
  assert best.std_floor == 0.03
  assert best.controller == 'bezier'
  assert best.controller_config['convention'] == 'table_ii'
  assert best.task_kwargs['episode_steps'] == 77
  assert 'arena_kwargs' not in best.task_kwargs
  assert 'batch_size' not in best.task_kwargs
  last = evaluation.from_checkpoint(path, 'last')
  assert last.label == f'{path} (last)'
  np.testing.assert_array_equal(last.theta, np.full((4, 2), 1.0))
  assert last.stats.count == 3.0
  # Before any evaluation, 'best' is the last policy.
  fresh = _checkpoint(tmp_path, config, best_epoch=-1)
  np.testing.assert_array_equal(
    evaluation.from_checkpoint(fresh).theta, np.full((4, 2), 1.0)
  )
  with pytest.raises(ValueError) as caught:
    evaluation.from_checkpoint(path, 'worst')
  assert str(caught.value) == "which must be 'best' or 'last', got 'worst'."


def test_a_checkpoint_without_a_usable_config_is_named(tmp_path):
  path = _checkpoint(tmp_path, {'seed': 1})
  with pytest.raises(checkpoint_lib.CheckpointError) as caught:
    evaluation.from_checkpoint(path)
  message = str(caught.value)
  assert message.startswith(f'{path} holds no usable training config (')
  assert 'KeyError("\'env\'")' in message and message.endswith(').')


def test_chosen_policy_takes_exactly_one(tmp_path):
  path = _checkpoint(tmp_path)
  for checkpoint, fixed in ((None, None), ('', None), (path, 'zero')):
    with pytest.raises(ValueError) as caught:
      evaluation.chosen_policy(checkpoint, fixed)
    assert str(caught.value) == 'Give exactly one of --checkpoint or --policy.'
  chosen = evaluation.chosen_policy(path, None, which='last')
  assert chosen.label == f'{path} (last)'
  zero = evaluation.chosen_policy('', 'zero', controller='joint')
  assert (zero.label, zero.controller) == ('zero', 'joint')
  assert evaluation.chosen_policy(None, 'pure_bezier').label == 'pure_bezier'


# The episode loop, on a scripted batched env in the rat's place.

LENGTHS = [3, 1, 4]


class _ScriptedEnv:
  """Rat i's state at step t is 10 i + t; it ends after LENGTHS[i] steps.
  Its metrics: the sum of the actions it got, and its step count."""

  def __init__(self, factory):
    self.factory = factory
    self.t = np.zeros(factory.batch_size, dtype=int)
    self.got = np.zeros(factory.batch_size)
    self.calls = []
    self.closed = False
    _ScriptedEnv.last = self

  def _obs(self, ids):
    return {'x': np.array([[10.0 * i + self.t[i]] for i in ids])}

  def reset(self, seeds):
    self.calls.append(('reset', list(seeds)))
    return dm_env.TimeStep(
      np.zeros(len(seeds), dtype=int), None, None, self._obs(range(len(seeds)))
    )

  def action_spec(self):
    return dm_env.specs.Array((self.factory.batch_size, 2), np.float64)

  def step(self, actions, active):
    self.calls.append(('step', list(active)))
    assert actions.shape == (len(active), 2)
    for k, i in enumerate(active):
      assert self.t[i] < LENGTHS[i], 'stepped after its end'
      self.got[i] += actions[k, 0]
      self.t[i] += 1
    done = [self.t[i] == LENGTHS[i] for i in active]
    return dm_env.TimeStep(
      np.where(done, 2, 1), np.zeros(len(active)), None, self._obs(active)
    )

  def episode_metrics(self, i):
    return _episode(float(self.got[i]), steps=int(self.t[i]))

  def gait_realism(self, i):
    return _gait(float(i + 1))

  def close(self):
    self.closed = True


class _Doubling:
  """Actions (2 x, -x) of the flat state x: each rat's own row."""

  label = 'doubling'
  controller = 'bezier'
  controller_config = {'convention': 'authors'}  # noqa: RUF012
  task_kwargs = {'include_phases': True, 'episode_steps': 9}  # noqa: RUF012

  def actions(self, states, action_size):
    assert action_size == 2
    return np.concatenate([2 * states, -states], axis=1)


def test_the_episode_loop_over_episodes_that_end_apart(monkeypatch):
  factories = []

  def factory(**kwargs):
    factories.append(kwargs)
    return lambda: _ScriptedEnv(type('F', (), kwargs))

  flat_calls = []

  def flat_state(observation, include_phases):
    flat_calls.append(include_phases)
    return np.asarray(observation['x'])

  monkeypatch.setattr(training, 'RatEnvFactory', factory)
  monkeypatch.setattr(layout, 'flat_state', flat_state)
  results = evaluation.evaluate(
    _Doubling(), 'hills', episodes=3, seed=4, episode_steps=12
  )
  assert factories == [
    dict(
      task='hills',
      controller='bezier',
      controller_config={'convention': 'authors'},
      task_kwargs={'include_phases': True, 'episode_steps': 12},
      batch_size=3,
      record_gait=True,
    )
  ]
  env = _ScriptedEnv.last
  assert env.closed
  from rat_suite.common import seeding  # pylint: disable=g-import-not-at-top

  assert env.calls == [
    ('reset', [seeding.test_seed(4, i) for i in range(3)]),
    ('step', [0, 1, 2]),
    ('step', [0, 2]),
    ('step', [0, 2]),
    ('step', [2]),
  ]
  assert flat_calls == [True] * 4
  # Rat i got 2 (10 i + t) at steps t = 0 .. LENGTHS[i] - 1.
  assert [r.advance_distance for r in results] == [6.0, 20.0, 172.0]
  assert [r.steps for r in results] == LENGTHS
  assert [r.gait.peak_joint_speed for r in results] == [1.0, 2.0, 3.0]
  # The policy's own episode length when none is given.
  evaluation.evaluate(_Doubling(), 'flat', episodes=3)
  assert factories[-1]['task_kwargs'] == {
    'include_phases': True,
    'episode_steps': 9,
  }


@pytest.mark.parametrize('episodes', [0, -1])
def test_evaluate_needs_an_episode(episodes):
  with pytest.raises(ValueError) as caught:
    evaluation.evaluate(_Doubling(), 'flat', episodes=episodes)
  assert str(caught.value) == f'episodes must be >= 1, got {episodes}.'


def test_a_dm_env_policy_is_a_batch_of_one(monkeypatch):
  seen = []

  def flat_state(observation, include_phases):
    seen.append(include_phases)
    return np.asarray(observation['x'], dtype=np.float64)

  monkeypatch.setattr(layout, 'flat_state', flat_state)
  act = evaluation.dm_env_policy(
    _Doubling(), dm_env.specs.Array((2,), np.float64)
  )
  action = act(dm_env.restart({'x': np.array([1.5])}))
  np.testing.assert_array_equal(action, [3.0, -1.5])
  assert seen == [True]
  zero = evaluation.fixed_policy('zero')
  act = evaluation.dm_env_policy(zero, dm_env.specs.Array((5,), np.float64))
  np.testing.assert_array_equal(
    act(dm_env.restart({'x': np.array([1.5])})), np.zeros(5)
  )
  assert seen == [True, False]


def test_the_summary_averages_each_axis_over_episodes():
  # Two episodes, so a mean over the wrong axis has the wrong length.
  summary = evaluation.summary([_episode(1.0), _episode(3.0)])
  assert summary['accelerometer_std'] == [2.0, 4.0, 6.0]


def test_chosen_policy_takes_the_best_policy_by_default(tmp_path):
  path = _checkpoint(tmp_path)
  chosen = evaluation.chosen_policy(path, None)
  assert chosen.label == f'{path} (best)'
  np.testing.assert_array_equal(chosen.theta, np.full((4, 2), 2.0))


def test_evaluate_runs_test_episode_0_of_seed_0_by_default(monkeypatch):
  factories = []

  def factory(**kwargs):
    factories.append(kwargs)
    return lambda: _ScriptedEnv(type('F', (), kwargs))

  monkeypatch.setattr(training, 'RatEnvFactory', factory)
  monkeypatch.setattr(
    layout, 'flat_state', lambda observation, _: observation['x']
  )
  results = evaluation.evaluate(_Doubling(), 'flat')
  from rat_suite.common import seeding  # pylint: disable=g-import-not-at-top

  assert factories[-1]['batch_size'] == 1
  assert _ScriptedEnv.last.calls[0] == ('reset', [seeding.test_seed(0, 0)])
  assert [r.advance_distance for r in results] == [6.0]  # 2 (0 + 1 + 2).


class _LinearOnStates:
  """Like a trained policy: it needs states of its own size."""

  label = 'sized'
  controller = 'bezier'
  controller_config = {}  # noqa: RUF012
  task_kwargs = {}  # noqa: RUF012

  def actions(self, states, action_size):
    assert action_size == 2
    return np.repeat(states.sum(axis=1, keepdims=True), 2, axis=1)


def test_no_phases_in_the_state_unless_the_task_asks(monkeypatch):
  seen = []

  def flat_state(observation, include_phases):
    seen.append(include_phases)
    return np.asarray(observation['x'])

  monkeypatch.setattr(
    training,
    'RatEnvFactory',
    lambda **kwargs: lambda: _ScriptedEnv(type('F', (), kwargs)),
  )
  monkeypatch.setattr(layout, 'flat_state', flat_state)
  evaluation.evaluate(_LinearOnStates(), 'flat', episodes=2)
  assert seen == [False] * 3  # LENGTHS[:2] = 3, 1: three steps.
  act = evaluation.dm_env_policy(
    _LinearOnStates(), dm_env.specs.Array((2,), np.float64)
  )
  act(dm_env.restart({'x': np.array([1.0])}))
  assert seen[-1] is False


class _FakePpoCheckpoint:
  def __init__(self, config):
    self.config = config


def _ppo_file(tmp_path):
  """A file that `ppo.checkpoint.is_checkpoint` takes for a PPO checkpoint."""
  import zipfile  # pylint: disable=g-import-not-at-top

  from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top

  path = str(tmp_path / 'ppo.zip')
  with zipfile.ZipFile(path, 'w') as archive:
    archive.writestr(ppo_checkpoint._META, '{}')  # pylint: disable=protected-access
  assert ppo_checkpoint.is_checkpoint(path)
  return path


def test_a_ppo_checkpoints_policy_and_settings(tmp_path, monkeypatch):
  pytest.importorskip('stable_baselines3', reason='needs the [ppo] extra')
  from rat_suite.ppo import trainer as ppo_trainer  # pylint: disable=g-import-not-at-top

  config = training.default_config('joint', 'flat').to_dict()
  config['env']['episode_steps'] = 55
  config['controller_config'] = {'gain': 0.5}
  loaded = []

  def load_policy(path):
    loaded.append(path)
    return (lambda states: 3.0 * states[:, :2]), _FakePpoCheckpoint(config)

  monkeypatch.setattr(ppo_trainer, 'load_policy', load_policy)
  path = _ppo_file(tmp_path)
  for which in ('best', 'last'):  # A PPO run keeps its last policy only.
    policy = evaluation.from_checkpoint(path, which)
    assert isinstance(policy, evaluation.PpoPolicy)
    assert policy.label == f'{path} (PPO, last)'
    assert policy.controller == 'joint'
    assert policy.controller_config == {'gain': 0.5}
    assert policy.task_kwargs['episode_steps'] == 55
    assert 'arena_kwargs' not in policy.task_kwargs
    np.testing.assert_array_equal(
      policy.actions(np.array([[1.0, 2.0, 7.0]]), 8), [[3.0, 6.0]]
    )
  assert loaded == [path, path]
  with pytest.raises(ValueError) as caught:
    evaluation.from_checkpoint(path, 'worst')
  assert str(caught.value) == "which must be 'best' or 'last', got 'worst'."


def test_a_ppo_checkpoint_without_a_usable_config_is_named(
  tmp_path, monkeypatch
):
  pytest.importorskip('stable_baselines3', reason='needs the [ppo] extra')
  from rat_suite.ppo import checkpoint as ppo_checkpoint  # pylint: disable=g-import-not-at-top
  from rat_suite.ppo import trainer as ppo_trainer  # pylint: disable=g-import-not-at-top

  monkeypatch.setattr(
    ppo_trainer,
    'load_policy',
    lambda path: (None, _FakePpoCheckpoint({'seed': 1})),
  )
  path = _ppo_file(tmp_path)
  with pytest.raises(ppo_checkpoint.CheckpointError) as caught:
    evaluation.from_ppo_checkpoint(path)
  message = str(caught.value)
  assert message.startswith(f'{path} holds no usable training config (')
  assert 'KeyError("\'env\'")' in message and message.endswith(').')


class _FakeLoad:
  """`rat_suite.load` in the viewer's place: records its calls."""

  def __init__(self):
    self.calls = []

  def __call__(self, task, **kwargs):
    self.calls.append((task, kwargs))
    size = 8 if kwargs.get('controller') == 'joint' else 12
    return type(
      'Env',
      (),
      {'action_spec': lambda self: dm_env.specs.Array((size,), np.float64)},
    )()


def test_the_viewers_environment_and_policy(tmp_path, monkeypatch):
  fake = _FakeLoad()
  monkeypatch.setattr(rat_suite, 'load', fake)
  monkeypatch.setattr(
    layout,
    'flat_state',
    lambda observation, include_phases: np.asarray(observation['x']),
  )
  # Its own sliders: no policy, the chosen controller.
  loader, agent = evaluation.viewer_inputs('hills', 'joint', 'none', None, 3)
  assert agent is None
  loader()
  assert fake.calls == [('hills', {'controller': 'joint', 'seed': 3})]
  # The zero action, sized by the environment's action spec.
  loader, agent = evaluation.viewer_inputs('logs', 'joint', 'zero', None, 4)
  np.testing.assert_array_equal(
    agent(dm_env.restart({'x': np.zeros(3)})), np.zeros(8)
  )
  fake.calls.clear()
  loader()
  assert fake.calls == [
    ('logs', {'controller': 'joint', 'controller_config': None, 'seed': 4})
  ]
  # A checkpoint overrides --policy and --controller: the training run's
  # controller, its settings and its best policy.
  config = training.default_config('bezier', 'flat')
  config.controller_config.convention = 'table_ii'
  config.env.episode_steps = 66
  path = _checkpoint(tmp_path, config)
  fake.calls.clear()
  loader, agent = evaluation.viewer_inputs('flat', 'joint', 'zero', path, 5)
  loader()
  task, kwargs = fake.calls[-1]
  assert task == 'flat'
  assert kwargs['controller'] == 'bezier'
  assert kwargs['controller_config']['convention'] == 'table_ii'
  assert (kwargs['seed'], kwargs['episode_steps']) == (5, 66)
  best = evaluation.from_checkpoint(path)
  state = np.array([0.5, -1.0, 2.0, 0.25])
  np.testing.assert_array_equal(
    agent(dm_env.restart({'x': state})), best.actions(state[None], 2)[0]
  )
