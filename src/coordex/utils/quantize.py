"""Int8 weight matrices with one float32 scale per output row (symmetric, scale = max |row| / 127):
a quarter of float32's size for what a repository holds of trained networks. Vectors and small
matrices stay float32."""

from __future__ import annotations

from typing import Any

import torch

MIN_QUANTIZED = 1024
"""Matrices with fewer elements stay float32 (the saving would be nothing)."""


def quantize_state(state: dict[str, Any]) -> tuple[dict[str, Any], dict[str, tuple[torch.Tensor, torch.Tensor]]]:
  """(kept, packed): the entries left as they are (on the cpu), and {key: (int8 values, row scales)}."""
  kept, packed = {}, {}
  for key, value in state.items():
    if torch.is_tensor(value) and value.is_floating_point() and value.dim() == 2 and value.numel() > MIN_QUANTIZED:
      value = value.detach().float().cpu()
      scale = value.abs().amax(dim=1, keepdim=True).clamp(min=1e-12) / 127.0
      packed[key] = (torch.round(value / scale).clamp(-127, 127).to(torch.int8), scale)
    else:
      kept[key] = value.detach().cpu() if torch.is_tensor(value) else value
  return kept, packed


def dequantize_state(kept: dict[str, Any], packed: dict[str, tuple[torch.Tensor, torch.Tensor]]) -> dict[str, Any]:
  """The float32 state dict again."""
  state = dict(kept)
  for key, (values, scale) in packed.items():
    state[key] = values.float() * scale
  return state
