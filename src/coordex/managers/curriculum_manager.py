"""Curriculum: terms that adapt the task (ranges, weights) as training progresses, at each reset."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class CurriculumTermCfg(TermCfg):
  """One curriculum term: f(env, env_ids, **params) -> a float (or tensor) that is logged."""


class CurriculumManager:
  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, CurriculumTermCfg)]
    self.state: dict[str, float | torch.Tensor] = {}

  def compute(self, env_ids: torch.Tensor) -> None:
    for t in self.terms:
      value = t(self._env, env_ids)
      if value is not None:
        self.state[t.name] = value

  def reset(self, env_ids: torch.Tensor) -> dict[str, float | torch.Tensor]:
    for t in self.terms:
      t.reset(env_ids)
    return {f"Curriculum/{name}": value for name, value in self.state.items()}
