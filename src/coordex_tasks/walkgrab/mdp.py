"""WalkGrab's own terms: where the robot should walk, its success, and what the evaluation records.
The hand-object terms are coordex.mdp.hand_object's."""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import hand_object, state
from coordex.mdp.hand_object import HandObjectCfg
from coordex.utils.math import quat_yaw


def root_position_target(env: Any, target: tuple[float, float], entity: str = "robot") -> torch.Tensor:
  """exp(-|root xy - target|^2)."""
  xy = state.root_pos_w(env, entity)[:, :2]
  return torch.exp(-torch.sum(torch.square(xy - state.constant(target, env.device)), dim=1))


def heading_forward(env: Any, std: float, entity: str = "robot") -> torch.Tensor:
  """exp(-yaw^2 / std^2): the walking direction is world +x."""
  return torch.exp(-torch.square(quat_yaw(state.root_quat_w(env, entity)) / std))


def root_y_below_zero(env: Any, limit: float = 0.5, entity: str = "robot") -> torch.Tensor:
  """clip(-y, 0, limit): how far the root strays toward the table side of the walking line [m]."""
  return (-state.root_pos_w(env, entity)[:, 1]).clamp(0.0, limit)


def walkgrab_success(env: Any, hand: HandObjectCfg, x: float, min_lift: float = 0.02) -> torch.Tensor:
  """(N,) bool, paper tab:task_success: root x > x (the success line), the bottle lifted more than min_lift,
  and grasped."""
  past = state.root_pos_w(env, hand.entity)[:, 0] > x
  return past & hand_object.lifted_grasp(env, hand, min_lift)


def success_reward(env: Any, hand: HandObjectCfg, x: float, min_lift: float = 0.02) -> torch.Tensor:
  """1 on every step the success condition holds (the episode goes on: carrying on is rewarded)."""
  return walkgrab_success(env, hand, x, min_lift).float()


def stopped_near_object(env: Any, hand: HandObjectCfg, speed: float = 0.1, distance: float = 0.5) -> torch.Tensor:
  """1 while the robot's forward speed (base frame) is below `speed` with its root within `distance` of the
  object along x and the object not grasped: stopping to grasp (the paper's Stop, with reduce="max"), not
  slowing down while carrying it."""
  near = torch.abs(state.root_pos_w(env, hand.entity)[:, 0] - state.root_pos_w(env, hand.object)[:, 0]) < distance
  slow = state.root_lin_vel_b(env, hand.entity)[:, 0] < speed
  return (near & slow & ~hand_object.grasped(env, hand)).float()


def root_x(env: Any, entity: str = "robot") -> torch.Tensor:
  """The root's x [m] (reduce="max": how far the episode got)."""
  return state.root_pos_w(env, entity)[:, 0]


def forward_velocity_vs_distance(env: Any, hand: HandObjectCfg) -> tuple[torch.Tensor, torch.Tensor]:
  """The velocity profile's sample: (x_robot - x_object, forward velocity in the base frame)."""
  d = state.root_pos_w(env, hand.entity)[:, 0] - state.root_pos_w(env, hand.object)[:, 0]
  return d, state.root_lin_vel_b(env, hand.entity)[:, 0]
