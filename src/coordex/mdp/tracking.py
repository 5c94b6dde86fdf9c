"""Motion-tracking terms over a MotionCommand: observations, rewards (BeyondMimic's exp(-e/sigma^2)
family), terminations, and the action that holds joints at the reference.

Body subsets are chosen by name among the command's tracked bodies (`body_names`, None: all).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from coordex.managers.action_manager import ActionTerm, ActionTermCfg
from coordex.mdp.actions import ZeroWidthAction
from coordex.mdp import state
from coordex.mdp.motion_command import MotionCommand
from coordex.mdp.rewards import undesired_contacts  # noqa: F401  (the tracking tasks' term)
from coordex.utils.math import (
  gravity_z_in_frame,
  quat_angle,
  quat_apply,
  quat_conjugate,
  quat_mul,
  rotmat_first_two_columns,
)


def _cmd(env: Any, command: str) -> MotionCommand:
  return env.command_manager.terms[command]


# -- observations ----------------------------------------------------------------------------------
def motion_anchor_pos_b(env: Any, command: str = "motion") -> torch.Tensor:
  """Reference anchor position in the robot anchor's frame (3)."""
  c = _cmd(env, command)
  robot_pos, robot_quat = c.robot_body_pos_w[:, c.anchor], c.robot_body_quat_w[:, c.anchor]
  return quat_apply(quat_conjugate(robot_quat), c.ref_body_pos_w[:, c.anchor] - robot_pos)


def motion_anchor_ori_b(env: Any, command: str = "motion") -> torch.Tensor:
  """Reference anchor orientation in the robot anchor's frame: first two rotation-matrix columns (6)."""
  c = _cmd(env, command)
  relative = quat_mul(quat_conjugate(c.robot_body_quat_w[:, c.anchor]), c.ref_body_quat_w[:, c.anchor])
  return rotmat_first_two_columns(relative)


def robot_body_pos_b(env: Any, command: str = "motion") -> torch.Tensor:
  """Tracked robot bodies' positions in the robot anchor's frame (3 B)."""
  c = _cmd(env, command)
  pos, quat = c.robot_body_pos_w, c.robot_body_quat_w
  inv = quat_conjugate(quat[:, c.anchor])[:, None].expand(-1, pos.shape[1], -1)
  return quat_apply(inv, pos - pos[:, c.anchor : c.anchor + 1]).flatten(1)


def robot_body_ori_b(env: Any, command: str = "motion") -> torch.Tensor:
  """Tracked robot bodies' orientations in the robot anchor's frame, two rotation columns each (6 B)."""
  c = _cmd(env, command)
  quat = c.robot_body_quat_w
  inv = quat_conjugate(quat[:, c.anchor])[:, None].expand(-1, quat.shape[1], -1)
  return rotmat_first_two_columns(quat_mul(inv, quat)).flatten(1)


def body_velocity_error(env: Any, command: str = "motion") -> torch.Tensor:
  """Reference minus robot world-frame linear and angular velocity of every tracked body (6 B)."""
  c = _cmd(env, command)
  lin, ang = body_velocity_w(env, command)
  return torch.cat([(c.ref_body_lin_vel_w - lin).flatten(1), (c.ref_body_ang_vel_w - ang).flatten(1)], dim=1)


def body_velocity_w(env: Any, command: str = "motion") -> tuple[torch.Tensor, torch.Tensor]:
  """(N, B, 3) world-frame linear velocity at the origin and angular velocity of each tracked robot body."""
  return state.body_velocity_w(env, _cmd(env, command).body_ids)


# -- rewards ---------------------------------------------------------------------------------------
def anchor_pos_error_exp(env: Any, std: float, command: str = "motion") -> torch.Tensor:
  c = _cmd(env, command)
  error = torch.sum(torch.square(c.ref_body_pos_w[:, c.anchor] - c.robot_body_pos_w[:, c.anchor]), dim=1)
  return torch.exp(-error / std**2)


def anchor_ori_error_exp(env: Any, std: float, command: str = "motion") -> torch.Tensor:
  c = _cmd(env, command)
  error = quat_angle(c.ref_body_quat_w[:, c.anchor], c.robot_body_quat_w[:, c.anchor]) ** 2
  return torch.exp(-error / std**2)


def body_pos_relative_error_exp(env: Any, std: float, command: str = "motion",
                                body_names: tuple[str, ...] | None = None) -> torch.Tensor:
  c = _cmd(env, command)
  cols = c.body_columns(body_names)
  target, _ = c.relative_targets()
  error = torch.sum(torch.square(target[:, cols] - c.robot_body_pos_w[:, cols]), dim=-1).mean(dim=1)
  return torch.exp(-error / std**2)


def body_ori_relative_error_exp(env: Any, std: float, command: str = "motion",
                                body_names: tuple[str, ...] | None = None) -> torch.Tensor:
  c = _cmd(env, command)
  cols = c.body_columns(body_names)
  _, target = c.relative_targets()
  error = (quat_angle(target[:, cols], c.robot_body_quat_w[:, cols]) ** 2).mean(dim=1)
  return torch.exp(-error / std**2)


def body_lin_vel_error_exp(env: Any, std: float, command: str = "motion",
                           body_names: tuple[str, ...] | None = None) -> torch.Tensor:
  c = _cmd(env, command)
  cols = c.body_columns(body_names)
  lin, _ = body_velocity_w(env, command)
  error = torch.sum(torch.square(c.ref_body_lin_vel_w[:, cols] - lin[:, cols]), dim=-1).mean(dim=1)
  return torch.exp(-error / std**2)


def body_ang_vel_error_exp(env: Any, std: float, command: str = "motion",
                           body_names: tuple[str, ...] | None = None) -> torch.Tensor:
  c = _cmd(env, command)
  cols = c.body_columns(body_names)
  _, ang = body_velocity_w(env, command)
  error = torch.sum(torch.square(c.ref_body_ang_vel_w[:, cols] - ang[:, cols]), dim=-1).mean(dim=1)
  return torch.exp(-error / std**2)


# -- terminations ----------------------------------------------------------------------------------
def anchor_height_error(env: Any, threshold: float, command: str = "motion") -> torch.Tensor:
  c = _cmd(env, command)
  return torch.abs(c.ref_body_pos_w[:, c.anchor, 2] - c.robot_body_pos_w[:, c.anchor, 2]) > threshold


def anchor_gravity_error(env: Any, threshold: float, command: str = "motion") -> torch.Tensor:
  """|z of gravity in the reference anchor frame - z in the robot anchor frame| above threshold."""
  c = _cmd(env, command)
  ref = gravity_z_in_frame(c.ref_body_quat_w[:, c.anchor])
  robot = gravity_z_in_frame(c.robot_body_quat_w[:, c.anchor])
  return torch.abs(ref - robot) > threshold


def body_height_error(env: Any, threshold: float, body_names: tuple[str, ...], command: str = "motion") -> torch.Tensor:
  """Any of the bodies more than `threshold` above or below its relative target's height."""
  c = _cmd(env, command)
  cols = c.body_columns(body_names)
  target, _ = c.relative_targets()
  return torch.any(torch.abs(target[:, cols, 2] - c.robot_body_pos_w[:, cols, 2]) > threshold, dim=1)


# -- actions ---------------------------------------------------------------------------------------
class ReferenceJointPositionAction(ZeroWidthAction):
  """Zero-width term: the selected joints' actuators get the motion command's reference positions
  (the fingers of a body-tracking teacher hold the demonstrated hand pose)."""

  cfg: ReferenceJointPositionActionCfg

  def __init__(self, env: Any, cfg: ReferenceJointPositionActionCfg):
    super().__init__(env, cfg)
    self._command = env.command_manager.terms[cfg.command]
    ent = env.scene[self._command.cfg.entity]
    cols, _ = ent.find_joints(cfg.joint_names)
    self.ctrl_index = ent.joint_actuators(cols, purpose=" to hold them at the reference")
    self._cols = torch.tensor(cols, device=env.device)

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self._command.ref_joint_pos[:, self._cols]


@dataclass
class ReferenceJointPositionActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = ReferenceJointPositionAction
  command: str = "motion"
  joint_names: tuple[str, ...] = field(default_factory=tuple)
