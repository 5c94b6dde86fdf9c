"""Checks of an env config that need no built scene: every (low, high) range is ordered and every
entity a term names exists. They run when the config is made and again after overrides, so a
typo on the command line is refused by its key before any model is compiled."""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Iterator
from typing import Any

RANGE_NAMES = ("lin_vel_x", "lin_vel_y", "ang_vel_z", "delay_steps", "bounds", "stiffness_scale", "damping_scale")
"""(low, high) pairs whose names do not end in `range` / `range_s`."""


def _walk(node: Any, path: str, in_dict: bool = False) -> Iterator[tuple[str, Any, bool]]:
  """(dotted key, value, whether it is a dict entry) of every field, dict entry and term param below
  node, keys spelt as overrides spell them."""
  if dataclasses.is_dataclass(node) and not isinstance(node, type):
    for f in dataclasses.fields(node):
      key = f"{path}.{f.name}" if path else f.name
      value = getattr(node, f.name)
      yield key, value, False
      yield from _walk(value, key)
  elif isinstance(node, dict):
    for name, value in node.items():
      key = f"{path}.{name}"
      yield key, value, True
      yield from _walk(value, key, True)


def _is_range_name(name: str) -> bool:
  return name.endswith(("range", "range_s")) or name in RANGE_NAMES


def _is_range_key(key: str, in_dict: bool) -> bool:
  """A range by its own name, or an entry of a dict named as one (pose_range.x); the fields of a term
  whose name ends in range (rewards.target_out_of_range.stages) are not."""
  parts = key.split(".")
  return _is_range_name(parts[-1]) or (in_dict and len(parts) > 1 and _is_range_name(parts[-2]))


def _is_pair(value: Any) -> bool:
  return (isinstance(value, (tuple, list)) and len(value) == 2
          and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value))


def check_ranges(cfg: Any) -> None:
  """Every (low, high) pair under a range key has low <= high."""
  for key, value, in_dict in _walk(cfg, ""):
    if _is_range_key(key, in_dict) and _is_pair(value) and value[0] > value[1]:
      raise ValueError(f"{key}={list(value)}: a (low, high) range needs low <= high, e.g. {key}={sorted(value)}")


def check_entities(cfg: Any) -> None:
  """Every `entity` a term names is one of the scene's entities."""
  names = list(cfg.scene.entities)
  for key, value, _ in _walk(cfg, ""):
    if key.rsplit(".", 1)[-1] == "entity" and isinstance(value, str) and value not in names:
      raise ValueError(f"{key}={value!r}: the scene has no such entity; entities: {', '.join(names)}")
