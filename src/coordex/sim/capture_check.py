"""Find, on the CPU, the tensor ops that would break a CUDA graph capture of the managers' step.

`TensorGraph` captures the scoring, observation and reset work on CUDA. A host read inside it
(`.item()`, `bool(tensor)`, `nonzero`, boolean-mask indexing, `unique`) makes the capture fail and
the env falls back to eager launches for good, which only shows on a GPU as a warning and a slow run.
`CaptureHazards` records those ops while the same functions run eagerly on the CPU, with the line of
coordex code that issued each, so a CPU test can refuse them before GPU minutes are spent.

Not seen here: reads that bypass torch's dispatcher (`.tolist()`, `.numpy()`), rebinding of state
tensors (tests/test_capture_hazards.py checks their storage), and Python state that changes per call.
"""

from __future__ import annotations

import functools
import os
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch.utils._python_dispatch import TorchDispatchMode

_HOST_READS = {
  "aten._local_scalar_dense": "reads a value on the host (.item(), bool(), int(), float() of a tensor)",
  "aten.nonzero": "has an output size that depends on the values (nonzero / where(mask))",
  "aten.masked_select": "has an output size that depends on the values (tensor[mask])",
  "aten._unique2": "has an output size that depends on the values (unique)",
  "aten.unique_dim": "has an output size that depends on the values (unique)",
  "aten.unique_consecutive": "has an output size that depends on the values (unique_consecutive)",
  "aten.equal": "returns a Python bool (torch.equal)",
  "aten.is_nonzero": "reads a value on the host (bool of a tensor)",
  "aten.repeat_interleave": "has an output size that depends on the values unless output_size is given",
  "aten.bincount": "reads its largest value on the host to size the output (bincount)",
  "aten.histc": "reads the value range on the host when min and max are not given (histc)",
}
"""aten op (without overload) -> why a CUDA graph capture cannot hold it."""

_BOOL_INDEXED = ("aten.index", "aten.index_put", "aten.index_put_", "aten._index_put_impl_")


def _op_name(func: Any) -> str:
  return f"aten.{func._schema.name.split('::', 1)[-1]}" if hasattr(func, "_schema") else str(func)


def _bool_index(args: tuple) -> bool:
  indices = args[1] if len(args) > 1 else ()
  return isinstance(indices, (list, tuple)) and any(
    isinstance(i, torch.Tensor) and i.dtype in (torch.bool, torch.uint8) for i in indices)


@functools.cache
def _package_dirs() -> tuple[str, ...]:
  import coordex
  import coordex_tasks

  return tuple(str(Path(m.__file__).parent) + os.sep for m in (coordex, coordex_tasks))


def _caller() -> str:
  """The innermost frame of coordex code (package:line function) that issued the op."""
  dirs = _package_dirs()
  for frame in reversed(traceback.extract_stack()):
    if frame.filename.startswith(dirs) and frame.filename != __file__:
      top = next(d for d in dirs if frame.filename.startswith(d))
      return f"{Path(top).name}/{frame.filename[len(top):]}:{frame.lineno} {frame.name}"
  return "outside coordex"


class CaptureHazards(TorchDispatchMode):
  """Records (where, op, why) for every op issued inside it that a CUDA graph capture cannot hold.

  Python values made into tensors are followed: a list or array (`torch.tensor([...])`) is a
  host-to-device copy on CUDA, and so is a single value (`torch.tensor(v)`) unless it only fills. A
  scalar assigned fills a slice (`x[:2] = 1`) or a mask (`x[mask] = 1`), which captures, but it is
  copied to the GPU first, with a sync, where it goes into one element (`x[0] = 1`) or at tensor
  indices (`x[ids] = 0`)."""

  def __init__(self):
    super().__init__()
    self.found: list[tuple[str, str, str]] = []
    self._python_values: dict[int, tuple[torch.Tensor, str]] = {}
    """0-dim tensors made from Python values and not yet used, with where they were made."""

  def __torch_dispatch__(self, func, types, args=(), kwargs=None):
    name = _op_name(func)
    why = _HOST_READS.get(name)
    if name == "aten.repeat_interleave" and (kwargs or {}).get("output_size") is not None:
      why = None
    value = args[2] if name in _BOOL_INDEXED and len(args) > 2 else args[1] if len(args) > 1 else None
    python_value = self._take_python_value(value) if name in (*_BOOL_INDEXED, "aten.copy_", "aten.fill_",
                                                             "aten.masked_fill_", "aten.masked_fill") else False
    mask_fill = name in _BOOL_INDEXED and python_value and len(args[1]) == 1 and _bool_index(args)
    if why is None and name in _BOOL_INDEXED and _bool_index(args) and not mask_fill:  # x[mask] = v is masked_fill_
      why = "indexes with a boolean mask, whose selected count is read on the host (use torch.where)"
    if why is None and name in _BOOL_INDEXED and python_value and not mask_fill:
      why = "puts a Python value at tensor indices (x[ids] = v), copied to the GPU first (use index_fill_)"
    if why is None and name == "aten.copy_" and python_value:
      why = "copies a Python value into a single element (x[i] = v), through a host tensor (use x[i].fill_(v))"
    out = func(*args, **(kwargs or {}))
    if name == "aten.lift_fresh":
      if out.dim() == 0:
        self._python_values[id(out)] = (out, _caller())
      else:
        why = "copies Python data into a new tensor (torch.tensor([...])): a host-to-device copy on CUDA"
    if why is not None:
      self.found.append((_caller(), name, why))
    return out

  def _take_python_value(self, value: Any) -> bool:
    """Whether value is a 0-dim tensor made from a Python value (it is then used up)."""
    return isinstance(value, torch.Tensor) and self._python_values.pop(id(value), None) is not None

  def __exit__(self, *exc):
    for _, where in self._python_values.values():  # made and then used as a tensor, not only assigned
      self.found.append((where, "aten.lift_fresh",
                         "makes a tensor of a Python value (torch.tensor(v)): a host-to-device copy on CUDA"))
    self._python_values.clear()
    return super().__exit__(*exc)

  def report(self) -> list[str]:
    """One line per distinct (where, op): what the capture would trip on."""
    return sorted({f"{where}: {op} {why}" for where, op, why in self.found})


def watched(fn: Callable[..., Any], hazards: CaptureHazards, warmup: int,
            key: Callable[..., Any] | None = None) -> Callable[..., Any]:
  """fn, run under `hazards` from its (warmup + 1)-th call on, as TensorGraph captures it: the eager
  warm-up calls may fill lazy caches (index tensors made once). With `key`, calls are counted per
  key(*args), as the env captures one reset graph per number of worlds reset."""
  calls: dict[Any, int] = {}

  def run(*args: Any, **kwargs: Any) -> Any:
    k = key(*args, **kwargs) if key is not None else None
    calls[k] = calls.get(k, 0) + 1
    if calls[k] <= warmup:
      return fn(*args, **kwargs)
    with hazards:
      return fn(*args, **kwargs)

  return run
