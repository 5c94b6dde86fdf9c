"""The PULSE-style latent student: encoder q(z | goal, proprioception), learned prior p(z | proprioception)
and decoder D(proprioception, z) -> joint actions (paper App. A.3).

An rsl-rl model (built by `class_name`, called like MLPModel): its observation set lists the goal
groups and then the proprioceptive ones; `prior_obs_groups` names the proprioceptive groups, which
feed the prior and the decoder. One empirical normalizer covers the whole input; the prior and the
decoder read its proprioceptive columns, so a prior artifact carries exactly the statistics its
inputs were normalized with.

- `forward(obs)` (what the rollouts and rsl-rl call): decode the encoder mean, or an encoder sample
  with `stochastic_output=True`.
- `distill(obs)`: encoder and prior Gaussians and the action decoded from a reparameterized encoder
  sample, for the distillation loss.
- `prior_action(obs, residual)`: decode prior mean + residual, the frozen interface of later tasks.

Both Gaussians are diagonal, with log-variances clamped to `logvar_range` (PULSE's [-5, 2]).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torch import nn

from rsl_rl.modules import MLP, EmpiricalNormalization

from coordex.utils.obs_layout import group_columns


@dataclass
class LatentOutput:
  """What one distillation forward gives: both Gaussians and the decoded action."""

  action: torch.Tensor
  mu_q: torch.Tensor
  logvar_q: torch.Tensor
  mu_p: torch.Tensor
  logvar_p: torch.Tensor

  def kl(self) -> torch.Tensor:
    """(N,) KL(q || p) of the two diagonal Gaussians, summed over latent dimensions."""
    var_q, var_p = self.logvar_q.exp(), self.logvar_p.exp()
    return 0.5 * torch.sum(self.logvar_p - self.logvar_q + (var_q + (self.mu_q - self.mu_p) ** 2) / var_p - 1.0, dim=-1)


class LatentVae(nn.Module):
  is_recurrent: bool = False

  def __init__(
    self,
    obs: TensorDict,
    obs_groups: dict[str, list[str]],
    obs_set: str,
    output_dim: int,
    latent_dim: int = 16,
    prior_obs_groups: tuple[str, ...] | list[str] = ("prior",),
    hidden_dims: tuple[int, ...] | list[int] = (512, 256, 128),
    activation: str = "elu",
    obs_normalization: bool = True,
    logvar_range: tuple[float, float] | list[float] = (-5.0, 2.0),
  ) -> None:
    super().__init__()
    self.obs_groups = list(obs_groups[obs_set])
    missing = [g for g in prior_obs_groups if g not in self.obs_groups]
    if missing:
      raise ValueError(f"prior_obs_groups {missing} must be among the student's observation groups {self.obs_groups}")
    for g in self.obs_groups:
      if obs[g].dim() != 2:
        raise ValueError(f"observation group {g!r} must be flat (N, D), got shape {tuple(obs[g].shape)}")
    self.prior_obs_groups = list(prior_obs_groups)
    self.register_buffer("prior_columns", group_columns(obs, self.obs_groups, self.prior_obs_groups), persistent=False)
    self.obs_dim = sum(int(obs[g].shape[-1]) for g in self.obs_groups)
    self.prior_dim = int(self.prior_columns.numel())
    self.latent_dim = latent_dim
    self.output_dim = output_dim
    self.logvar_range = (float(logvar_range[0]), float(logvar_range[1]))
    self.obs_normalization = obs_normalization
    self.obs_normalizer = EmpiricalNormalization(self.obs_dim) if obs_normalization else nn.Identity()
    self.encoder = MLP(self.obs_dim, 2 * latent_dim, hidden_dims, activation)
    self.prior = MLP(self.prior_dim, 2 * latent_dim, hidden_dims, activation)
    self.decoder = MLP(self.prior_dim + latent_dim, output_dim, hidden_dims, activation)
    self._last_std = torch.ones(latent_dim)

  # -- inputs ------------------------------------------------------------------------------------
  def _inputs(self, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
    full = self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
    return full, full[:, self.prior_columns]

  def _gaussian(self, net: nn.Module, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    mu, logvar = net(x).chunk(2, dim=-1)
    return mu, logvar.clamp(*self.logvar_range)

  def decode(self, prop: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    return self.decoder(torch.cat([prop, z], dim=-1))

  # -- the three uses ----------------------------------------------------------------------------
  def forward(self, obs: TensorDict, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
    full, prop = self._inputs(obs)
    mu, logvar = self._gaussian(self.encoder, full)
    std = (0.5 * logvar).exp()
    self._last_std = std.detach().mean(dim=0)
    z = mu + std * torch.randn_like(std) if stochastic_output else mu
    return self.decode(prop, z)

  def distill(self, obs: TensorDict) -> LatentOutput:
    full, prop = self._inputs(obs)
    mu_q, logvar_q = self._gaussian(self.encoder, full)
    mu_p, logvar_p = self._gaussian(self.prior, prop)
    z = mu_q + (0.5 * logvar_q).exp() * torch.randn_like(mu_q)
    return LatentOutput(self.decode(prop, z), mu_q, logvar_q, mu_p, logvar_p)

  def prior_action(self, obs: TensorDict, residual: torch.Tensor | None = None) -> torch.Tensor:
    _, prop = self._inputs(obs)
    mu_p, _ = self._gaussian(self.prior, prop)
    return self.decode(prop, mu_p if residual is None else mu_p + residual)

  # -- rsl-rl model interface --------------------------------------------------------------------
  @property
  def output_std(self) -> torch.Tensor:
    """The encoder's mean latent std in the last forward (what rsl-rl logs as the policy's std)."""
    return self._last_std

  def reset(self, dones=None, hidden_state=None) -> None:
    pass

  def get_hidden_state(self):
    return None

  def detach_hidden_state(self, dones=None) -> None:
    pass

  def update_normalization(self, obs: TensorDict) -> None:
    if self.obs_normalization:
      self.obs_normalizer.update(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
