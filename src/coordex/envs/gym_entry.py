"""gymnasium.make('coordex/<Task>-v0', cfg=...) entry point."""

from __future__ import annotations

from coordex.envs.registry import make_task_cfg
from coordex.envs.rl_env import ManagerBasedRlEnv


def make_env(task: str, cfg=None, **overrides) -> ManagerBasedRlEnv:
  """Build the task's env; `cfg` replaces the default config, keyword overrides set top-level fields."""
  cfg = cfg if cfg is not None else make_task_cfg(task)
  for key, value in overrides.items():
    if not hasattr(cfg, key):
      raise TypeError(f"{type(cfg).__name__} has no field {key!r}")
    setattr(cfg, key, value)
  return ManagerBasedRlEnv(cfg)
