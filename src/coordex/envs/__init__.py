"""Environments, the task registry and the rsl-rl adapter."""

from coordex.envs.env_cfg import ManagerBasedRlEnvCfg
from coordex.envs.registry import TaskCfg, list_tasks, make_task_cfg, task_cfg_class
from coordex.envs.rl_env import ManagerBasedRlEnv

__all__ = ["ManagerBasedRlEnv", "ManagerBasedRlEnvCfg", "TaskCfg", "list_tasks", "make_task_cfg", "task_cfg_class"]
