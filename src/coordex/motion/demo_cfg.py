"""Demonstration recipes: a DemoCfg subclass declared with `demo="Name"` is registered under that name.

A recipe names what `coordex-demos task=Name` needs: the recording env (the leg controller's task in
the task's scene), the operator and its IK, and the leg policy that walks.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

from coordex.motion.recorder import DemoSettings

_DEMOS: dict[str, type[DemoCfg]] = {}


@dataclass
class DemoCfg(abc.ABC):
  leg_policy: str = "policies/g1_wuji_velocity"
  """Run folder of the leg controller, relative to the assets folder (or an absolute path)."""
  num_worlds: int = 10
  """Worlds recorded side by side (a set is reproduced with the same num_worlds, seed and num)."""
  view_azimuth: float = 135.0
  """Azimuth of the camera that `coordex-demos play=` renders clips with [deg]: 135 sees the robot from
  its front right."""

  demo_name = ""  # set by registration
  shipped = ""
  """The shipped set's folder under assets/: demos/<name, lower case> unless the recipe sets its own."""

  def __init_subclass__(cls, demo: str | None = None, **kwargs: Any) -> None:
    super().__init_subclass__(**kwargs)
    if demo is None:
      return
    if demo in _DEMOS and _DEMOS[demo].__qualname__ != cls.__qualname__:
      raise ValueError(f"demonstrations {demo!r} are already registered by {_DEMOS[demo].__qualname__}")
    cls.demo_name = demo
    if not cls.__dict__.get("shipped"):
      cls.shipped = f"demos/{demo.lower()}"
    _DEMOS[demo] = cls

  @abc.abstractmethod
  def env_cfg(self, num_envs: int) -> Any:
    """The recording env's config (a TaskCfg whose observations and actions fit the leg policy)."""

  @abc.abstractmethod
  def settings(self) -> DemoSettings:
    """Operator, IK and clip limits."""


def list_demos() -> list[str]:
  import coordex_tasks  # noqa: F401  (importing registers the bundled recipes)

  return sorted(_DEMOS)


def make_demo_cfg(name: str) -> DemoCfg:
  names = list_demos()
  if name not in _DEMOS:
    raise KeyError(f"no demonstrations for task {name!r}; tasks with demonstrations: {names}")
  return _DEMOS[name]()
