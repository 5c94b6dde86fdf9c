"""Rewards: a weighted sum of terms, scaled by the control step, with per-term episode sums."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class RewardTermCfg(TermCfg):
  """One reward term; its function returns a (num_envs,) tensor."""

  weight: float = 1.0
  """Multiplier; the term contributes weight * value * step_dt per step (0 disables it)."""


class RewardManager:
  """Sums weighted terms; logs each term's mean episode sum per second of episode."""

  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, RewardTermCfg) if t.weight != 0.0]
    self.episode_sums = {t.name: torch.zeros(env.num_envs, device=env.device) for t in self.terms}
    self.reward = torch.zeros(env.num_envs, device=env.device)
    self.step_values = {t.name: torch.zeros(env.num_envs, device=env.device) for t in self.terms}

  def compute(self, dt: float, valid: torch.Tensor | None = None) -> torch.Tensor:
    """Weighted sum of the terms; worlds where `valid` is False (blown-up physics) score 0 everywhere."""
    self.reward.zero_()
    for t in self.terms:
      value = t(self._env)
      if value.shape != self.reward.shape:
        raise ValueError(f"reward term {t.name!r} must return ({self._env.num_envs},), got {tuple(value.shape)}")
      weighted = value * (t.cfg.weight * dt)
      if valid is not None:
        weighted = torch.where(valid, weighted, torch.zeros_like(weighted))
      self.step_values[t.name] = weighted
      self.reward += weighted
      self.episode_sums[t.name] += weighted
    return self.reward

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    log = {}
    for t in self.terms:
      log[f"Episode_Reward/{t.name}"] = self.episode_sums[t.name][env_ids].mean() / self._env.max_episode_length_s
      self.episode_sums[t.name][env_ids] = 0.0
      t.reset(env_ids)
    return log

  def describe(self) -> str:
    return "rewards\n" + "\n".join(f"  {t.name:<32} weight {t.cfg.weight:g}" for t in self.terms)
