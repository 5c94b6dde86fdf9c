"""Map a user's device string onto a torch device and the matching Warp device."""

from __future__ import annotations

import torch


def resolve_device(device: str) -> tuple[torch.device, str]:
  """Return (torch device, warp device name) for 'cpu', 'cuda' or 'cuda:N', with a clear error."""
  if device == "cpu":
    return torch.device("cpu"), "cpu"
  if device == "cuda" or device.startswith("cuda:"):
    if not torch.cuda.is_available():
      raise RuntimeError(
        f"device={device!r} was asked for, but torch sees no CUDA GPU on this machine; use device=cpu "
        "(few worlds) or run on a machine with an NVIDIA GPU"
      )
    index = 0 if device == "cuda" else _parse_index(device)
    count = torch.cuda.device_count()
    if index >= count:
      raise RuntimeError(f"device={device!r} does not exist: this machine has {count} GPU(s), cuda:0..cuda:{count - 1}")
    return torch.device(f"cuda:{index}"), f"cuda:{index}"
  raise ValueError(f"device={device!r} is not understood; use 'cpu', 'cuda' or 'cuda:N'")


def default_device() -> str:
  """'cuda:0' when a GPU is present, else 'cpu'."""
  return "cuda:0" if torch.cuda.is_available() else "cpu"


def _parse_index(device: str) -> int:
  suffix = device.split(":", 1)[1]
  if not suffix.isdigit():
    raise ValueError(f"device={device!r} is not understood; the GPU index must be a number, e.g. cuda:0")
  return int(suffix)
