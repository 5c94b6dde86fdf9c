"""Observation groups (e.g. actor, critic): terms -> noise -> clip -> scale -> history -> concatenation."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.noise import NoiseCfg
from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class ObsTermCfg(TermCfg):
  """One observation term; its function returns a (num_envs, dim) tensor."""

  noise: NoiseCfg | None = None
  """Additive noise, applied only in groups with enable_corruption."""
  clip: tuple[float, float] | None = None
  """Clamp range applied after noise."""
  scale: float | None = None
  """Multiplier applied after clipping."""
  history_length: int = 0
  """Stack this many most recent frames (oldest first); 0 keeps only the current frame."""

  def __post_init__(self) -> None:
    if self.clip is not None and self.clip[0] > self.clip[1]:
      raise ValueError(f"observation clip {self.clip} has low > high; give (low, high)")
    if self.history_length < 0:
      raise ValueError(f"history_length must be >= 0 frames, got {self.history_length}")


@dataclass
class ObsGroupCfg:
  """Base of an observation group: subclass it and declare ObsTermCfg fields."""

  enable_corruption: bool = False
  """Apply each term's noise (on for the actor, off for a privileged critic)."""


_GROUP_SETTINGS = tuple(f.name for f in dataclasses.fields(ObsGroupCfg))


class _History:
  """Ring of the last `length` frames per env; a reset env is refilled with its first frame."""

  def __init__(self, length: int, num_envs: int, dim: int, device: torch.device):
    self.buffer = torch.zeros(num_envs, length, dim, device=device)
    self.fresh = torch.ones(num_envs, dtype=torch.bool, device=device)

  def push(self, frame: torch.Tensor) -> torch.Tensor:
    # In place throughout: a captured step replays writes into this same buffer.
    rolled = torch.roll(self.buffer, shifts=-1, dims=1)
    rolled[:, -1] = frame
    self.buffer.copy_(torch.where(self.fresh[:, None, None], frame[:, None, :].expand_as(rolled), rolled))
    self.fresh.fill_(False)
    return self.buffer.reshape(self.buffer.shape[0], -1)


class ObservationManager:
  """Computes every observation group as one flat tensor per group."""

  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.groups: dict[str, list[ResolvedTerm]] = {}
    self.group_cfgs: dict[str, ObsGroupCfg] = {}
    self.term_dims: dict[str, dict[str, int]] = {}
    self._histories: dict[tuple[str, str], _History] = {}
    self.computed: dict[str, torch.Tensor] = {}
    """Groups already computed in the current pass, in declaration order: a term of a later group may
    read an earlier one (e.g. a prior's mean from the prior's input group). Mutated in place, never
    rebound, and shared as env.obs_partial."""
    env.obs_partial = self.computed
    if cfg is None or not dataclasses.fields(cfg):
      raise ValueError("observations must declare at least one group (e.g. 'actor')")
    for f in dataclasses.fields(cfg):
      group = getattr(cfg, f.name)
      if group is None:
        continue
      if not isinstance(group, ObsGroupCfg):
        raise TypeError(f"observations.{f.name} must be an ObsGroupCfg, got {type(group).__name__}")
      self.group_cfgs[f.name] = group
      self.groups[f.name] = [ResolvedTerm(n, t, env) for n, t in iter_terms(group, ObsTermCfg, _GROUP_SETTINGS)]
      if not self.groups[f.name]:
        raise ValueError(f"observation group {f.name!r} has no enabled terms")
    self._probe_dims()

  def _probe_dims(self) -> None:
    self.computed.clear()
    for group, terms in self.groups.items():
      self.term_dims[group] = {}
      for t in terms:
        value = t(self._env)
        if value.dim() != 2 or value.shape[0] != self._env.num_envs:
          raise ValueError(
            f"observation term {group}.{t.name} must return (num_envs, dim) = ({self._env.num_envs}, d), "
            f"got {tuple(value.shape)}"
          )
        frames = max(t.cfg.history_length, 1)
        self.term_dims[group][t.name] = value.shape[1] * frames
        if t.cfg.history_length > 0:
          self._histories[(group, t.name)] = _History(
            t.cfg.history_length, self._env.num_envs, value.shape[1], value.device
          )
      # Zeros of the group's width stand in for it while later groups are probed.
      self.computed[group] = torch.zeros(self._env.num_envs, sum(self.term_dims[group].values()), device=value.device)
    self.computed.clear()

  @property
  def group_dims(self) -> dict[str, int]:
    return {g: sum(d.values()) for g, d in self.term_dims.items()}

  def compute(self) -> dict[str, torch.Tensor]:
    self.computed.clear()
    for group in self.groups:
      self.computed[group] = self.compute_group(group)
    return dict(self.computed)

  def compute_group(self, group: str) -> torch.Tensor:
    corrupt = self.group_cfgs[group].enable_corruption
    parts = []
    for t in self.groups[group]:
      value = t(self._env)
      cfg: ObsTermCfg = t.cfg  # type: ignore[assignment]
      if corrupt and cfg.noise is not None:
        value = cfg.noise.apply(value)
      if cfg.clip is not None:
        value = value.clamp(*cfg.clip)
      if cfg.scale is not None:
        value = value * cfg.scale
      history = self._histories.get((group, t.name))
      parts.append(history.push(value) if history is not None else value)
    return torch.cat(parts, dim=-1)

  def reset(self, env_ids: torch.Tensor) -> dict[str, float]:
    for history in self._histories.values():
      history.fresh.index_fill_(0, env_ids, True)
    for terms in self.groups.values():
      for t in terms:
        t.reset(env_ids)
    return {}

  def describe(self) -> str:
    lines = []
    for group, dims in self.term_dims.items():
      lines.append(f"observation group '{group}' ({sum(dims.values())} dims)")
      lines += [f"  {name:<32} {dim}" for name, dim in dims.items()]
    return "\n".join(lines)
