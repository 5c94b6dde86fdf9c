"""Binned profiles that an evaluation records: the mean and spread of one per-step quantity against
another (e.g. the forward velocity against the distance to the object), over every step of every
running episode.

    profiles.velocity = term(ProfileTermCfg, func=walkgrab.forward_velocity_vs_distance, low=-3.0,
                             high=0.5, width=0.05, x_label="x_robot - x_bottle [m]", y_label="v_x [m/s]")

The function returns the pair (x, y), each (num_envs,). Samples outside [low, high) are counted apart
(`outside`), never folded into the end bins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.term import ResolvedTerm, TermCfg, iter_terms


@dataclass
class ProfileTermCfg(TermCfg):
  low: float = 0.0
  high: float = 1.0
  width: float = 0.1
  """Bin width, in x's unit."""
  x_label: str = "x"
  y_label: str = "y"

  def __post_init__(self) -> None:
    if not self.high > self.low or not self.width > 0:
      raise ValueError(f"profile bins need low < high and width > 0, got low={self.low}, high={self.high}, "
                       f"width={self.width}")

  @property
  def num_bins(self) -> int:
    return math.ceil((self.high - self.low) / self.width - 1e-9)


class ProfileRecorder:
  """Accumulates count, sum and sum of squares of y per x bin, on the env's device."""

  def __init__(self, cfg: object, env: Any):
    self.terms = [ResolvedTerm(n, t, env) for n, t in iter_terms(cfg, ProfileTermCfg)]
    self._stats = {t.name: torch.zeros(3, t.cfg.num_bins, dtype=torch.float64, device=env.device) for t in self.terms}
    self._outside = {t.name: torch.zeros((), dtype=torch.float64, device=env.device) for t in self.terms}
    self._env = env

  def record(self, mask: torch.Tensor) -> None:
    """Add this step's samples of the worlds where `mask` is True (no host read: samples outside the
    bins add with weight 0)."""
    for t in self.terms:
      x, y = t(self._env)
      c = t.cfg
      index = torch.floor((x - c.low) / c.width).long()
      inside = mask & (index >= 0) & (index < c.num_bins) & torch.isfinite(y)
      self._outside[t.name] += (mask & ~inside).sum()
      weight = inside.double()
      value = torch.where(inside, y, torch.zeros_like(y)).double()
      i = index.clamp(0, c.num_bins - 1)
      stats = self._stats[t.name]
      stats[0].index_add_(0, i, weight)
      stats[1].index_add_(0, i, weight * value)
      stats[2].index_add_(0, i, weight * value * value)

  def results(self) -> dict[str, dict]:
    """Per profile: bin centres, count, mean and standard deviation of y (None where a bin is empty)."""
    out = {}
    for t in self.terms:
      c = t.cfg
      count, total, squares = self._stats[t.name].cpu()
      mean = total / count.clamp(min=1)
      std = (squares / count.clamp(min=1) - mean**2).clamp(min=0).sqrt()
      seen = count > 0
      out[t.name] = {
        "x_label": c.x_label, "y_label": c.y_label, "width": c.width,
        "centers": [c.low + (k + 0.5) * c.width for k in range(c.num_bins)],
        "count": count.long().tolist(),
        "mean": [float(m) if s else None for m, s in zip(mean, seen)],
        "std": [float(d) if s else None for d, s in zip(std, seen)],
        "outside": int(self._outside[t.name]),
      }
    return out


def plot_profile(profile: dict, path: str, title: str = "") -> None:
  """Draw one profile of `ProfileRecorder.results()` (mean line, +-1 std band) as an image file."""
  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  kept = [(x, m, s) for x, m, s in zip(profile["centers"], profile["mean"], profile["std"]) if m is not None]
  if not kept:
    raise ValueError("the profile has no samples inside its bins; nothing to plot")
  x, m, s = (list(v) for v in zip(*kept))
  fig, ax = plt.subplots(figsize=(6.0, 3.2), dpi=150)
  ax.fill_between(x, [a - b for a, b in zip(m, s)], [a + b for a, b in zip(m, s)], alpha=0.25, linewidth=0)
  ax.plot(x, m, linewidth=1.5)
  ax.axvline(0.0, color="0.5", linewidth=0.8, linestyle="--")
  ax.set_xlabel(profile["x_label"])
  ax.set_ylabel(profile["y_label"])
  ax.set_title(title or f"{sum(profile['count'])} samples, {profile['width']:g} bins")
  ax.grid(alpha=0.3)
  fig.tight_layout()
  fig.savefig(path)
  plt.close(fig)
