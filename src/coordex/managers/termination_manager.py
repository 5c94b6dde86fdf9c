"""Terminations: failures and successes end an episode for good; time-outs only truncate it (values
bootstrap). A success is terminal for PPO like a failure, but evaluation does not count it as one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class TerminationTermCfg(TermCfg):
  """One termination condition; its function returns a (num_envs,) bool tensor."""

  time_out: bool = False
  """True for truncations (episode length, commands ran out), which PPO bootstraps through."""
  success: bool = False
  """True for the task's completion: terminal, but neither a failure nor a time-out."""

  def __post_init__(self) -> None:
    if self.time_out and self.success:
      raise ValueError("a termination is a time-out or a success, not both: a success ends the episode for good")


class TerminationManager:
  """Evaluates the conditions and keeps the failures, the successes and the time-outs apart.

  `terminated` holds every terminal end (failures and successes), `successes` the successes among
  them, `time_outs` the truncations that neither failed nor succeeded."""

  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, TerminationTermCfg)]
    n = env.num_envs
    self.terminated = torch.zeros(n, dtype=torch.bool, device=env.device)
    self.time_outs = torch.zeros_like(self.terminated)
    self.successes = torch.zeros_like(self.terminated)
    self.term_values = {t.name: torch.zeros_like(self.terminated) for t in self.terms}

  def compute(self) -> torch.Tensor:
    self.terminated.zero_()
    self.time_outs.zero_()
    self.successes.zero_()
    failed = torch.zeros_like(self.terminated)
    for t in self.terms:
      value = t(self._env)
      if value.shape != self.terminated.shape or value.dtype != torch.bool:
        raise ValueError(
          f"termination term {t.name!r} must return a bool tensor ({self._env.num_envs},), "
          f"got {value.dtype} {tuple(value.shape)}"
        )
      self.term_values[t.name].copy_(value)
      if t.cfg.time_out:
        self.time_outs |= value
      else:
        self.terminated |= value
        if t.cfg.success:
          self.successes |= value
        else:
          failed |= value
    # A step that both fails and succeeds is a failure; one that ends either way is not a truncation.
    self.successes &= ~failed
    self.time_outs &= ~self.terminated
    return self.terminated | self.time_outs

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    if not self.terms:
      return {}
    ended = torch.stack([self.term_values[t.name] for t in self.terms], dim=1)[env_ids]
    shares = ended.float().mean(dim=0)
    log = {f"Episode_Termination/{t.name}": shares[i] for i, t in enumerate(self.terms)}
    for t in self.terms:
      t.reset(env_ids)
    return log

  def describe(self) -> str:
    return "terminations\n" + "\n".join(
      f"  {t.name:<32} {'time-out' if t.cfg.time_out else 'success' if t.cfg.success else 'failure'}" for t in self.terms
    )
