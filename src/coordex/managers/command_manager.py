"""Commands: targets the policy must follow (e.g. base velocity), resampled during episodes."""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import Any

import torch

from coordex.scene.names import UnknownName


@dataclass
class CommandTermCfg:
  """Base of a command config; `cls` is the CommandTerm subclass built from it."""

  cls: type[CommandTerm]
  """The command class, constructed as cls(env, cfg)."""
  resampling_time_range: tuple[float, float] = (10.0, 10.0)
  """Seconds between resamples, drawn uniformly per env."""


class CommandTerm(abc.ABC):
  """Holds `command` (num_envs, dim); resamples it on a per-env timer and at reset.

  Resampling takes a per-env bool mask rather than indices: turning "whose timer ran out" into
  indices would read the GPU every step, a mask keeps the step free of host syncs.
  """

  def __init__(self, env: Any, cfg: CommandTermCfg):
    self.env = env
    self.cfg = cfg
    self.time_left = torch.zeros(env.num_envs, device=env.device)
    self.metrics: dict[str, torch.Tensor] = {}
    self.ended_metrics: dict[str, torch.Tensor] = {}
    """Per world, each metric of its last ended episode (made at the first reset, which the env runs on
    construction)."""

  @property
  @abc.abstractmethod
  def command(self) -> torch.Tensor:
    """The current command, (num_envs, dim)."""

  @abc.abstractmethod
  def resample(self, env_mask: torch.Tensor) -> None:
    """Draw new commands where env_mask (num_envs,) is True; keep the others."""

  def update(self, dt: float) -> None:
    """Per-step bookkeeping after physics (metrics, heading control)."""

  def step(self, dt: float) -> None:
    self.time_left -= dt
    due = self.time_left <= 0
    self._resample_timer(due)
    self.resample(due)
    self.update(dt)

  def _resample_timer(self, env_mask: torch.Tensor) -> None:
    low, high = self.cfg.resampling_time_range
    drawn = torch.rand_like(self.time_left) * (high - low) + low
    self.time_left.copy_(torch.where(env_mask, drawn, self.time_left))

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    log = {}
    for name, value in self.metrics.items():
      if name not in self.ended_metrics:  # the first reset (eager, on construction), not a captured one
        self.ended_metrics[name] = torch.zeros_like(value)
      self.ended_metrics[name].index_copy_(0, env_ids, value[env_ids])
      log[name] = value[env_ids].mean()
    for value in self.metrics.values():
      value.index_fill_(0, env_ids, 0.0)
    mask = torch.zeros_like(self.time_left, dtype=torch.bool).index_fill_(0, env_ids, True)
    self._resample_timer(mask)
    self.resample(mask)
    return log


class CommandManager:
  def __init__(self, cfg: object, env: Any):
    self.terms: dict[str, CommandTerm] = {}
    if cfg is None:
      return
    for f in dataclasses.fields(cfg):
      term_cfg = getattr(cfg, f.name)
      if term_cfg is None:
        continue
      if not isinstance(term_cfg, CommandTermCfg):
        raise TypeError(f"commands.{f.name} must be a CommandTermCfg, got {type(term_cfg).__name__}")
      self.terms[f.name] = term_cfg.cls(env, term_cfg)

  def get(self, name: str) -> torch.Tensor:
    if name not in self.terms:
      raise UnknownName(f"no command {name!r}; commands: {list(self.terms)} (a term reads it: keep commands.{name} "
                        "or turn that term off too)")
    return self.terms[name].command

  def step(self, dt: float) -> None:
    for term in self.terms.values():
      term.step(dt)

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    log = {}
    for name, term in self.terms.items():
      log.update({f"Metrics/{name}/{k}": v for k, v in term.reset(env_ids).items()})
    return log

  def ended_metrics(self) -> dict[str, torch.Tensor]:
    """Per world, the commands' metrics of its last ended episode, named as logged (without Metrics/)."""
    return {f"{name}/{k}": v for name, term in self.terms.items() for k, v in term.ended_metrics.items()}

  def describe(self) -> str:
    return "commands\n" + "\n".join(f"  {n:<32} {t.command.shape[1]} dims" for n, t in self.terms.items())
