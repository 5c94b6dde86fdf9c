"""Observation noise models."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class UniformNoiseCfg:
  """Additive noise drawn uniformly from [low, high]."""

  low: float
  high: float

  def apply(self, x: torch.Tensor) -> torch.Tensor:
    return x + torch.rand_like(x) * (self.high - self.low) + self.low


@dataclass
class GaussianNoiseCfg:
  """Additive zero-mean Gaussian noise."""

  std: float
  mean: float = 0.0

  def apply(self, x: torch.Tensor) -> torch.Tensor:
    return x + torch.randn_like(x) * self.std + self.mean


NoiseCfg = UniformNoiseCfg | GaussianNoiseCfg
