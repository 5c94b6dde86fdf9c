"""Terms: a function `f(env, **params)` or a small class built as `cls(env, cfg)` and then called.

Term collections are plain dataclasses whose fields are term configs; a field set to None is a
disabled term. Declaring a term field takes one line with `term(...)`:

    @dataclass
    class RewardsCfg:
      alive: RewardTermCfg = term(RewardTermCfg, func=mdp.is_alive, weight=1.0)
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, TypeVar

T = TypeVar("T")


@dataclass
class TermCfg:
  """Base of every term config."""

  func: Callable[..., Any] | type
  """A function `f(env, **params)`, or a class constructed as `cls(env, cfg)` whose instances are called the same way."""
  params: dict[str, Any] = field(default_factory=dict)
  """Keyword arguments passed on every call."""


def term(cls: type[T], **kwargs: Any) -> T:
  """A dataclass field whose default is a fresh `cls(**kwargs)` (so configs never share term objects)."""
  return field(default_factory=lambda: cls(**copy.deepcopy(kwargs)))


def iter_terms(collection: object, cfg_type: type[T], settings: tuple[str, ...] = ()) -> Iterator[tuple[str, T]]:
  """(name, cfg) of the enabled terms of a term-collection dataclass, in declaration order.

  `settings` names fields that configure the collection itself (e.g. enable_corruption), not terms.
  """
  if collection is None:
    return
  if not dataclasses.is_dataclass(collection):
    raise TypeError(f"a term collection must be a dataclass instance, got {type(collection).__name__}")
  for f in dataclasses.fields(collection):
    if f.name in settings:
      continue
    value = getattr(collection, f.name)
    if value is None:
      continue
    if not isinstance(value, cfg_type):
      raise TypeError(
        f"{type(collection).__name__}.{f.name} must be a {cfg_type.__name__} (or None to disable it), "
        f"got {type(value).__name__}"
      )
    yield f.name, value


class ResolvedTerm:
  """A term ready to call: functions as they are, classes instantiated once with (env, cfg)."""

  def __init__(self, name: str, cfg: TermCfg, env: Any):
    self.name = name
    self.cfg = cfg
    func = cfg.func
    self._instance = func(env, cfg) if isinstance(func, type) else None
    self._call = self._instance if self._instance is not None else func
    if not callable(self._call):
      raise TypeError(f"term {name!r}: func must be callable, got {func!r}")

  def __call__(self, env: Any, *args: Any) -> Any:
    return self._call(env, *args, **self.cfg.params)

  def reset(self, env_ids: Any) -> Any:
    """The class term's reset (what it returns, e.g. logs), if it has one."""
    if self._instance is not None and hasattr(self._instance, "reset"):
      return self._instance.reset(env_ids)
    return None

  def state_dict(self) -> dict[str, Any]:
    """What the class term carries over into a resumed run (e.g. a curriculum's progress); {} if nothing."""
    if self._instance is not None and hasattr(self._instance, "state_dict"):
      return self._instance.state_dict()
    return {}

  def load_state_dict(self, state: dict[str, Any]) -> None:
    """Restore what state_dict returned (a term without state has nothing to restore)."""
    if self._instance is None or not hasattr(self._instance, "load_state_dict"):
      raise ValueError(f"term {self.name!r} keeps no state to restore")
    self._instance.load_state_dict(state)
