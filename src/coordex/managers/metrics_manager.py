"""Metrics: per-step quantities averaged over each episode and logged (not part of the reward)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class MetricTermCfg(TermCfg):
  """One metric; its function returns a (num_envs,) tensor each step."""


class MetricsManager:
  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, MetricTermCfg)]
    self.sums = {t.name: torch.zeros(env.num_envs, device=env.device) for t in self.terms}
    self.steps = torch.zeros(env.num_envs, device=env.device)

  def compute(self, valid: torch.Tensor | None = None) -> None:
    """Accumulate one step; worlds where `valid` is False (blown-up physics) add nothing."""
    counted = valid.float() if valid is not None else 1.0
    self.steps += counted
    for t in self.terms:
      value = t(self._env)
      self.sums[t.name] += value if valid is None else torch.where(valid, value, torch.zeros_like(value))

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    steps = self.steps[env_ids].clamp(min=1)
    log = {f"Metrics/{t.name}": (self.sums[t.name][env_ids] / steps).mean() for t in self.terms}
    for t in self.terms:
      self.sums[t.name].index_fill_(0, env_ids, 0.0)
      t.reset(env_ids)
    self.steps.index_fill_(0, env_ids, 0.0)
    return log
