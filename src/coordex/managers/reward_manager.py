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
  """Sums weighted terms; logs each term's mean episode sum per second of episode.

  The terms' values are stacked into one (num_envs, num_terms) tensor, so weighting, masking and
  the episode sums take a handful of tensor ops per step whatever the number of terms.
  """

  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, RewardTermCfg) if t.weight != 0.0]
    self._weights = torch.tensor([t.cfg.weight for t in self.terms], device=env.device)
    self.episode_sums = torch.zeros(env.num_envs, len(self.terms), device=env.device)
    self.weighted = torch.zeros_like(self.episode_sums)
    """This step's weight * value * dt per term, (num_envs, num_terms)."""

  @property
  def step_values(self) -> dict[str, torch.Tensor]:
    """This step's weighted contribution of each term, by name."""
    return {t.name: self.weighted[:, i] for i, t in enumerate(self.terms)}

  def compute(self, dt: float, valid: torch.Tensor | None = None) -> torch.Tensor:
    """Weighted sum of the terms; worlds where `valid` is False (blown-up physics) score 0 everywhere."""
    n = self._env.num_envs
    if not self.terms:
      return torch.zeros(n, device=self._env.device)
    values = []
    for t in self.terms:
      value = t(self._env)
      if value.shape != (n,):
        raise ValueError(f"reward term {t.name!r} must return ({self._env.num_envs},), got {tuple(value.shape)}")
      values.append(value)
    weighted = torch.stack(values, dim=1) * (self._weights * dt)
    if valid is not None:
      weighted = torch.where(valid[:, None], weighted, torch.zeros_like(weighted))
    # In place: a captured step (sim.tensor_graph) must keep writing the buffers others read.
    self.weighted.copy_(weighted)
    self.episode_sums += weighted
    return weighted.sum(dim=1)  # a fresh tensor, so that a caller may keep it past the next step

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    means = self.episode_sums[env_ids].mean(dim=0) / self._env.max_episode_length_s
    log = {f"Episode_Reward/{t.name}": means[i] for i, t in enumerate(self.terms)}
    self.episode_sums.index_fill_(0, env_ids, 0.0)
    for t in self.terms:
      t.reset(env_ids)
    return log

  def describe(self) -> str:
    return "rewards\n" + "\n".join(f"  {t.name:<32} weight {t.cfg.weight:g}" for t in self.terms)
