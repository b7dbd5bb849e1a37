"""`rat_suite.environment`: its observation updater gives what dm_control's
gives, bit for bit, and steps aside where it does not apply."""

from dm_control import composer
from dm_control.composer.observation import observable
from dm_control.composer.variation import distributions
from dm_control.composer.variation import noises
import numpy as np
import pytest

import rat_suite
from rat_suite import _registry
from rat_suite import environment


def _pair(name='flat', prepare=None, **settings):
  """The same task in rat_suite's environment and in dm_control's own."""
  out = []
  for cls in (environment.Environment, composer.Environment):
    task = _registry.get_constructor(name)(controller='bezier', **settings)
    if prepare is not None:
      prepare(task)
    out.append(
      cls(
        task,
        random_state=4,
        strip_singleton_obs_buffer_dim=True,
        time_limit=float('inf'),
        legacy_step=False,
        recompile_mjcf_every_episode=False,
      )
    )
  return out


def _episode(env, steps=60):
  rng = np.random.default_rng(1)
  out = [env.reset()]
  for _ in range(steps):
    out.append(env.step(np.clip(rng.normal(0, 0.7, 12), -1, 1)))
  return out


def _assert_same(ours, theirs):
  assert ours.observation_spec() == theirs.observation_spec()
  for a, b in zip(_episode(ours), _episode(theirs)):
    assert a.step_type == b.step_type and a.reward == b.reward
    assert list(a.observation) == list(b.observation)
    for key in a.observation:
      assert a.observation[key].dtype == b.observation[key].dtype, key
      np.testing.assert_array_equal(
        a.observation[key], b.observation[key], err_msg=key
      )


def test_load_gives_the_environment_with_the_plain_updater():
  env = rat_suite.load('flat')
  env.reset()
  assert isinstance(env, environment.Environment)
  assert isinstance(env, composer.Environment)
  assert env._observation_updater.plain  # pylint: disable=protected-access


@pytest.mark.parametrize(
  'settings',
  [
    {},
    dict(include_phases=True),
    # Five physics steps a control step: observed after the last only.
    dict(control_timestep=0.01),
    dict(randomisation='sim2real'),
  ],
)
def test_observations_are_dm_controls_bit_for_bit(settings):
  _assert_same(*_pair('random', **settings))


def test_a_drawing_corruptor_draws_what_it_draws_under_dm_control():
  # dm_control reads an observable without a spec once more at reset (for
  # its shape): a corruptor that draws noise then draws the same numbers.
  def prepare(task):
    task.walker.observables.sensors_accelerometer.enabled = True
    task.walker.observables.sensors_accelerometer.corruptor = noises.Additive(
      distributions.Normal(scale=0.1)
    )
    task.task_observables['extra'] = observable.Generic(
      lambda physics: physics.data.qpos[:3].copy(),
      corruptor=noises.Additive(distributions.Normal(scale=0.1)),
    )
    task.task_observables['extra'].enabled = True

  ours, theirs = _pair('flat', prepare, control_timestep=0.006)
  _assert_same(ours, theirs)


def test_a_delayed_observable_keeps_dm_controls_updater():
  def prepare(task):
    gyro = task.walker.observables.sensors_gyro
    gyro.delay = 2
    gyro.buffer_size = 3

  ours, theirs = _pair('flat', prepare)
  ours.reset()
  assert not ours._observation_updater.plain  # pylint: disable=protected-access
  _assert_same(ours, theirs)


@pytest.mark.parametrize(
  'change, plain',
  [
    (dict(), True),
    (dict(buffer_size=1, delay=0, update_interval=1), True),
    (dict(buffer_size=2), False),
    (dict(delay=1), False),
    (dict(update_interval=2), False),
    (dict(aggregator='mean'), False),
  ],
)
def test_plain_means_buffer_one_no_delay_every_step_no_aggregator(
  change, plain
):
  feature = observable.Generic(lambda physics: 0.0)
  for name, value in change.items():
    setattr(feature, name, value)
  assert environment.is_plain(feature) == plain
