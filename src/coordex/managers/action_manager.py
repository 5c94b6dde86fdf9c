"""Actions: the policy's flat action vector split into terms, each turning its slice into controls."""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import Any

import torch


@dataclass
class ActionTermCfg:
  """Base of an action term config; `cls` is the ActionTerm subclass built from it."""

  cls: type[ActionTerm]
  """The term class, constructed as cls(env, cfg)."""


class ActionTerm(abc.ABC):
  """Turns its slice of the policy action into actuator controls.

  `process` runs once per control step with the raw slice; `apply` writes controls (sim.ctrl) before
  the physics substeps. A term may run networks of its own (a frozen decoder, say) in `process`.
  """

  def __init__(self, env: Any, cfg: ActionTermCfg):
    self.env = env
    self.cfg = cfg

  @property
  @abc.abstractmethod
  def action_dim(self) -> int:
    """Width of this term's slice of the policy action."""

  @abc.abstractmethod
  def process(self, actions: torch.Tensor) -> None:
    """Take the raw (num_envs, action_dim) slice."""

  @abc.abstractmethod
  def apply(self) -> None:
    """Write the processed action into the simulation inputs."""

  def reset(self, env_ids: torch.Tensor) -> None:
    """Clear per-episode state (filters, previous actions) of the given envs."""


class ActionManager:
  """Splits, processes and applies actions; keeps the last two raw actions for rate penalties."""

  def __init__(self, cfg: object, env: Any):
    if cfg is None or not dataclasses.is_dataclass(cfg):
      raise ValueError("actions must be a dataclass of ActionTermCfg fields")
    self.terms: dict[str, ActionTerm] = {}
    for f in dataclasses.fields(cfg):
      term_cfg = getattr(cfg, f.name)
      if term_cfg is None:
        continue
      if not isinstance(term_cfg, ActionTermCfg):
        raise TypeError(f"actions.{f.name} must be an ActionTermCfg, got {type(term_cfg).__name__}")
      self.terms[f.name] = term_cfg.cls(env, term_cfg)
    if not self.terms:
      raise ValueError("actions declares no enabled term")
    self.term_dims = {name: t.action_dim for name, t in self.terms.items()}
    self.action_dim = sum(self.term_dims.values())
    self.action = torch.zeros(env.num_envs, self.action_dim, device=env.device)
    self.prev_action = torch.zeros_like(self.action)

  def process(self, actions: torch.Tensor) -> None:
    if actions.shape != self.action.shape:
      raise ValueError(
        f"actions must have shape (num_envs, action_dim) = {tuple(self.action.shape)}, got {tuple(actions.shape)}"
      )
    self.prev_action.copy_(self.action)
    self.action.copy_(actions)
    start = 0
    for name, term in self.terms.items():
      term.process(actions[:, start : start + self.term_dims[name]])
      start += self.term_dims[name]

  def apply(self) -> None:
    for term in self.terms.values():
      term.apply()

  def reset(self, env_ids: torch.Tensor) -> dict[str, float]:
    self.action.index_fill_(0, env_ids, 0.0)
    self.prev_action.index_fill_(0, env_ids, 0.0)
    for term in self.terms.values():
      term.reset(env_ids)
    return {}

  def describe(self) -> str:
    lines = [f"actions ({self.action_dim} dims)"]
    lines += [f"  {name:<32} {dim}" for name, dim in self.term_dims.items()]
    return "\n".join(lines)
