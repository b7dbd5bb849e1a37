"""The plain-observable updater against dm_control's own, on a scripted
physics (no rat): specs with their names, with and without the singleton
buffer dimension, bounded specs kept, values read on the control step's
last physics step only, fresh arrays, and the order of calls it refuses."""

import contextlib

from dm_control.composer.observation import observable
from dm_control.composer.observation import updater as updater_lib
from dm_env import specs
import numpy as np
import pytest

from rat_suite import environment


class _Physics:
  """Counts physics steps; observables read the count."""

  def __init__(self):
    self.t = 0

  @contextlib.contextmanager
  def suppress_physics_errors(self):
    yield


class _Bounded(observable.Generic):
  """An observable that declares its spec (as MJCFFeature's may)."""

  @property
  def array_spec(self):
    return specs.BoundedArray((2,), np.float32, -9.0, 9.0, 'raw')


def _observables():
  out = {
    'count': observable.Generic(lambda p: np.array([p.t * 1.5])),
    # Read as float64, declared float32: the spec's dtype wins.
    'pair': _Bounded(lambda p: np.array([p.t, -p.t], np.float64)),
    'off': observable.Generic(lambda p: np.zeros(4)),
    'scalar': observable.Generic(lambda p: np.int64(p.t)),
  }
  for name, item in out.items():
    item.enabled = name != 'off'
  return out


def _both(strip, substeps=3):
  physics = _Physics()
  ours = environment.Updater(_observables(), substeps, strip, False)
  theirs = updater_lib.Updater(_observables(), substeps, strip, False)
  for updater in (ours, theirs):
    updater.reset(physics, np.random.RandomState(0))
  return physics, ours, theirs


@pytest.mark.parametrize('strip', [True, False])
def test_specs_with_their_names_as_dm_controls(strip):
  _, ours, theirs = _both(strip)
  assert ours.plain
  got, want = ours.observation_spec(), theirs.observation_spec()
  assert list(got) == list(want) == ['count', 'pair', 'scalar']
  for name in want:
    # dm_env's spec equality ignores the name: compare it too.
    assert got[name] == want[name], name
    assert type(got[name]) is type(want[name]), name
    assert (got[name].name, got[name].shape, got[name].dtype) == (
      want[name].name,
      want[name].shape,
      want[name].dtype,
    )
  lead = () if strip else (1,)
  assert got['count'] == specs.Array(lead + (1,), np.float64, 'count')
  assert got['count'].name == 'count'
  assert got['pair'].name == 'pair' and got['pair'].shape == lead + (2,)
  assert (got['pair'].minimum, got['pair'].maximum) == (-9.0, 9.0)
  assert got['pair'].dtype == np.float32
  assert got['scalar'].shape == lead and got['scalar'].dtype == np.int64


@pytest.mark.parametrize('strip', [True, False])
def test_values_of_three_control_steps_of_three_physics_steps(strip):
  physics, ours, theirs = _both(strip)
  seen = []
  for _ in range(3):
    for updater in (ours, theirs):
      updater.prepare_for_next_control_step()
    for _ in range(3):
      physics.t += 1
      for updater in (ours, theirs):
        updater.update()
      got, want = ours.get_observation(), theirs.get_observation()
      # The spec's dtype; dm_control's updater gives the dtype read when
      # it strips the buffer dimension (rat_suite.environment's docstring).
      assert got['pair'].dtype == np.float32
      assert want['pair'].dtype == (np.float64 if strip else np.float32)
      for name in want:
        if name != 'pair':
          assert got[name].dtype == want[name].dtype, name
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
      seen.append(float(np.ravel(got['count'])[0]))
  # Read after the 3rd, 6th and 9th physics step only.
  assert seen == [0.0, 0.0, 4.5, 4.5, 4.5, 9.0, 9.0, 9.0, 13.5]
  first = ours.get_observation()
  first['count'][...] = -1.0  # A fresh array: the updater keeps its own.
  np.testing.assert_array_equal(
    ours.get_observation()['count'], np.full(first['count'].shape, 13.5)
  )


def test_the_spec_needs_a_reset_first():
  ours = environment.Updater(_observables(), 1, True, False)
  with pytest.raises(RuntimeError) as caught:
    ours.observation_spec()
  assert str(caught.value) == (
    '`reset` must be called before `observation_spec`.'
  )
