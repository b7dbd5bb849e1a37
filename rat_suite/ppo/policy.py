"""The actor-critic that PPO trains, and the policy that evaluation runs.

`TanhMeanPolicy` is SB3's `ActorCriticPolicy` (separate actor and critic
MLPs) with the two features of the authors' actor that SB3 lacks: a tanh on
the Gaussian's mean, and a std that stays at its initial value. A subclass
rather than a fork, so that SB3's PPO, saving and loading work unchanged.

`DeterministicPolicy` is what a checkpoint becomes for evaluation: VecNormalize's
state normalisation, then the actor's mean (no sampling), clipped to the
action box as SB3 clips actions before a step. The actor's layers run in
float64 in one written order (`common.fixed_order`), not through PyTorch,
whose float32 products and tanh pick kernels by the CPU's instruction set:
an evaluation gives the same bits on any machine. The input is the float32
state SB3 would have handed the network; the weights are the trained float32
values, exactly.
"""

from typing import Any, cast

from gymnasium import spaces
import numpy as np
from stable_baselines3.common import policies
from stable_baselines3.common import torch_layers
import torch
from torch import nn

from rat_suite.common import fixed_order


class TanhMeanPolicy(policies.ActorCriticPolicy):
  """SB3's actor-critic with a tanh on the mean and, optionally, a fixed std."""

  def __init__(
    self, *args, tanh_mean: bool = True, learn_std: bool = False, **kwargs
  ) -> None:
    # Read by `_build`, which the parent's __init__ calls.
    self.tanh_mean = tanh_mean
    self.learn_std = learn_std
    super().__init__(*args, **kwargs)

  def _build(self, lr_schedule) -> None:
    super()._build(lr_schedule)
    if self.tanh_mean:
      # The linear layer keeps SB3's small orthogonal init (gain 0.01), so the
      # first policy's mean is near tanh(0) = 0: the zero action, where ARS's
      # zero-initialised policy starts too.
      self.action_net = nn.Sequential(self.action_net, nn.Tanh())
    self.log_std.requires_grad_(self.learn_std)
    # Rebuilt over the trainable parameters only: a frozen std must not be
    # moved by Adam's weight decay or state, whatever the optimizer settings.
    # SB3 types the class as any Optimizer, whose base takes no lr; SB3's own
    # _build ignores the same.
    self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
      [p for p in self.parameters() if p.requires_grad],
      lr=lr_schedule(1),
      **self.optimizer_kwargs,
    )

  def _get_constructor_parameters(self) -> dict[str, Any]:
    data = super()._get_constructor_parameters()
    data.update(tanh_mean=self.tanh_mean, learn_std=self.learn_std)
    return data


class DeterministicPolicy:
  """states (n, d) -> actions (n, a): a trained PPO actor's mean action."""

  def __init__(
    self, policy: policies.ActorCriticPolicy, normalization: dict[str, Any]
  ) -> None:
    """Wraps a trained policy.

    Args:
      policy: The SB3 policy (`model.policy`).
      normalization: VecNormalize's state statistics and settings, as
        `rat_suite.ppo.checkpoint.normalization_of` returns them.
    """
    self._policy = policy
    self._layers = actor_layers(policy)
    self._norm_obs = bool(normalization['norm_obs'])
    self._mean = np.asarray(normalization['obs_mean'], dtype=np.float64)
    self._std = np.sqrt(
      np.asarray(normalization['obs_var'], np.float64)
      + float(normalization['epsilon'])
    )
    self._clip = float(normalization['clip_obs'])
    # The rat's actions are a box (`vec_env.RatVecEnv`).
    space = cast(spaces.Box, policy.action_space)
    self._low, self._high = space.low, space.high

  def normalize(self, states: np.ndarray) -> np.ndarray:
    """VecNormalize.normalize_obs: the state the policy was trained on."""
    # The VecEnv hands SB3 float32 states; normalising the same values keeps
    # evaluation's input identical to training's.
    states = np.asarray(states, dtype=np.float32)
    if not self._norm_obs:
      return states
    return np.clip((states - self._mean) / self._std, -self._clip, self._clip)

  def __call__(self, states: np.ndarray) -> np.ndarray:
    # SB3's predict casts the (float64) normalised state to float32.
    values = np.asarray(self.normalize(states), np.float32).astype(np.float64)
    for weight, bias, apply_tanh in self._layers:
      values = fixed_order.dense(values, weight, bias, apply_tanh)
    return np.clip(values, self._low, self._high)


def actor_layers(
  policy: policies.ActorCriticPolicy,
) -> list[tuple[np.ndarray, np.ndarray, bool]]:
  """The actor's mean as (weight, bias, tanh after it) layers, in order.

  SB3's actor is the policy branch of its MLP extractor, then `action_net`
  (here a Linear and, with `tanh_mean`, a Tanh): Linear and Tanh modules
  only, on the flattened state.

  Raises:
    ValueError: for any other module, which this evaluation cannot run.
  """
  if not isinstance(policy.features_extractor, torch_layers.FlattenExtractor):
    raise ValueError(
      'Only a FlattenExtractor actor can be evaluated, got '
      f'{type(policy.features_extractor).__name__}.'
    )
  action_net = policy.action_net
  modules = list(policy.mlp_extractor.policy_net) + (
    list(action_net) if isinstance(action_net, nn.Sequential) else [action_net]
  )
  layers: list[tuple[np.ndarray, np.ndarray, bool]] = []
  for module in modules:
    if isinstance(module, nn.Linear):
      with torch.no_grad():
        weight = module.weight.detach().cpu().numpy().astype(np.float64)
        bias = (
          module.bias.detach().cpu().numpy().astype(np.float64)
          if module.bias is not None
          else np.zeros(weight.shape[0])
        )
      layers.append((weight, bias, False))
    elif isinstance(module, nn.Tanh) and layers and not layers[-1][2]:
      weight, bias, _ = layers[-1]
      layers[-1] = (weight, bias, True)
    else:
      raise ValueError(
        f'The actor holds a {type(module).__name__}; only Linear layers, '
        'each followed by at most one Tanh, can be evaluated.'
      )
  if not layers:
    raise ValueError('The actor has no Linear layer.')
  return layers
