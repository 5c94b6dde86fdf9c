"""Task registry: a TaskCfg subclass declared with `task="Name"` is registered under that name.

    @dataclass
    class MyTaskCfg(CartpoleCfg, task="MyCartpole"):
      episode_length_s: float = 5.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from coordex.envs.env_cfg import ManagerBasedRlEnvCfg
from coordex.train.agent_cfg import PpoRunnerCfg

_TASKS: dict[str, type[TaskCfg]] = {}


@dataclass
class TaskCfg(ManagerBasedRlEnvCfg):
  """An environment config plus the PPO settings that train it."""

  agent: PpoRunnerCfg = field(default_factory=PpoRunnerCfg)
  """Runner, algorithm and network settings."""
  cpu_num_envs: int = 16
  """Worlds the CLI uses on a machine without a GPU, unless scene.num_envs is given."""

  task_name = ""  # set by registration; a class attribute, not a config field

  def __init_subclass__(cls, task: str | None = None, **kwargs: Any) -> None:
    super().__init_subclass__(**kwargs)
    if task is None:
      return
    # Re-executing the same module (a reload) may re-register its own class; anything else is a clash.
    if task in _TASKS and _qualified(_TASKS[task]) != _qualified(cls):
      raise ValueError(f"task {task!r} is already registered by {_qualified(_TASKS[task])}")
    cls.task_name = task
    _TASKS[task] = cls
    _register_gymnasium(task)


def _qualified(cls: type) -> str:
  return f"{cls.__module__}.{cls.__qualname__}"


def _load_builtin_tasks() -> None:
  import coordex_tasks  # noqa: F401  (importing registers the bundled tasks)


def list_tasks() -> list[str]:
  _load_builtin_tasks()
  return sorted(_TASKS)


def task_cfg_class(name: str) -> type[TaskCfg]:
  _load_builtin_tasks()
  if name not in _TASKS:
    raise KeyError(f"unknown task {name!r}; registered tasks: {sorted(_TASKS)}")
  return _TASKS[name]


def make_task_cfg(name: str) -> TaskCfg:
  return task_cfg_class(name)()


def _register_gymnasium(task: str) -> None:
  import gymnasium as gym

  env_id = f"coordex/{task}-v0"
  if env_id not in gym.registry:
    gym.register(id=env_id, entry_point="coordex.envs.gym_entry:make_env", kwargs={"task": task})
