"""A Gaussian action distribution whose learned std stays below a bound: std = max_std * sigmoid(logit).

rsl-rl's GaussianDistribution bounds its std by clamping the parameter (`std_range`); a clamped parameter
gets no gradient, so once an update carries it past the bound it stays there for good. Here the bound is
smooth: the std can approach max_std and come back. Everything else (sampling, entropy, log-prob, KL,
the deterministic output for export) is the rsl-rl distribution's.

A checkpoint of a plain GaussianDistribution (its `std_param`) loads into this one: its std, where it lies
at or above the bound, becomes 0.99 max_std, so that `init=` continues a run that was trained unbounded.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.distributions import Normal

from rsl_rl.modules import GaussianDistribution

_BELOW_BOUND = 0.99  # a loaded std at or past the bound starts just inside it (sigmoid reaches 1 only at inf)


class BoundedGaussianDistribution(GaussianDistribution):
  def __init__(self, output_dim: int, init_std: float = 0.22, max_std: float = math.exp(-1.0)) -> None:
    if not 0.0 < init_std < max_std:
      raise ValueError(f"init_std={init_std} must lie in (0, max_std={max_std})")
    super().__init__(output_dim, init_std=init_std)
    del self.std_param  # the parent's unbounded parameter; this one learns the logit
    self.max_std = float(max_std)
    self.std_logit = nn.Parameter(torch.full((output_dim,), self._logit(init_std)))

  def _logit(self, std: float | torch.Tensor) -> float | torch.Tensor:
    p = std / self.max_std
    return math.log(p / (1.0 - p)) if isinstance(p, float) else torch.log(p / (1.0 - p))

  def update(self, mlp_output: torch.Tensor) -> None:
    self._distribution = Normal(mlp_output, self.max_std * torch.sigmoid(self.std_logit))

  def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
    plain = state_dict.pop(prefix + "std_param", None)
    if plain is not None and prefix + "std_logit" not in state_dict:
      if not torch.isfinite(plain).all() or (plain <= 0).any():
        raise ValueError(f"{prefix}std_param: a plain Gaussian's std must be finite and positive, got {plain.tolist()}")
      state_dict[prefix + "std_logit"] = self._logit(plain.clamp(max=_BELOW_BOUND * self.max_std))
    super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
