"""OpenFridge's own terms: the door's angle and speed, the held-open counter, success, backing away
(paper tab:rew-fridge, tab:task_success). The hand-handle terms are coordex.mdp.hand_object's with the
fridge's handle point as the object (`HandObjectCfg(object="fridge", object_site="handle_grasp")`).

c, the contact predicate of tab:rew-fridge, is "at least one fingertip presses on the door or its handle
with more than 1 N" (`hand_object.any_contact`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from coordex.mdp import hand_object, state
from coordex.mdp.hand_object import HandObjectCfg


@dataclass(frozen=True)
class DoorCfg:
  """The door joint and the angles of tab:task_success."""

  entity: str = "fridge"
  joint: str = "hinge"
  success_angle: float = math.radians(60.0)
  held_angle: float = math.radians(35.0)
  """The held-open counter runs while the door is at least this far open with a fingertip pressing."""
  held_steps: int = 30
  """Held-open control steps the success needs."""


def door_angle(env: Any, door: DoorCfg) -> torch.Tensor:
  """(N,) the door's opening angle [rad] (0 closed)."""
  return state.joint_pos(env, door.entity, (door.joint,))[:, 0]


def door_speed(env: Any, door: DoorCfg) -> torch.Tensor:
  """(N,) the door's opening speed [rad/s] (negative while it closes)."""
  return state.joint_vel(env, door.entity, (door.joint,))[:, 0]


def door_state(env: Any, door: DoorCfg) -> torch.Tensor:
  """(N, 2) the door joint's angle and speed (the observation's door joint state)."""
  return torch.stack([door_angle(env, door), door_speed(env, door)], dim=1)


def door_angle_deg(env: Any, door: DoorCfg) -> torch.Tensor:
  """(N,) the door angle in degrees (the evaluation's unit)."""
  return torch.rad2deg(door_angle(env, door))


class HeldOpen:
  """Control steps this episode with the door held open (angle >= held_angle and a fingertip pressing).
  The counter only grows (tab:task_success's held-open counter), unless `consecutive`: then it counts
  the current hold and returns to 0 when the hold breaks. Each class term that needs it keeps its own
  (they see the same states)."""

  consecutive: bool = False

  def __init__(self, env: Any, cfg: Any):
    self.steps = torch.zeros(env.num_envs, device=env.device)

  def update(self, env: Any, hand: HandObjectCfg, door: DoorCfg) -> torch.Tensor:
    held = ((door_angle(env, door) >= door.held_angle) & hand_object.any_contact(env, hand)).float()
    self.steps += held
    if self.consecutive:
      self.steps *= held
    return self.steps

  def succeeded(self, env: Any, hand: HandObjectCfg, door: DoorCfg) -> torch.Tensor:
    """(N,) bool, tab:task_success: the door at least success_angle open, held open held_steps steps."""
    return (self.update(env, hand, door) >= door.held_steps) & (door_angle(env, door) >= door.success_angle)

  def reset(self, env_ids: torch.Tensor) -> None:
    self.steps.index_fill_(0, env_ids, 0.0)


class DoorHeldOpenReward(HeldOpen):
  """clip(seconds of the current hold / seconds, 0, 1), tab:rew-fridge's clip(secs(angle >= 35 deg and c)
  / 1, 0, 1). Like sustained grasp's secs(.), it counts the hold in progress: a door let go (or fallen
  below 35 degrees) pays nothing until it is held again. Params: hand, door, seconds."""

  consecutive = True

  def __call__(self, env: Any, hand: HandObjectCfg, door: DoorCfg, seconds: float = 1.0) -> torch.Tensor:
    return (self.update(env, hand, door) * env.step_dt / seconds).clamp(0.0, 1.0)


class SuccessReward(HeldOpen):
  """1 on every step the success condition holds (the episode goes on). Params: hand, door."""

  def __call__(self, env: Any, hand: HandObjectCfg, door: DoorCfg) -> torch.Tensor:
    return self.succeeded(env, hand, door).float()


class HeldOpenSeconds(HeldOpen):
  """The held-open time so far [s] (reduce="last": the episode's). Params: hand, door."""

  def __call__(self, env: Any, hand: HandObjectCfg, door: DoorCfg) -> torch.Tensor:
    return self.update(env, hand, door) * env.step_dt


def _contact(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  return hand_object.any_contact(env, hand).float()


def door_open_amount(env: Any, hand: HandObjectCfg, door: DoorCfg) -> torch.Tensor:
  """clip(angle / success_angle, 0, 1) c."""
  return (door_angle(env, door) / door.success_angle).clamp(0.0, 1.0) * _contact(env, hand)


def door_open_progress(env: Any, hand: HandObjectCfg, door: DoorCfg, speed: float = 0.02) -> torch.Tensor:
  """clip(max(theta_dot, 0) / speed, 0, 1) c, theta_dot in rad/s as the paper prints it."""
  return (door_speed(env, door).clamp(min=0.0) / speed).clamp(max=1.0) * _contact(env, hand)


def door_closing(env: Any, door: DoorCfg, speed: float = 0.02) -> torch.Tensor:
  """clip(max(-theta_dot, 0) / speed, 0, 1): the door swinging shut. Negative weight."""
  return ((-door_speed(env, door)).clamp(min=0.0) / speed).clamp(max=1.0)


def backward_progress(env: Any, hand: HandObjectCfg, speed: float = 0.10) -> torch.Tensor:
  """clip(v_back / speed, 0, 1) c, v_back the backward speed in the base frame (-v_x)."""
  v_back = -state.root_lin_vel_b(env, hand.entity)[:, 0]
  return (v_back / speed).clamp(0.0, 1.0) * _contact(env, hand)


def hand_far(env: Any, hand: HandObjectCfg, distance: float = 0.6) -> torch.Tensor:
  """(N,) bool: the palm more than `distance` from the handle point (the robot let go and walked off)."""
  return hand_object.palm_distance(env, hand) > distance


class BackwardDistance:
  """How far the root has backed away from where the episode started, along the start heading's -x
  (world) [m] (reduce="max")."""

  def __init__(self, env: Any, cfg: Any):
    self._start = torch.zeros(env.num_envs, device=env.device)
    self._fresh = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)

  def __call__(self, env: Any, entity: str = "robot") -> torch.Tensor:
    x = state.root_pos_w(env, entity)[:, 0]
    self._start.copy_(torch.where(self._fresh, x, self._start))
    self._fresh.fill_(False)
    return self._start - x

  def reset(self, env_ids: torch.Tensor) -> None:
    self._fresh.index_fill_(0, env_ids, True)
