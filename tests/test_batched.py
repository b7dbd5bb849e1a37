"""The batched environment reproduces the composer environment, bit for bit."""

from dm_control.composer.variation import distributions
import dm_env
import numpy as np
import pytest

import rat_suite
from rat_suite import batched
from rat_suite.ars import normalizer
from rat_suite.ars import policy
from rat_suite.tasks import layout
from rat_suite.tasks import step_rule

STEPS = 150


def _policy_inputs(size, action_size, scale, seed=0):
  rng = np.random.default_rng(seed)
  theta = rng.normal(0, scale, (size, action_size))
  stats = normalizer.stats_from_batch(rng.normal(0, 1, (50, size)))
  return theta, normalizer.normalization_arrays(stats)


def _composer_episode(env, theta, mean, inv_std, seed):
  """The policy run through the standard dm_env interface, one rat."""
  env.random_state.seed(seed)
  time_step = env.reset()
  steps = [time_step]
  while not time_step.last():
    state = rat_suite.flat_state(time_step.observation)
    time_step = env.step(policy.policy_action(theta, mean, inv_std, state))
    steps.append(time_step)
  return steps


@pytest.mark.parametrize(
  'task, controller, include_phases, extra, scale',
  [
    ('flat', 'bezier', False, {}, 0.2),
    ('flat', 'joint', True, {}, 0.2),
    ('random', 'bezier', False, dict(control_timestep=0.01), 0.2),
    ('random', 'foot_position', False, {}, 0.3),
    ('logs', 'rahme', False, {}, 0.2),
    # Ground higher than a torso's fall height: the one-call step stops for
    # the scene's ground height below the low rats, then records.
    ('hills', 'bezier', False, {}, 0.5),
    ('planks', 'bezier', False, dict(fall_rule='body_contact'), 0.5),
    # Randomised models and noisy sensors, drawn from each rat's stream.
    ('random', 'bezier', False, dict(randomisation='sim2real'), 0.2),
    # Servos that take a pulse every 3 steps and act 2 steps late.
    (
      'hills',
      'joint',
      False,
      dict(command_period_steps=3, latency_steps=2),
      0.3,
    ),
    # A latency drawn per episode: each rat its own.
    (
      'flat',
      'bezier',
      False,
      dict(latency_steps=distributions.Uniform(0, 6), max_latency_steps=6),
      0.2,
    ),
    # Large weights: a violent, contact-rich episode.
    ('flat', 'joint', False, dict(fall_rule='body_contact'), 5.0),
    # Every other task setting, off its default: reward weights and goal
    # direction, termination on a fall (rats then end apart, so the batch
    # steps subsets), the action filter, the Bezier readings.
    (
      'flat',
      'bezier',
      False,
      dict(
        goal_direction=(0.6, 0.8),
        reward_config=dict(
          velocity_weight=2.0, velocity_threshold=0.2, overspeed_penalty=0.5
        ),
      ),
      0.2,
    ),
    (
      'planks',
      'joint',
      False,
      dict(terminate_on_fall=True, fall_rule='body_contact'),
      5.0,
    ),
    (
      'flat',
      'bezier',
      False,
      dict(terminate_on_fall=True, max_tilt_deg=10.0),
      2.0,
    ),
    ('flat', 'rahme', False, dict(action_filter=0.7), 0.2),
    (
      'random',
      'bezier',
      False,
      dict(controller_config=dict(continuity='at_lift_off')),
      0.3,
    ),
    (
      'flat',
      'bezier',
      True,
      dict(
        controller_config=dict(
          convention='authors_clipped', continuity='at_lift_off'
        ),
        action_filter=0.7,
        settle_steps=5,
        initial_joint_noise=0.05,
      ),
      0.3,
    ),
  ],
)
def test_each_rat_matches_composer_environment(
  task, controller, include_phases, extra, scale
):
  kwargs = dict(
    controller=controller,
    include_phases=include_phases,
    episode_steps=STEPS,
    **extra,
  )
  env = rat_suite.load(task, **kwargs)
  seeds = [4, 9, 4]
  benv = batched.BatchedLocomotion(
    lambda: rat_suite.load(task, **kwargs), len(seeds)
  )
  size = layout.state_size(env.action_spec().shape[0], include_phases)
  theta, (mean, inv_std) = _policy_inputs(
    size, env.action_spec().shape[0], scale
  )
  thetas = np.repeat(theta[None], len(seeds), axis=0)
  time_step = benv.reset(seeds=seeds)
  batch_steps = [time_step]
  active = np.arange(len(seeds))
  for _ in range(STEPS):
    states = layout.flat_state(time_step.observation)
    actions = policy.policy_actions(
      thetas[active], mean[None], inv_std[None], states
    )
    time_step = benv.step(actions, active)
    batch_steps.append((active, time_step))
    keep = time_step.step_type != dm_env.StepType.LAST
    time_step = time_step._replace(
      observation={k: v[keep] for k, v in time_step.observation.items()}
    )
    active = active[keep]
    if not len(active):
      break
  for i, seed in enumerate(seeds):
    expected = _composer_episode(env, theta, mean, inv_std, seed)
    for name, value in expected[0].observation.items():
      np.testing.assert_array_equal(batch_steps[0].observation[name][i], value)
    for t, want in enumerate(expected[1:]):
      rats, got = batch_steps[t + 1]
      k = int(np.flatnonzero(rats == i)[0])
      assert got.step_type[k] == want.step_type
      assert got.reward[k] == want.reward
      assert got.discount[k] == want.discount
      for name, value in want.observation.items():
        np.testing.assert_array_equal(got.observation[name][k], value)
    assert benv.episode_steps_taken(i) == len(expected) - 1


@pytest.mark.parametrize('randomisation', ['off', 'sim2real'])
def test_rat_models_equal_the_composer_model_after_reset(randomisation):
  """Every model array a reset may change reaches the rat's model copy."""
  benv = batched.BatchedLocomotion(
    lambda: rat_suite.load('random', randomisation=randomisation), 2
  )
  benv.reset(seeds=[3, 8])
  template = benv._env  # pylint: disable=protected-access
  template.random_state.seed(8)
  template.reset()
  model, reference = benv._models[1], template.physics.model.ptr  # pylint: disable=protected-access
  for name in dir(reference):
    value = getattr(reference, name, None)
    if isinstance(value, np.ndarray):
      np.testing.assert_array_equal(getattr(model, name), value, err_msg=name)


def test_a_rat_is_the_same_in_any_batch():
  kwargs = dict(episode_steps=80)
  one = batched.BatchedLocomotion(lambda: rat_suite.load('random', **kwargs), 1)
  many = batched.BatchedLocomotion(
    lambda: rat_suite.load('random', **kwargs), 5
  )
  rng = np.random.default_rng(1)
  actions = rng.uniform(-1, 1, (80, 5, 12))
  one.reset(seeds=[7])
  many.reset(seeds=[1, 2, 7, 3, 4])
  for t in range(80):
    a = one.step(actions[t, 2:3])
    b = many.step(actions[t])
    for name in a.observation:
      np.testing.assert_array_equal(
        a.observation[name][0], b.observation[name][2]
      )
    assert a.reward[0] == b.reward[2]


def test_specs_have_a_batch_dimension_and_steps_match_them():
  benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 3)
  assert benv.action_spec().shape == (3, 12)
  spec = benv.observation_spec()
  assert [name for name in spec] == list(layout.STATE_OBSERVABLES)
  time_step = benv.reset()
  for name, array_spec in spec.items():
    assert time_step.observation[name].shape == array_spec.shape
  assert list(time_step.step_type) == [dm_env.StepType.FIRST] * 3
  time_step = benv.step(np.zeros((2, 12)), env_id=[0, 2])
  assert time_step.reward.shape == (2,)
  assert list(time_step.step_type) == [dm_env.StepType.MID] * 2


def test_episode_end_then_auto_reset():
  benv = batched.BatchedLocomotion(
    lambda: rat_suite.load('flat', episode_steps=3), 2
  )
  benv.reset()
  types = [benv.step(np.zeros((2, 12))).step_type[0] for _ in range(4)]
  assert types == [
    dm_env.StepType.MID,
    dm_env.StepType.MID,
    dm_env.StepType.LAST,
    dm_env.StepType.FIRST,
  ]


@pytest.mark.parametrize(
  'action, env_id, message',
  [
    (np.zeros((2, 11)), None, 'shape'),
    (np.full((2, 12), np.nan), None, 'non-finite'),
    (np.zeros((1, 12)), [5], 'env_id'),
    (np.zeros((2, 12)), [0, 0], 'env_id'),
  ],
)
def test_bad_input_is_named(action, env_id, message):
  benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 2)
  benv.reset()
  with pytest.raises(ValueError, match=message):
    benv.step(action, env_id)


def test_batch_size_must_be_positive():
  with pytest.raises(ValueError, match='batch_size'):
    batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 0)


def test_a_time_step_does_not_change_when_the_environment_steps_on():
  benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 2)
  first = benv.reset()
  second = benv.step(np.zeros((2, 12)))
  kept = {k: v.copy() for k, v in second.observation.items()}
  reward = second.reward.copy()
  for _ in range(3):
    benv.step(np.full((2, 12), 0.5))
  for name, value in kept.items():
    np.testing.assert_array_equal(second.observation[name], value)
  np.testing.assert_array_equal(second.reward, reward)
  later = benv.step(np.zeros((2, 12)))
  assert not np.array_equal(
    later.observation['rat/sensors_gyro'],
    second.observation['rat/sensors_gyro'],
  )
  del first


@pytest.mark.parametrize(
  'task, extra',
  [
    ('flat', {}),
    ('random', dict(controller='joint')),
    ('flat', dict(controller_config=dict(convention='authors_clipped'))),
    ('flat', dict(action_filter=0.7, controller='rahme')),
    ('planks', dict(fall_rule='body_contact')),
    ('random', dict(randomisation='sim2real')),
  ],
)
def test_every_setting_steps_through_the_one_rule(monkeypatch, task, extra):
  """One step path whatever the settings: each step of the batched
  environment, for every rat or a subset, is one call of each half of the
  task's step rule (the composer hooks make the same calls, batch of one)."""
  calls = []
  for name in ('before_physics', 'after_physics'):
    method = getattr(step_rule.StepRule, name)

    def counted(self, rows, *args, _name=name, _method=method):
      calls.append((_name, rows.tolist()))
      return _method(self, rows, *args)

    monkeypatch.setattr(step_rule.StepRule, name, counted)
  benv = batched.BatchedLocomotion(lambda: rat_suite.load(task, **extra), 2)
  benv.reset(seeds=[1, 2])
  size = benv.action_spec().shape[1]
  calls.clear()
  benv.step(np.zeros((2, size)))
  benv.step(np.zeros((1, size)), [1])
  assert calls == [
    ('before_physics', [0, 1]),
    ('after_physics', [0, 1]),
    ('before_physics', [1]),
    ('after_physics', [1]),
  ]


def test_rats_may_be_addressed_in_any_order():
  # MuJoCo's batch takes its simulations in order; the environment takes
  # env_id as given: rows of actions and of the TimeStep follow env_id.
  def run(order):
    benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 3)
    benv.reset(seeds=[1, 2, 3])
    actions = {0: np.full(12, 0.3), 2: np.full(12, -0.4)}
    out = None
    for _ in range(3):
      out = benv.step(np.stack([actions[i] for i in order]), order)
    return {
      i: (out.reward[k], layout.flat_state(out.observation)[k])
      for k, i in enumerate(order)
    }

  forward, backward = run([0, 2]), run([2, 0])
  for i in (0, 2):
    assert forward[i][0] == backward[i][0]
    np.testing.assert_array_equal(forward[i][1], backward[i][1])


def test_an_action_out_of_bounds_is_clipped_by_the_general_checks():
  # The one-call step leaves such an action to `validate_action`, which
  # clips a finite overshoot (and names a NaN: test_bad_input_is_named).
  def stepped(value):
    benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 2)
    benv.reset(seeds=[1, 2])
    benv.step(np.zeros((2, 12)))
    actions = np.zeros((2, 12))
    actions[1, 3] = value
    return benv.step(actions).observation

  over, at_bound = stepped(1.5), stepped(1.0)
  for name in over:
    np.testing.assert_array_equal(over[name], at_bound[name], err_msg=name)


def test_each_rat_keeps_its_own_terrain_for_the_fall_test():
  # The rats share one arena, which holds only the last reset's terrain:
  # each rat's ground must stay its own episode's (the review found the fall
  # test read the last reset's for every rat).
  benv = batched.BatchedLocomotion(lambda: rat_suite.load('random'), 2)
  benv.reset(seeds=[1, 2])
  single = rat_suite.load('random')
  points = [(x, y) for x in np.linspace(0.05, 1.0, 12) for y in (-0.1, 0.1)]
  grounds = []
  for seed in (1, 2):
    single.random_state.seed(seed)
    single.reset()
    grounds.append([single.task.arena.ground_height(x, y) for x, y in points])
  assert grounds[0] != grounds[1]
  for i in range(2):
    assert [benv.ground_height(i, x, y) for x, y in points] == grounds[i]


def test_an_observation_pickles_as_a_plain_dict():
  import pickle  # pylint: disable=g-import-not-at-top

  benv = batched.BatchedLocomotion(lambda: rat_suite.load('flat'), 2)
  benv.reset(seeds=[1, 2])
  observation = benv.step(np.zeros((2, 12))).observation
  copied = pickle.loads(pickle.dumps(observation))
  assert type(copied) is dict
  for name, value in observation.items():
    np.testing.assert_array_equal(copied[name], value)
  # Its entries are its own now: the flat state follows an edit of them.
  copied['prev_reward'][:] = 7.0
  np.testing.assert_array_equal(layout.flat_state(copied)[:, 12], 7.0)
