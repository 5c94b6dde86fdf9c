"""Rewards: a weighted sum of terms, scaled by the control step, with per-term episode sums."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms

STAGE_COMMAND = "stage"
"""The command whose `stage` (N,) gates the rewards declared with `stages`."""


@dataclass
class RewardTermCfg(TermCfg):
  """One reward term; its function returns a (num_envs,) tensor."""

  weight: float = 1.0
  """Multiplier; the term contributes weight * value * step_dt per step (0 disables it)."""
  stages: tuple[int, ...] | None = None
  """Count the term only while the task's stage is one of these, times that stage's weight (a staged task:
  r = sum_i w_i 1[s = i] r_i). The stage is the command named `stage` (nodemo_rsi.StageCommandCfg); a
  world past the last stage counts as in it. None: every step, unweighted."""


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
    self.ended = torch.zeros_like(self.episode_sums)
    """Per world, its last ended episode's sum of each term (as episode_sums held it)."""
    self._stage_command, self._stage_mask = self._resolve_stages(env)

  def _resolve_stages(self, env: Any) -> tuple[Any, torch.Tensor | None]:
    """The stage command and the (num_stages + 1, num_terms) multiplier of each term at each stage."""
    staged = [t for t in self.terms if t.cfg.stages is not None]
    if not staged:
      return None, None
    command = env.command_manager.terms.get(STAGE_COMMAND)
    if command is None or not hasattr(command, "stage"):
      raise ValueError(f"reward term {staged[0].name!r} has stages={staged[0].cfg.stages} but the task has no stage "
                       f"command: declare commands.{STAGE_COMMAND} = StageCommandCfg(...)")
    n = command.cfg.num_stages
    weights = command.cfg.stage_weights
    mask = torch.ones(n + 1, len(self.terms))
    for i, t in enumerate(self.terms):
      if t.cfg.stages is None:
        continue
      bad = [k for k in t.cfg.stages if not 0 <= k < n]
      if bad:
        raise ValueError(f"reward term {t.name!r}: stages {bad} do not exist; the task has stages 0..{n - 1}")
      for k in range(n + 1):
        mask[k, i] = weights[min(k, n - 1)] if min(k, n - 1) in t.cfg.stages else 0.0
    return command, mask.to(env.device)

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
    if self._stage_mask is not None:
      weighted = weighted * self._stage_mask[self._stage_command.stage]
    if valid is not None:
      weighted = torch.where(valid[:, None], weighted, torch.zeros_like(weighted))
    # In place: a captured step (sim.tensor_graph) must keep writing the buffers others read.
    self.weighted.copy_(weighted)
    self.episode_sums += weighted
    return weighted.sum(dim=1)  # a fresh tensor, so that a caller may keep it past the next step

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    self.ended.index_copy_(0, env_ids, self.episode_sums[env_ids])
    means = self.episode_sums[env_ids].mean(dim=0) / self._env.max_episode_length_s
    log = {f"Episode_Reward/{t.name}": means[i] for i, t in enumerate(self.terms)}
    self.episode_sums.index_fill_(0, env_ids, 0.0)
    for t in self.terms:
      t.reset(env_ids)
    return log

  def describe(self) -> str:
    def stages(t: ResolvedTerm) -> str:
      return "" if t.cfg.stages is None else f"  stages {','.join(map(str, t.cfg.stages))}"
    return "rewards\n" + "\n".join(f"  {t.name:<32} weight {t.cfg.weight:g}{stages(t)}" for t in self.terms)
