"""Termination terms: f(env, ...) -> (num_envs,) bool."""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import state


def time_out(env: Any) -> torch.Tensor:
  return env.episode_length_buf >= env.max_episode_length


def bad_orientation(env: Any, limit_angle: float, entity: str = "robot") -> torch.Tensor:
  """Base tilted more than limit_angle (rad) from upright."""
  gravity = state.projected_gravity_b(env, entity)
  return torch.acos((-gravity[:, 2]).clamp(-1.0, 1.0)) > limit_angle


def root_height_below(env: Any, minimum_height: float, entity: str = "robot") -> torch.Tensor:
  return state.root_pos_w(env, entity)[:, 2] < minimum_height


def joint_pos_out_of_bounds(env: Any, bounds: tuple[float, float], entity: str, joint_names: tuple[str, ...]) -> torch.Tensor:
  q = state.joint_pos(env, entity, joint_names)
  return ((q < bounds[0]) | (q > bounds[1])).any(dim=1)


def illegal_contact(env: Any, sensors: tuple[str, ...]) -> torch.Tensor:
  """Any of the given contact sensors touches (e.g. torso or knees on the ground)."""
  found = torch.stack([env.sim.sensordata[:, env.scene.sensor(s).adr] > 0 for s in sensors], dim=1)
  return found.any(dim=1)


def fell(env: Any, limit_angle: float, minimum_height: float, entity: str = "robot") -> torch.Tensor:
  """The base tilted more than limit_angle [rad] from upright, or sank below minimum_height [m]."""
  return bad_orientation(env, limit_angle, entity) | root_height_below(env, minimum_height, entity)
