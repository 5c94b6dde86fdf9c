"""Events: randomization and perturbations at startup, at reset, or at random intervals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms

MODES = ("startup", "reset", "interval")


@dataclass
class EventTermCfg(TermCfg):
  """One event; its function is called as f(env, env_ids, **params)."""

  mode: str = "reset"
  """startup (once, all envs), reset (envs being reset) or interval (every interval_range_s, per env)."""
  interval_range_s: tuple[float, float] | None = None
  """For interval events: seconds between firings, drawn uniformly per env."""

  def __post_init__(self) -> None:
    if self.mode not in MODES:
      raise ValueError(f"event mode {self.mode!r} is not one of {MODES}")
    if self.mode == "interval" and self.interval_range_s is None:
      raise ValueError("an interval event needs interval_range_s=(min_s, max_s)")


class EventManager:
  """Applies event terms by mode.

  Interval timers depend on nothing the simulation computes, so they live on the host: finding
  which envs are due then needs no read-back from the GPU, and the due ids go to the device in a
  non-blocking copy.
  """

  def __init__(self, cfg: object, env: Any):
    self._env = env
    self.terms = {mode: [] for mode in MODES}
    for name, t in iter_terms(cfg, EventTermCfg):
      self.terms[t.mode].append(ResolvedTerm(name, t, env))
    self._rng = np.random.default_rng(torch.initial_seed())
    self._time_left = {t.name: self._draw(t, env.num_envs) for t in self.terms["interval"]}

  def seed(self, seed: int) -> None:
    """Reseed the host-side interval timers (torch's generator seeds everything else)."""
    self._rng = np.random.default_rng(seed)

  def _draw(self, t: ResolvedTerm, n: int) -> np.ndarray:
    low, high = t.cfg.interval_range_s
    return self._rng.uniform(low, high, size=n)

  def _to_device(self, ids: np.ndarray) -> torch.Tensor:
    host = torch.from_numpy(ids)
    if self._env.device.type == "cuda":
      return host.pin_memory().to(self._env.device, non_blocking=True)
    return host

  def has(self, mode: str) -> bool:
    return bool(self.terms[mode])

  def apply(self, mode: str, env_ids: torch.Tensor | None = None, dt: float = 0.0) -> None:
    if mode == "interval":
      for t in self.terms["interval"]:
        left = self._time_left[t.name]
        left -= dt
        due = np.flatnonzero(left <= 0)
        if due.size:
          left[due] = self._draw(t, due.size)
          t(self._env, self._to_device(due))
      return
    if env_ids is None:
      env_ids = torch.arange(self._env.num_envs, device=self._env.device)
    for t in self.terms[mode]:
      t(self._env, env_ids)

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    """Reset the class terms; a term's reset may return logs (e.g. a curriculum's state), merged here."""
    log: dict[str, torch.Tensor] = {}
    for mode in MODES:
      for t in self.terms[mode]:
        log.update(t.reset(env_ids) or {})
    return log

  def state_dict(self) -> dict[str, dict[str, Any]]:
    """Per term name, the state its class keeps across a resumed run (terms without any left out)."""
    return {t.name: state for mode in MODES for t in self.terms[mode] if (state := t.state_dict())}

  def load_state_dict(self, saved: dict[str, dict[str, Any]]) -> list[str]:
    """Restore a run's saved term state, in place. Returns a note for each term whose state could not carry
    over: saved for a term this env lacks or keeps no state in, or kept by a term the run did not save."""
    terms = {t.name: t for mode in MODES for t in self.terms[mode]}
    notes = []
    for name, state in saved.items():
      if name in terms and terms[name].state_dict():
        terms[name].load_state_dict(state)
      else:
        what = "keeps no state" if name in terms else "is not one of this env's events"
        notes.append(f"event {name!r}: the run saved its state, but here it {what}; not restored")
    notes += [f"event {name!r}: the run saved no state for it; it starts afresh"
              for name, t in terms.items() if name not in saved and t.state_dict()]
    return notes

  def describe(self) -> str:
    rows = [f"  {t.name:<32} {mode}" for mode in MODES for t in self.terms[mode]]
    return "events\n" + "\n".join(rows)
