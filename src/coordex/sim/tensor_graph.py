"""Replay a function of torch tensors as one CUDA graph.

The managers' per-step work (terminations, rewards, observations, ...) is a few hundred small
tensor ops. At 4096 worlds each op's GPU time is microseconds, but launching it from Python costs
about as much again, so launches, not arithmetic, bound the step. Captured once, those few hundred
launches become one.

What a captured function may do: read and write tensors that live across calls (simulation views,
manager buffers) and allocate temporaries. What breaks replay: reading values on the host (`.item()`,
`nonzero`, Python branches on tensor values), rebinding an attribute to a new tensor that a later
call reads (write in place with `copy_` instead) and Python state that changes per call (counters).
Host reads raise during capture, and the call then falls back to eager execution for good, with a
warning naming the function; the other two are silent, so terms meant for capture keep their state in
place (see `mdp.rewards.FeetAirTime`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import torch

log = logging.getLogger(__name__)


def _clone(outputs: Any) -> Any:
  if isinstance(outputs, torch.Tensor):
    return outputs.clone()
  if isinstance(outputs, dict):
    return {k: _clone(v) for k, v in outputs.items()}
  if isinstance(outputs, (tuple, list)):
    return type(outputs)(_clone(v) for v in outputs)
  return outputs


class TensorGraph:
  """Calls `fn()` eagerly for `warmup` calls, captures it on the next and replays it from then on.

  On a CPU device, or with `enabled=False`, every call is eager. A replay returns clones of the
  graph's outputs, so callers may keep results across steps, as rsl-rl keeps the previous
  observation while the next step runs; `fn` should return fresh tensors too, for the eager calls.
  """

  def __init__(self, name: str, fn: Callable[[], Any], device: torch.device, enabled: bool = True, warmup: int = 2):
    self.name = name
    self._fn = fn
    self._enabled = enabled and device.type == "cuda"
    self._warmup = warmup
    self._calls = 0
    self._graph: torch.cuda.CUDAGraph | None = None
    self._outputs: Any = None
    self._failed = False

  def record_hazards(self, hazards: Any) -> None:
    """Run fn under `hazards` (a `capture_check.CaptureHazards`) on the calls this graph would capture
    and replay, after its eager warm-up ones: the CPU check of what a capture on CUDA would trip on."""
    from coordex.sim.capture_check import watched

    self._fn = watched(self._fn, hazards, warmup=self._warmup)

  @property
  def captured(self) -> bool:
    return self._graph is not None

  @property
  def failed(self) -> bool:
    """True once a capture failed and the function runs eagerly for good."""
    return self._failed

  def __call__(self) -> Any:
    if self._graph is not None:
      self._graph.replay()
      return _clone(self._outputs)
    self._calls += 1
    if not self._enabled or self._calls <= self._warmup:
      return self._fn()
    graph = torch.cuda.CUDAGraph()
    try:
      # Capture on the current stream: that is the one the simulation's Warp kernels run on, so the
      # replay stays ordered with the physics before and after it.
      with torch.cuda.graph(graph, stream=torch.cuda.current_stream()):
        outputs = self._fn()
    except Exception as err:  # noqa: BLE001 - whatever broke the capture, the eager call still works
      log.warning("%s: CUDA graph capture failed, running eagerly from now on (%s)", self.name, err)
      self._enabled, self._failed = False, True
      return self._fn()
    self._graph, self._outputs = graph, outputs
    # Capture records without executing: this call's work is the first replay.
    graph.replay()
    return _clone(outputs)
