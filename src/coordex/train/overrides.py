"""`key=value` overrides of nested config dataclasses, checked against the fields' declared types.

    apply_overrides(cfg, ["scene.num_envs=64", "agent.algorithm.learning_rate=3e-4",
                          "agent.actor.hidden_dims=[64,64]", "rewards.alive.weight=2"])

Values are parsed as Python literals (numbers, bools, strings, lists, tuples, None); bare words are
strings. A key that does not exist, or a value of the wrong type, is an error naming what is valid.
"""

from __future__ import annotations

import ast
import collections.abc
import copy
import importlib
import dataclasses
import types
import typing
from typing import Any, Union


class OverrideError(ValueError):
  """A key=value override that cannot be applied; the message says what would be valid."""


def parse_assignment(text: str) -> tuple[str, Any]:
  if "=" not in text:
    raise OverrideError(f"override {text!r} is not of the form key=value")
  key, raw = text.split("=", 1)
  key = key.strip()
  if not key:
    raise OverrideError(f"override {text!r} has an empty key")
  return key, parse_value(raw.strip())


def parse_value(raw: str) -> Any:
  lowered = raw.lower()
  if lowered in ("true", "false"):
    return lowered == "true"
  if lowered in ("none", "null"):
    return None
  try:
    return ast.literal_eval(raw)
  except (ValueError, SyntaxError):
    return raw  # a bare word such as cuda:0 or a path


MACHINE_KEYS = ("device",)
"""Overrides that choose where a run happens rather than what it is; a run file does not keep them."""


def task_overrides(assignments: list[str]) -> list[str]:
  """The overrides that define a run, one per key (the last given wins), machine choices left out:
  what a run file keeps so that the run can be rebuilt, resumed or played anywhere."""
  by_key: dict[str, str] = {}
  for text in assignments:
    key = text.split("=", 1)[0].strip()
    by_key.pop(key, None)
    by_key[key] = text
  return [text for key, text in by_key.items() if key not in MACHINE_KEYS]


def apply_overrides(cfg: Any, assignments: list[str]) -> Any:
  """A copy of cfg with every `key=value` applied in order (cfg itself is left as it was)."""
  cfg = copy.deepcopy(cfg)
  for text in assignments:
    key, value = parse_assignment(text)
    set_path(cfg, key, value, raw=text.split("=", 1)[1].strip())
  revalidate(cfg)
  return cfg


def set_path(cfg: Any, key: str, value: Any, raw: str | None = None) -> None:
  """Set cfg's field at dotted `key`; `raw` is the text as typed, used as it is for string fields."""
  try:
    _set_path(cfg, key, value, raw)
  except OverrideError as err:
    message = str(err)
    if message.startswith("unknown key"):
      suggestion = suggest_key(cfg, key)
      if suggestion:
        raise OverrideError(f"{message}; did you mean {suggestion!r}?") from None
    raise


def all_keys(cfg: Any, prefix: str = "") -> list[str]:
  """Every settable dotted key of a config (its dataclass fields, recursively)."""
  keys = []
  if not dataclasses.is_dataclass(cfg):
    return keys
  for f in dataclasses.fields(cfg):
    path = f"{prefix}{f.name}"
    keys.append(path)
    keys += all_keys(getattr(cfg, f.name), f"{path}.")
  return keys


def suggest_key(cfg: Any, key: str) -> str | None:
  """The valid key a mistyped one most likely meant: one that ends with it, else the closest spelling."""
  import difflib

  keys = all_keys(cfg)
  ending = sorted((k for k in keys if k.endswith("." + key)), key=len)
  if ending:
    return ending[0]
  close = difflib.get_close_matches(key, keys, n=1, cutoff=0.75)
  return close[0] if close else None


def _set_path(cfg: Any, key: str, value: Any, raw: str | None) -> None:
  parts = key.split(".")
  node = cfg
  for depth, part in enumerate(parts[:-1]):
    node = _child(node, part, ".".join(parts[: depth + 1]))
  leaf = parts[-1]
  if isinstance(node, dict):
    if leaf not in node:
      raise OverrideError(f"unknown key {key!r}: valid keys here are {sorted(node)}")
    node[leaf] = _coerce(value, type(node[leaf]) if node[leaf] is not None else Any, key)
    return
  hints = _field_types(node, key)
  if leaf not in hints:
    raise OverrideError(f"unknown key {key!r}: valid keys under {_where(parts)} are {sorted(hints)}")
  if raw is not None and _is_plain_string_field(hints[leaf]) and value is not None and not isinstance(value, str):
    value = raw  # run_name=1e3 means the text "1e3", not the number 1000.0
  setattr(node, leaf, _coerce(value, hints[leaf], key))


def _child(node: Any, part: str, path: str) -> Any:
  if isinstance(node, dict):
    if part not in node:
      raise OverrideError(f"unknown key {path!r}: valid keys here are {sorted(node)}")
    return node[part]
  if not dataclasses.is_dataclass(node):
    raise OverrideError(f"{path!r} cannot be descended into: it is a {type(node).__name__}, not a config")
  names = [f.name for f in dataclasses.fields(node)]
  if part not in names:
    raise OverrideError(f"unknown key {path!r}: valid keys are {sorted(names)}")
  child = getattr(node, part)
  if child is None:
    raise OverrideError(f"{path!r} is disabled (None); it has no fields to set")
  return child


def _field_types(node: Any, key: str) -> dict[str, Any]:
  if not dataclasses.is_dataclass(node):
    raise OverrideError(f"{key!r}: its parent is a {type(node).__name__}, not a config")
  try:
    hints = typing.get_type_hints(type(node))
  except Exception:  # unresolvable forward references: fall back to the runtime value's type
    hints = {}
  return {f.name: hints.get(f.name, Any) for f in dataclasses.fields(node)}


def _where(parts: list[str]) -> str:
  return repr(".".join(parts[:-1])) if len(parts) > 1 else "the top level"


def _coerce(value: Any, annotation: Any, key: str) -> Any:
  """Check value against the field's type, converting only where nothing is lost (int -> float, list -> tuple)."""
  if annotation is Any:
    return value
  if annotation is object:  # a term collection the task did not redeclare with its own type
    if value is None:
      return None
    raise OverrideError(f"{key} is a term collection; set its terms, e.g. {key}.<term>.<field>=..., or {key}=None")
  origin = typing.get_origin(annotation)
  args = typing.get_args(annotation)
  if origin is type or origin is collections.abc.Callable or annotation is collections.abc.Callable:
    return _resolve_code(value, key, want_class=origin is type)
  if origin in (Union, types.UnionType):
    if value is None and type(None) in args:
      return None
    for option in args:
      if option is type(None):
        continue
      try:
        return _coerce(value, option, key)
      except OverrideError:
        continue
    raise OverrideError(f"{key}={value!r} does not fit {_type_name(annotation)}")
  if origin in (tuple, list):
    if not isinstance(value, (list, tuple)):
      raise OverrideError(f"{key}={value!r}: expected a {_type_name(annotation)}, e.g. {key}=[1,2]")
    if origin is tuple and args and args[-1] is not Ellipsis:
      if len(args) != len(value):
        raise OverrideError(f"{key}={value!r}: expected {len(args)} values ({_type_name(annotation)})")
      items = [_coerce(v, a, key) for v, a in zip(value, args)]
    else:
      item_type = args[0] if args else Any
      items = [_coerce(v, item_type, key) for v in value]
    return tuple(items) if origin is tuple else list(items)
  if origin is dict:
    if not isinstance(value, dict):
      raise OverrideError(f"{key}={value!r}: expected a dict, e.g. {key}={{'a': 1}}")
    return value
  if annotation is float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
      raise OverrideError(f"{key}={value!r}: expected a number")
    return float(value)
  if annotation is int:
    if isinstance(value, bool) or not isinstance(value, int):
      raise OverrideError(f"{key}={value!r}: expected an integer")
    return value
  if annotation is bool:
    if not isinstance(value, bool):
      raise OverrideError(f"{key}={value!r}: expected true or false")
    return value
  if annotation is str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
      return str(value)  # run_name=123 means the string "123"
    if not isinstance(value, str):
      raise OverrideError(f"{key}={value!r}: expected a string")
    return value
  if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
    if value is None and _is_term_cfg(annotation):
      return None  # key=None disables a term
    hint = f", or {key}=None to disable the term" if _is_term_cfg(annotation) else ""
    raise OverrideError(f"{key} is a config group ({annotation.__name__}); set its fields, e.g. {key}.<field>=...{hint}")
  if annotation in (tuple, list) and isinstance(value, (list, tuple)):
    return annotation(value)  # dict params hold bare tuples: accept [a, b] as for typed fields
  if isinstance(annotation, type) and not isinstance(value, annotation):
    raise OverrideError(f"{key}={value!r}: expected {annotation.__name__}")
  return value


def _resolve_code(value: Any, key: str, want_class: bool) -> Any:
  """A function or class field takes 'package.module:name' (e.g. rewards.alive.func=coordex.mdp:is_alive)."""
  kind = "class" if want_class else "function"
  if not isinstance(value, str) or ":" not in value:
    raise OverrideError(f"{key}={value!r}: expected a {kind} as 'package.module:name'")
  module_name, _, attr = value.partition(":")
  try:
    obj = getattr(importlib.import_module(module_name), attr)
  except (ImportError, AttributeError) as err:
    raise OverrideError(f"{key}={value!r}: cannot import it ({err})") from None
  if want_class and not isinstance(obj, type) or not callable(obj):
    raise OverrideError(f"{key}={value!r}: {value} is not a {kind}")
  return obj


def _is_plain_string_field(annotation: Any) -> bool:
  if annotation is str:
    return True
  args = typing.get_args(annotation)
  return typing.get_origin(annotation) in (Union, types.UnionType) and set(args) == {str, type(None)}


def _is_term_cfg(cls: type) -> bool:
  names = {f.name for f in dataclasses.fields(cls)}
  return "func" in names or "cls" in names


def _type_name(annotation: Any) -> str:
  return getattr(annotation, "__name__", None) or str(annotation).replace("typing.", "")


def revalidate(cfg: Any) -> None:
  """Re-run every dataclass's __post_init__ checks after overrides changed fields."""
  if isinstance(cfg, dict):
    for value in cfg.values():
      revalidate(value)
    return
  if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
    return
  for f in dataclasses.fields(cfg):
    revalidate(getattr(cfg, f.name))
  post_init = getattr(cfg, "__post_init__", None)
  if post_init is not None:
    post_init()
