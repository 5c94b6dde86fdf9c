"""Compact checkpoints: what a repository can hold of a long training stage between slices.

A teacher's checkpoint (actor and critic [1024, 512, 256] with their normalizers) is about 9 MB in
float32, 30 MB with the optimizer state. The compact form keeps the weights and normalizers, drops
the optimizer and stores every weight matrix as int8 with one float32 scale per output row
(symmetric, scale = max |row| / 127); vectors (biases, normalizer statistics, the action std) stay
float32. That is a quarter of the size. Measured on the body teacher at iteration 569: the actor's
mean |action change| over normalized observations is 0.003, against a policy std of 0.37 (0.005
against 0.55 for the hand teacher), so continuing a run from it (`init=`) or distilling it changes
nothing that matters. Loading (`read_checkpoint`) expands it back to float32 transparently.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from coordex.utils.quantize import dequantize_state, quantize_state

COMPACT_KEY = "compact_int8"
"""Holds {state dict name: {parameter: (int8 values, float32 row scales)}} in a compact checkpoint."""


class CheckpointError(ValueError):
  """A checkpoint file that cannot be read or is not one coordex-train wrote; the message names it."""


def compact(saved: dict[str, Any], only: tuple[str, ...] | None = None) -> dict[str, Any]:
  """A copy of a coordex-train checkpoint without optimizer state and with int8 weight matrices.

  `only` names the state dicts to quantize (e.g. ("critic_state_dict",): a shipped policy whose actor
  must act exactly as trained); None quantizes all of them."""
  out: dict[str, Any] = {k: v for k, v in saved.items() if not k.endswith("optimizer_state_dict")}
  quantized: dict[str, dict[str, tuple[torch.Tensor, torch.Tensor]]] = {}
  for name, state in saved.items():
    if not name.endswith("_state_dict") or name.endswith("optimizer_state_dict"):
      continue
    if only is not None and name not in only:
      continue
    kept, packed = quantize_state(state)
    out[name] = kept
    if packed:
      quantized[name] = packed
  out[COMPACT_KEY] = quantized
  return out


def expand(saved: dict[str, Any]) -> dict[str, Any]:
  """The float32 state dicts of a compact checkpoint (an ordinary checkpoint is returned as it is)."""
  quantized = saved.pop(COMPACT_KEY, None)
  if not quantized:
    return saved
  for name, packed in quantized.items():
    saved[name] = dequantize_state(saved.get(name, {}), packed)
  return saved


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
  """Load a coordex-train checkpoint (ordinary or compact) with its tensors on map_location.

  A file that is not a readable torch checkpoint, or that holds no actor (PPO) or student
  (distillation), is refused with its path."""
  path = Path(path)
  if not path.is_file():
    raise CheckpointError(f"{path}: no such checkpoint file")
  try:
    saved = torch.load(str(path), map_location="cpu", weights_only=False)
  except Exception as err:  # noqa: BLE001 - truncated zip, pickle garbage, a foreign format: all one answer
    raise CheckpointError(f"{path}: not a readable checkpoint (truncated or not written by torch.save: {err})") from None
  if not isinstance(saved, dict) or not ({"actor_state_dict", "student_state_dict"} & set(saved)):
    found = sorted(saved) if isinstance(saved, dict) else type(saved).__name__
    raise CheckpointError(f"{path}: not a coordex-train checkpoint (no actor_state_dict or student_state_dict; "
                          f"it holds {found})")
  saved = expand(saved)
  return _to(saved, torch.device(map_location))


def _to(value: Any, device: torch.device) -> Any:
  if torch.is_tensor(value):
    return value.to(device)
  if isinstance(value, dict):
    return {k: _to(v, device) for k, v in value.items()}
  return value


def save_compact(checkpoint: str | Path, out: str | Path, only: tuple[str, ...] | None = None,
                 actor_only: bool = False) -> Path:
  """Write the compact form of `checkpoint` to `out` (atomically); `only` as in `compact`. With
  `actor_only`, the critic is left out: a finished stage whose users read only its policy (distillation,
  evaluation, export); `init=` from it starts a fresh critic."""
  out = Path(out)
  saved = read_checkpoint(checkpoint)
  if actor_only:
    saved.pop("critic_state_dict", None)
  out.parent.mkdir(parents=True, exist_ok=True)
  tmp = out.with_name(out.name + ".tmp")
  torch.save(compact(saved, only), tmp)
  tmp.replace(out)
  return out
