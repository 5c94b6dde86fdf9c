"""The coordinated latent residual actor (paper §3.2, eq. coord_policy): a shared trunk over everything
the policy observes, then a body head and a hand head that also see their own parts again.

    c    = trunk(s_b, s_h, s_task, s_ho, mu_b, mu_h, dz_{t-1})        [512, 256]
    dz_b = tanh(body_head(c, s_b, mu_b))                              [256, 128] -> 16
    dz_h = tanh(hand_head(c, s_h, mu_h, s_ho))                        [256, 128] -> 12

An rsl-rl MLPModel whose `mlp` is this network: the observation groups are concatenated and
normalized as for any MLPModel, each head reads the normalized columns of its groups, and the
Gaussian distribution (initial std 0.22) samples around the tanh mean. ONNX export works
as for an MLPModel, because the network takes the one normalized vector.

A mean on tanh's bound gets no gradient back through tanh (its slope is below 0.02 past |x| = 2.65),
so PPO cannot bring it back once it is there. With `mean_bound` set, the update also descends the
penalty  mean_bound_coef * 1/2 sum_j relu(|x_j| - mean_bound)^2  (per sample, averaged over the
batch) on the pre-tanh outputs x: a mean past the bound is pulled back to where tanh has a slope
again (tanh(2) = 0.964), and the forward pass is unchanged. Its gradient counts toward PPO's
max_grad_norm like the rest of the loss: from WalkGrab's shipped iteration 829 (a quarter of its body
means past 2), the actor's gradient norm was 212 with coef 1 against PPO's own 12 (docs/walkgrab.md),
so the clipped steps are the pull-back's until the means are back; a smaller coef shares them.

The penalty enters through the backward pass of the actor's output (`_PullBack`), so rsl-rl's PPO
update runs as it is; it acts where a loss is back-propagated through the actor in training mode,
never in a rollout (no gradients) or an export (eval).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn

from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP
from rsl_rl.utils import resolve_nn_activation

from coordex.utils.obs_layout import group_columns


class _PullBack(torch.autograd.Function):
  """Identity forward; backward adds the gradient of coef * 1/2 sum_j relu(|x_j| - bound)^2 (j the last
  dimension), averaged over all leading dimensions."""

  @staticmethod
  def forward(ctx, x: torch.Tensor, bound: float, coef: float) -> torch.Tensor:
    ctx.save_for_backward(x)
    ctx.bound, ctx.coef = bound, coef
    return x.view_as(x)

  @staticmethod
  def backward(ctx, grad: torch.Tensor):
    (x,) = ctx.saved_tensors
    rows = max(1, x.numel() // x.shape[-1])
    excess = (x.abs() - ctx.bound).clamp(min=0.0) * x.sign()
    return grad + (ctx.coef / rows) * excess, None, None


class CoordinatedNet(nn.Module):
  def __init__(self, obs_dim: int, body_columns: torch.Tensor, hand_columns: torch.Tensor, body_dim: int, hand_dim: int,
               trunk_dims: tuple[int, ...], head_dims: tuple[int, ...], activation: str,
               mean_bound: float | None = None, mean_bound_coef: float = 1.0):
    super().__init__()
    if not mean_bound_coef > 0.0 or (mean_bound is not None and not mean_bound > 0.0):
      raise ValueError(f"mean_bound={mean_bound}, mean_bound_coef={mean_bound_coef}: both must be > 0 "
                       "(mean_bound=None turns the pull-back off)")
    self.mean_bound = mean_bound
    self.mean_bound_coef = mean_bound_coef
    self.register_buffer("body_columns", body_columns)
    self.register_buffer("hand_columns", hand_columns)
    self.trunk = nn.Sequential(MLP(obs_dim, trunk_dims[-1], trunk_dims[:-1], activation), resolve_nn_activation(activation))
    self.body_head = MLP(trunk_dims[-1] + body_columns.numel(), body_dim, head_dims, activation)
    self.hand_head = MLP(trunk_dims[-1] + hand_columns.numel(), hand_dim, head_dims, activation)

  def forward(self, x: torch.Tensor) -> torch.Tensor:
    c = self.trunk(x)
    body = self.body_head(torch.cat([c, x[..., self.body_columns]], dim=-1))
    hand = self.hand_head(torch.cat([c, x[..., self.hand_columns]], dim=-1))
    pre = torch.cat([body, hand], dim=-1)
    if self.mean_bound is not None and self.training and torch.is_grad_enabled():
      pre = _PullBack.apply(pre, self.mean_bound, self.mean_bound_coef)
    return torch.tanh(pre)


class CoordinatedActor(MLPModel):
  def __init__(
    self,
    obs: TensorDict,
    obs_groups: dict[str, list[str]],
    obs_set: str,
    output_dim: int,
    body_dim: int = 16,
    body_groups: tuple[str, ...] | list[str] = ("body_prior", "body_prior_mean"),
    hand_groups: tuple[str, ...] | list[str] = ("hand_prior", "hand_prior_mean", "hand_object"),
    trunk_dims: tuple[int, ...] | list[int] = (512, 256),
    head_dims: tuple[int, ...] | list[int] = (256, 128),
    activation: str = "elu",
    obs_normalization: bool = True,
    distribution_cfg: dict | None = None,
    mean_bound: float | None = None,
    mean_bound_coef: float = 1.0,
  ) -> None:
    if not 0 < body_dim < output_dim:
      raise ValueError(f"body_dim={body_dim} must leave the hand part of the {output_dim} actions non-empty")
    if len(trunk_dims) < 2:
      raise ValueError(f"trunk_dims={list(trunk_dims)}: give at least two widths (hidden layers, then the trunk's output)")
    super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims=(1,), activation=activation,
                     obs_normalization=obs_normalization, distribution_cfg=distribution_cfg)
    if self.distribution is not None and self.distribution.input_dim != output_dim:
      # The heads output one value per action: a distribution that reads more (a std per action too) does not fit.
      raise ValueError(f"the coordinated actor outputs the {output_dim} action means; distribution "
                       f"{type(self.distribution).__name__} reads {self.distribution.input_dim}")
    groups = list(self.obs_groups)
    missing = [g for g in (*body_groups, *hand_groups) if g not in groups]
    if missing:
      raise ValueError(f"head groups {missing} are not among the {obs_set} observation groups {groups}")
    self.mlp = CoordinatedNet(self.obs_dim, group_columns(obs, groups, body_groups), group_columns(obs, groups, hand_groups),
                              body_dim, output_dim - body_dim, tuple(trunk_dims), tuple(head_dims), activation,
                              mean_bound, mean_bound_coef)
