"""Metric terms that need more than one step's state (functions of one step live beside the rewards)."""

from __future__ import annotations

from typing import Any

import torch


class JointTargetRate:
  """Mean absolute change of an action term's joint targets between consecutive steps [rad per step]:
  for a frozen-prior latent action, the change of the decoded targets (the paper's action rate), so
  that latent and joint-space policies compare on one scale. 0 on an episode's first step.
  Params: term (an action term with a `target` tensor)."""

  def __init__(self, env: Any, cfg: Any):
    term = env.action_manager.terms[cfg.params["term"]]
    if not isinstance(getattr(term, "target", None), torch.Tensor):
      raise ValueError(f"JointTargetRate: action term {cfg.params['term']!r} has no joint target tensor")
    self._previous = torch.zeros_like(term.target)
    self._fresh = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)

  def __call__(self, env: Any, term: str) -> torch.Tensor:
    target = env.action_manager.terms[term].target
    change = torch.abs(target - self._previous).mean(dim=1)
    self._previous.copy_(target)
    rate = torch.where(self._fresh, torch.zeros_like(change), change)
    self._fresh.fill_(False)
    return rate

  def reset(self, env_ids: torch.Tensor) -> None:
    self._fresh.index_fill_(0, env_ids, True)


class SucceededWithoutFall:
  """The paper's success per episode (reduce="last"): `condition` held at some step of the episode and the
  termination named `fall` never fired. Params: condition (a function of (env, **its params) returning
  (N,) bool or 0/1, or a class term, instantiated here once with (env, cfg)), fall, and the condition's
  own params."""

  def __init__(self, env: Any, cfg: Any):
    condition = cfg.params["condition"]
    self._condition = condition(env, cfg) if isinstance(condition, type) else condition
    self._succeeded = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    self._fell = torch.zeros_like(self._succeeded)

  def __call__(self, env: Any, condition: Any, fall: str = "fall", **params: Any) -> torch.Tensor:
    self._succeeded |= self._condition(env, **params).bool()
    self._fell |= env.termination_manager.term_values[fall]
    return (self._succeeded & ~self._fell).float()

  def reset(self, env_ids: torch.Tensor) -> None:
    self._succeeded.index_fill_(0, env_ids, False)
    self._fell.index_fill_(0, env_ids, False)
    if hasattr(self._condition, "reset"):
      self._condition.reset(env_ids)
