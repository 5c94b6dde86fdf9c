"""Metrics: per-step quantities reduced over each episode and logged (not part of the reward)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms

REDUCTIONS = ("mean", "max", "min", "last")


@dataclass
class MetricTermCfg(TermCfg):
  """One metric; its function returns a (num_envs,) tensor each step."""

  reduce: str = "mean"
  """Per episode: "mean" over its steps, "max" (with a 0/1 indicator: whether it ever happened), "min"
  (e.g. the smallest heading error reached), or "last" (its value on the episode's last step, e.g. an
  outcome a class term tracks)."""

  def __post_init__(self) -> None:
    if self.reduce not in REDUCTIONS:
      raise ValueError(f"metric reduce={self.reduce!r}: use one of {REDUCTIONS}")


class MetricsManager:
  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, MetricTermCfg)]
    self.sums = {t.name: torch.full((env.num_envs,), self._start(t), device=env.device) for t in self.terms}
    """Per world: the sum of the term's values this episode ("mean"), their maximum or minimum, or the last."""
    self.steps = torch.zeros(env.num_envs, device=env.device)
    self.ended = torch.zeros(env.num_envs, len(self.terms), device=env.device)
    """Per world, its last ended episode's value of each term (columns in `terms` order), as logged."""

  def compute(self, valid: torch.Tensor | None = None) -> None:
    """Accumulate one step; worlds where `valid` is False (blown-up physics) add nothing."""
    counted = valid.float() if valid is not None else 1.0
    self.steps += counted
    for t in self.terms:
      value = t(self._env)
      acc = self.sums[t.name]
      if t.cfg.reduce == "max":
        acc.copy_(torch.maximum(acc, value) if valid is None else torch.where(valid, torch.maximum(acc, value), acc))
      elif t.cfg.reduce == "min":
        acc.copy_(torch.minimum(acc, value) if valid is None else torch.where(valid, torch.minimum(acc, value), acc))
      elif t.cfg.reduce == "last":
        acc.copy_(value if valid is None else torch.where(valid, value, acc))
      else:
        acc += value if valid is None else torch.where(valid, value, torch.zeros_like(value))

  @staticmethod
  def _start(t: ResolvedTerm) -> float:
    # "last": overwritten on the first counted step
    return {"max": -torch.inf, "min": torch.inf}.get(t.cfg.reduce, 0.0)

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    """Log each metric's mean over the ending episodes (an episode of no counted step reads 0); each
    ending world's own values stay in `ended`."""
    steps = self.steps[env_ids]
    log = {}
    if self.terms:
      values = []
      for t in self.terms:
        acc = self.sums[t.name][env_ids]
        value = acc / steps.clamp(min=1) if t.cfg.reduce == "mean" else acc
        values.append(torch.where(steps > 0, value, torch.zeros_like(value)))
      ended = torch.stack(values, dim=1)
      self.ended.index_copy_(0, env_ids, ended)
      means = ended.mean(dim=0)
      log = {f"Metrics/{t.name}": means[i] for i, t in enumerate(self.terms)}
    for t in self.terms:
      self.sums[t.name].index_fill_(0, env_ids, self._start(t))
      t.reset(env_ids)
    self.steps.index_fill_(0, env_ids, 0.0)
    return log
