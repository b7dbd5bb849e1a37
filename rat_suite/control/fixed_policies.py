"""Fixed policies: baselines that run through the same dm_env environment.

A policy is a callable `policy(time_step) -> action`. These ignore the
observation, so a learned policy and its baseline differ only in the policy.

The pure Bezier gait (the paper's benchmark, dashed lines in Fig. 5). The
paper calls it Hyun's curve with fixed parameters; its authors ran it as the
12-D generator with every action at zero (their template curve: Hyun's x
coordinates at half stride k, heights 0.3k / 0.4k, stance depth 0.2k). We
define it the same way: the 'bezier' interface with the constant *template
action*, which is all zeros under the 'authors' convention (and the corner
of the box that gives the same parameters under 'table_ii', see
`pure_bezier_action`). So the benchmark runs through the very environment the
learned 12-D policy is trained in, with no extra interface. Rahme's 10-D
interface with a zero action is Hyun's own curve at L = k and an apex matched
to the template; it is that baseline's starting point, not the benchmark.
"""

import dm_env
from dm_env import specs
import numpy as np

from rat_suite.control import generators


class ConstantActionPolicy:
  """Returns the same action at every step."""

  def __init__(self, action_spec: specs.BoundedArray, action):
    action = np.asarray(action, dtype=np.float64)
    if action.shape != tuple(action_spec.shape):
      raise ValueError(
        f'Action has shape {action.shape}, the spec expects '
        f'{tuple(action_spec.shape)}.'
      )
    if not (
      np.all(np.isfinite(action))
      and np.all(action >= action_spec.minimum)
      and np.all(action <= action_spec.maximum)
    ):
      raise ValueError(
        f'Action {action.tolist()} is not finite and within '
        f'the spec bounds [{action_spec.minimum}, '
        f'{action_spec.maximum}].'
      )
    self._action = action
    self.action_spec = action_spec

  def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
    del time_step  # Open loop.
    return self._action.copy()  # A copy: callers may write into it.


class ZeroActionPolicy(ConstantActionPolicy):
  """The zero action: the template gait on 'bezier' ('authors' convention)."""

  def __init__(self, action_spec: specs.BoundedArray):
    super().__init__(action_spec, np.zeros(action_spec.shape))


def pure_bezier_action(convention: str = 'authors') -> np.ndarray:
  """The 12-D action that gives the authors' template curve.

  All zeros under 'authors'; under 'table_ii' the template's parameters are
  the ends (or, for a3, the middle) of Table II's ranges, so the action is
  (-1, -1, -1, 0, 1, 1, 1, 1, 1, 1, 1, -1). Independent of k.
  """
  mapping = generators.parameter_map(convention, k=1.0)
  action = generators.parameters_to_action(
    generators.template_parameters(1.0), mapping
  )
  return np.round(action, 12) + 0.0  # Exact integers; + 0.0 turns -0 into 0.


def pure_bezier_policy(
  action_spec: specs.BoundedArray, convention: str = 'authors'
) -> ConstantActionPolicy:
  """The pure Bezier benchmark policy for a 'bezier' environment."""
  if tuple(action_spec.shape) != (generators.ACTION_SIZE,):
    raise ValueError(
      f"The pure Bezier gait needs the 12-D 'bezier' interface; this "
      f"environment's action spec has shape {tuple(action_spec.shape)}."
    )
  return ConstantActionPolicy(action_spec, pure_bezier_action(convention))
