"""A Gaussian action distribution whose learned std stays below a bound: std = max_std * sigmoid(logit).

rsl-rl's GaussianDistribution bounds its std by clamping the parameter (`std_range`); a clamped parameter
gets no gradient, so once an update carries it past the bound it stays there for good. Here the bound is
smooth: the std can approach max_std and come back. Everything else (sampling, entropy, log-prob, KL,
the deterministic output for export) is the rsl-rl distribution's.

A checkpoint of a plain GaussianDistribution (its `std_param`) loads into this one: its std, where it lies
at or above the bound, becomes 0.99 max_std, so that `init=` continues a run that was trained unbounded
(its optimizer state belongs to the old parameter: coordex.train.runner refuses to resume it). The bound
is saved with the logit (`max_std`), and a checkpoint made under another bound loads with its std kept
(inside this bound).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.distributions import Normal

from rsl_rl.modules import GaussianDistribution

_BELOW_BOUND = 0.99  # a loaded std at or past the bound starts just inside it (sigmoid reaches 1 only at inf)
_MIN_STD = 1e-6  # rsl-rl's floor of a plain Gaussian's std


class BoundedGaussianDistribution(GaussianDistribution):
  def __init__(self, output_dim: int, init_std: float = 0.22, max_std: float = math.exp(-1.0)) -> None:
    if not 0.0 < init_std < max_std:
      raise ValueError(f"init_std={init_std} must lie in (0, max_std={max_std})")
    super().__init__(output_dim, init_std=init_std)
    del self.std_param  # the parent's unbounded parameter; this one learns the logit
    self.register_buffer("max_std", torch.tensor(float(max_std)))
    self.std_logit = nn.Parameter(self._logit(torch.full((output_dim,), float(init_std))))

  def _logit(self, std: torch.Tensor) -> torch.Tensor:
    p = std.clamp(_MIN_STD, _BELOW_BOUND * float(self.max_std)) / self.max_std
    return torch.log(p / (1.0 - p))

  def update(self, mlp_output: torch.Tensor) -> None:
    std = (self.max_std * torch.sigmoid(self.std_logit)).clamp(min=_MIN_STD)
    self._distribution = Normal(mlp_output, std)

  def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
    plain = state_dict.pop(prefix + "std_param", None)
    saved_max = state_dict.get(prefix + "max_std")
    if plain is not None and prefix + "std_logit" in state_dict:
      raise RuntimeError(f"{prefix}std_param and {prefix}std_logit: a checkpoint holds a plain Gaussian's std "
                         "or a bounded one's logit, not both")
    if plain is not None:
      if not torch.isfinite(plain).all():
        raise RuntimeError(f"{prefix}std_param: a plain Gaussian's std must be finite, got {plain.tolist()}")
      state_dict[prefix + "std_logit"] = self._logit(plain.to(self.max_std))
    elif saved_max is not None and prefix + "std_logit" in state_dict and not torch.equal(saved_max, self.max_std):
      std = saved_max * torch.sigmoid(state_dict[prefix + "std_logit"])
      state_dict[prefix + "std_logit"] = self._logit(std.to(self.max_std))
    state_dict[prefix + "max_std"] = self.max_std.clone()  # the bound is this run's, not the file's
    super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


def reparametrized_std(actor_state: dict, actor: nn.Module) -> bool:
  """Whether loading `actor_state` into `actor` turns a plain Gaussian's std into a bounded one's logit."""
  params = dict(actor.named_parameters())
  return any(k.endswith("std_param") and k[: -len("std_param")] + "std_logit" in params for k in actor_state)
