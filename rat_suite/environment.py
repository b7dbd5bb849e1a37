"""The composer environment `rat_suite.load` returns, with a lighter
observation updater for plain observables.

dm_control's `observation.Updater` plans, for every observable and every
control step, an update schedule for delays, update intervals and buffers,
and prunes it; it is general and, for the state's six observables, costs
about as much as the rest of a step together. When every enabled observable
is plain (buffer of 1, no delay, updated every physics step, no aggregator,
as the task's are unless a user changes them) an observation is simply each
observable's value after the step's last physics step. `Updater` gives
exactly that: the same values, dtypes and specs, each observable called at
the same physics steps as dm_control's updater calls it (so a corruptor that
draws noise draws the same numbers). An episode with any other observable,
or a nested structure of observables, keeps dm_control's updater.

One difference, where dm_control breaks its own spec: an observable that
declares an `array_spec` whose dtype differs from what it reads (float32
declared, float64 read) comes out of dm_control's updater in the dtype
read when it strips the singleton buffer dimension (as `rat_suite.load`
asks), and out of this one in the dtype declared, as the spec says. The
task's observables read what they declare, so both give the same there
(`tests/test_environment.py`, `tests/test_environment_values.py`).

`Environment` is `composer.Environment` with its updater factory
(`_make_observation_updater`, the class's own hook for that) choosing
between them: a standard dm_env environment in every other respect.
"""

from collections.abc import Mapping
from typing import Any

from dm_control import composer
from dm_control.composer.observation import updater as updater_lib
from dm_env import specs
import numpy as np


def _setting(observable, name: str, default: int):
  """An observable's setting as dm_control's updater reads it: unset (None
  or 0) is the default."""
  return getattr(observable, name) or default


def is_plain(observable) -> bool:
  """Whether an observable's value is simply its value after the step."""
  return (
    _setting(observable, 'buffer_size', updater_lib.DEFAULT_BUFFER_SIZE) == 1
    and _setting(observable, 'update_interval', 1) == 1
    and _setting(observable, 'delay', updater_lib.DEFAULT_DELAY) == 0
    and observable.aggregator is None
  )


def _shape_and_dtype(value) -> dict[str, Any]:
  array = np.asarray(value)
  return {'shape': array.shape, 'dtype': array.dtype}


class Updater:
  """dm_control's `Updater` interface: plain observables read directly, or,
  when some enabled observable is not plain at a reset, dm_control's own
  updater for that episode."""

  def __init__(
    self,
    observables: Mapping[str, Any],
    physics_steps_per_control_step: int,
    strip_singleton_buffer_dim: bool,
    pad_with_initial_value: bool,
  ) -> None:
    self._observables = observables
    self._substeps = physics_steps_per_control_step
    self._strip = strip_singleton_buffer_dim
    self._general = updater_lib.Updater(
      observables,
      physics_steps_per_control_step,
      strip_singleton_buffer_dim,
      pad_with_initial_value,
    )
    self._plain = True
    self._substep = 0
    self._enabled: dict[str, Any] = {}
    self._callables: list = []
    self._names: list[str] = []
    self._dtypes: list[np.dtype] = []
    self._values: list[np.ndarray] = []

  @property
  def plain(self) -> bool:
    """Whether this episode's observables are read directly."""
    return self._plain

  def reset(self, physics, random_state) -> None:
    """Binds the enabled observables to `physics` and reads them once."""
    self._enabled = {
      name: observable
      for name, observable in self._observables.items()
      if observable.enabled
    }
    self._plain = all(map(is_plain, self._enabled.values()))
    if not self._plain:
      self._general.reset(physics, random_state)
      return
    self._names = list(self._enabled)
    self._callables, self._dtypes = [], []
    for observable in self._enabled.values():
      call = observable.observation_callable(physics, random_state)
      spec = observable.array_spec
      if spec is None:
        # As dm_control's updater: one reading for the shape and dtype, then
        # the first value below (a corruptor that draws noise draws twice).
        with physics.suppress_physics_errors():
          spec = specs.Array(**_shape_and_dtype(call()))
      self._callables.append(call)
      self._dtypes.append(np.dtype(spec.dtype))
    self._values = [
      np.array(call(), dtype=dtype)
      for call, dtype in zip(self._callables, self._dtypes)
    ]
    self._substep = 0

  def observation_spec(self) -> dict[str, specs.Array]:
    if not self._plain:
      return self._general.observation_spec()
    if not self._callables:
      raise RuntimeError('`reset` must be called before `observation_spec`.')
    out = {}
    for name, value, dtype in zip(self._names, self._values, self._dtypes):
      spec = self._enabled[name].array_spec
      shape = value.shape if self._strip else (1,) + value.shape
      out[name] = (
        spec.replace(name=name, shape=shape)
        if spec is not None
        else specs.Array(shape=shape, dtype=dtype, name=name)
      )
    return out

  def prepare_for_next_control_step(self) -> None:
    if not self._plain:
      self._general.prepare_for_next_control_step()
      return
    self._substep = 0

  def update(self) -> None:
    """After a physics step. A buffer of one shows the control step's last
    physics step, so dm_control reads an observable only then (with one
    physics step a control step: at every step); so does this."""
    if not self._plain:
      self._general.update()
      return
    self._substep += 1
    if self._substep == self._substeps:
      self._values = [
        np.array(call(), dtype=dtype)
        for call, dtype in zip(self._callables, self._dtypes)
      ]

  def get_observation(self) -> dict[str, np.ndarray]:
    """Fresh arrays of the last values (a TimeStep must not change when the
    environment steps on)."""
    if not self._plain:
      return self._general.get_observation()
    if self._strip:
      return {
        name: value.copy() for name, value in zip(self._names, self._values)
      }
    return {
      name: value[None].copy() for name, value in zip(self._names, self._values)
    }


class Environment(composer.Environment):
  """`composer.Environment` with this module's `Updater`."""

  def _make_observation_updater(self):
    observables = self._task.observables
    if not isinstance(observables, Mapping):  # A nested structure.
      return super()._make_observation_updater()
    return Updater(
      observables,
      self._task.physics_steps_per_control_step,
      self._strip_singleton_obs_buffer_dim,
      self._delayed_observation_padding
      == composer.ObservationPadding.INITIAL_VALUE,
    )
