"""Resolve names (exact or regex) to indices, with errors that list what exists."""

from __future__ import annotations

import re
from collections.abc import Sequence


class UnknownName(KeyError, ValueError):
  """A name in a config (entity, joint, body, sensor, command) that the built scene or env does not have.
  Its message lists what exists; a KeyError and a ValueError both, for callers that catch either."""

  def __str__(self) -> str:
    return str(self.args[0]) if self.args else ""


def resolve_names(patterns: str | Sequence[str], names: Sequence[str], kind: str) -> tuple[list[int], list[str]]:
  """Indices and names of `names` that fully match any of `patterns`, in the order of `names`.

  Every pattern must match at least one name: a typo in a config is an error, not an empty selection.
  """
  if isinstance(patterns, str):
    patterns = (patterns,)
  compiled = []
  for pattern in patterns:
    try:
      compiled.append(re.compile(pattern))
    except re.error as err:
      raise UnknownName(f"{kind} pattern {pattern!r} is not a valid regular expression: {err}") from None
  unmatched = [p.pattern for p in compiled if not any(p.fullmatch(n) for n in names)]
  if unmatched:
    raise UnknownName(f"no {kind} matches {unmatched}; available: {list(names)}")
  ids = [i for i, n in enumerate(names) if any(p.fullmatch(n) for p in compiled)]
  return ids, [names[i] for i in ids]


def resolve_values(values: dict[str, float], names: Sequence[str], kind: str) -> dict[int, float]:
  """Map {pattern: value} onto indices of `names`; a later pattern overrides an earlier one."""
  out: dict[int, float] = {}
  for pattern, value in values.items():
    ids, _ = resolve_names(pattern, names, kind)
    for i in ids:
      out[i] = float(value)
  return out
