"""Observation terms: f(env, ...) -> (num_envs, dim)."""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import state


def base_lin_vel(env: Any, entity: str = "robot") -> torch.Tensor:
  return state.root_lin_vel_b(env, entity)


def base_ang_vel(env: Any, entity: str = "robot") -> torch.Tensor:
  return state.root_ang_vel_b(env, entity)


def projected_gravity(env: Any, entity: str = "robot") -> torch.Tensor:
  return state.projected_gravity_b(env, entity)


def joint_pos_rel(env: Any, entity: str = "robot", joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  """Joint positions relative to the entity's default pose."""
  return state.joint_pos(env, entity, joint_names) - state.default_joint_pos(env, entity, joint_names)


def joint_vel(env: Any, entity: str = "robot", joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  return state.joint_vel(env, entity, joint_names)


def last_action(env: Any, term: str | None = None) -> torch.Tensor:
  """The previous policy action (all of it, or one action term's raw slice)."""
  if term is None:
    return env.action_manager.action
  return env.action_manager.terms[term].raw_action


def generated_commands(env: Any, command: str) -> torch.Tensor:
  return env.command_manager.get(command)


def single_stage_one_hot(env: Any) -> torch.Tensor:
  """(N, 1) ones: the stage one-hot of a task with one stage (its layout matches the staged tasks')."""
  return torch.ones(env.num_envs, 1, device=env.device)
