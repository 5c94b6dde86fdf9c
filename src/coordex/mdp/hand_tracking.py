"""Hand-tracking terms (ManipTrans-style) over a MotionCommand whose robot is a floating hand.

Keypoints are the command's tracked bodies (palm, finger links) and sites (fingertips); a keypoint
group is a tuple of such names. The wrist (the hand's free root) follows the reference
kinematically through `KinematicRootAction`, so the policy moves only the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.action_manager import ActionTerm, ActionTermCfg
from coordex.mdp.actions import ZeroWidthAction
from coordex.mdp import state
from coordex.mdp.motion_command import MotionCommand
from coordex.utils.math import quat_apply, quat_conjugate, quat_mul, rotmat_first_two_columns


def _cmd(env: Any, command: str) -> MotionCommand:
  return env.command_manager.terms[command]


def keypoints(env: Any, names: tuple[str, ...] | None = None, command: str = "motion") -> tuple[torch.Tensor, torch.Tensor]:
  """(N, K, 3) reference and robot world positions of keypoints named among the tracked bodies and sites;
  names None: all of them, bodies then sites."""
  c = _cmd(env, command)
  ref, robot = c.keypoint_positions()
  if names is None:
    return ref, robot
  cols = c.keypoint_columns(names)
  return ref[:, cols], robot[:, cols]


def _wrist(env: Any, command: str) -> tuple[torch.Tensor, torch.Tensor]:
  entity = _cmd(env, command).cfg.entity
  return state.root_pos_w(env, entity), state.root_quat_w(env, entity)


# -- observations ----------------------------------------------------------------------------------
def keypoint_targets_w(env: Any, names: tuple[str, ...] | None = None, command: str = "motion") -> torch.Tensor:
  """Reference keypoint positions relative to the simulated wrist, in the wrist frame (3 K; names None: every
  tracked body, then every tracked site)."""
  ref, _ = keypoints(env, names, command)
  pos, quat = _wrist(env, command)
  inv = quat_conjugate(quat)[:, None].expand(-1, ref.shape[1], -1)
  return quat_apply(inv, ref - pos[:, None]).flatten(1)


def keypoint_velocity_targets(env: Any, command: str = "motion") -> torch.Tensor:
  """Reference world velocities of the tracked bodies, in the wrist frame (3 B)."""
  c = _cmd(env, command)
  _, quat = _wrist(env, command)
  vel = c.ref_body_lin_vel_w
  return quat_apply(quat_conjugate(quat)[:, None].expand(-1, vel.shape[1], -1), vel).flatten(1)


def reference_wrist_in_wrist(env: Any, command: str = "motion") -> torch.Tensor:
  """The reference wrist pose relative to the simulated wrist: position (3) and two rotation columns (6)."""
  c = _cmd(env, command)
  pos, quat = _wrist(env, command)
  lib, rows = c.library, c.rows
  inv = quat_conjugate(quat)
  rel_pos = quat_apply(inv, lib.root_pos[rows] - pos)
  rel = quat_mul(inv, lib.root_quat[rows])
  return torch.cat([rel_pos, rotmat_first_two_columns(rel)], dim=1)


def wrist_velocity_b(env: Any, entity: str = "robot", body: str | None = None) -> torch.Tensor:
  """The wrist's linear and angular velocity in the wrist frame (6): the floating hand's root, or, on a
  robot that carries the hand, its `body` (the palm link, where the floating hand's root sits)."""
  if body is None:
    return torch.cat([state.root_lin_vel_b(env, entity), state.root_ang_vel_b(env, entity)], dim=1)
  ids = env.scene[entity].body_index(body)
  if ids.numel() != 1:
    raise ValueError(f"wrist body {body!r} matches {ids.numel()} bodies of {entity!r}; give one body's name")
  lin, ang = state.body_velocity_w(env, ids)
  inv = quat_conjugate(env.sim.xquat[:, ids][:, 0])  # a tensor index: ids[0] would be read on the host
  return torch.cat([quat_apply(inv, lin[:, 0]), quat_apply(inv, ang[:, 0])], dim=1)


def keypoint_errors(env: Any, names: tuple[str, ...] | None = None, command: str = "motion") -> torch.Tensor:
  """Reference minus robot keypoint positions, world frame (3 K; names None: all): privileged, for the critic."""
  ref, robot = keypoints(env, names, command)
  return (ref - robot).flatten(1)


def keypoint_error_mm(env: Any, names: tuple[str, ...], command: str = "motion") -> torch.Tensor:
  """Mean distance of the keypoints to their references [mm] (a metric)."""
  ref, robot = keypoints(env, names, command)
  return 1000.0 * torch.linalg.norm(ref - robot, dim=-1).mean(dim=1)


# -- rewards ---------------------------------------------------------------------------------------
def keypoint_distance_exp(env: Any, names: tuple[str, ...], k: float, command: str = "motion") -> torch.Tensor:
  """exp(-k d), d the group's mean keypoint distance [m]."""
  ref, robot = keypoints(env, names, command)
  return torch.exp(-k * torch.linalg.norm(ref - robot, dim=-1).mean(dim=1))


def keypoint_velocity_exp(env: Any, command: str = "motion") -> torch.Tensor:
  """exp(-mean |v_ref - v|) over the tracked bodies' linear velocities."""
  c = _cmd(env, command)
  lin, _ = state.body_velocity_w(env, c.body_ids)
  return torch.exp(-torch.abs(c.ref_body_lin_vel_w - lin).mean(dim=(1, 2)))


def power_exp(env: Any, k: float = 10.0, entity: str = "robot") -> torch.Tensor:
  """exp(-k sum |tau q_dot|) of the entity's actuated joints."""
  ent = env.scene[entity]
  torque = env.sim.actuator_force[:, ent.actuator_ids]
  speed = env.sim.qvel[:, ent.joint_dof_adr[ent.actuator_joint_index]]
  return torch.exp(-k * torch.sum(torch.abs(torque * speed), dim=1))


# -- terminations ----------------------------------------------------------------------------------
class KeypointGroupError:
  """Fail once any keypoint group's mean error exceeds its threshold x s / 0.7, after `warmup` steps
  of the episode. s falls from 1.0 to 0.7 exponentially over `tighten_steps` control steps of the
  run (ManipTrans' exp_decay), so each threshold starts at its value / 0.7 and tightens to its value."""

  def __init__(self, env: Any, cfg: Any):
    self.env = env
    self.count = torch.zeros((), device=env.device)

  def scale(self, tighten_steps: float) -> torch.Tensor:
    return 0.7 + 0.3 * torch.exp(-5.0 * self.count / tighten_steps)

  def __call__(self, env: Any, groups: dict[str, tuple[float, tuple[str, ...]]], warmup: int = 20,
               tighten_steps: float = 128000.0, command: str = "motion") -> torch.Tensor:
    self.count += 1
    s = self.scale(tighten_steps)
    failed = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    for threshold, names in groups.values():
      ref, robot = keypoints(env, names, command)
      error = torch.linalg.norm(ref - robot, dim=-1).mean(dim=1)
      failed |= error > threshold * s / 0.7
    return failed & (env.episode_length_buf > warmup)


def unstable_hand(env: Any, entity: str = "robot", max_wrist_speed: float = 100.0, max_wrist_turn: float = 200.0,
                  max_joint_speed: float = 200.0) -> torch.Tensor:
  """The unstable-state checks: wrist linear or angular speed, or mean joint speed, beyond the bounds."""
  ent = env.scene[entity]
  d = ent.root_dof_adr
  v = env.sim.qvel
  return ((torch.linalg.norm(v[:, d : d + 3], dim=1) > max_wrist_speed)
          | (torch.linalg.norm(v[:, d + 3 : d + 6], dim=1) > max_wrist_turn)
          | (torch.abs(v[:, ent.joint_dof_adr]).mean(dim=1) > max_joint_speed))


# -- actions ---------------------------------------------------------------------------------------
class KinematicRootAction(ZeroWidthAction):
  """Zero-width term: before the physics step, writes the reference root pose (the wrist) of the frame
  before the command's (the command shows the frame to reach by the end of the step) with the
  velocity that carries it there in one control step; the root's large armature makes it coast at
  that velocity through the substeps, so the wrist lands on every reference frame. (The recorded
  velocity would miss by acceleration x dt^2: 8 mm on a WalkGrab grasp.) With `object`, the same for
  one of the library's objects (a free body: it coasts too, 1.4 mm of gravity's pull per step aside)."""

  cfg: KinematicRootActionCfg

  def __init__(self, env: Any, cfg: KinematicRootActionCfg):
    super().__init__(env, cfg)
    self._command = env.command_manager.terms[cfg.command]
    lib = self._command.library
    if cfg.object is None:
      ent = self._command._entity
      self._root = {"pos": lib.root_pos, "quat": lib.root_quat, "lin_vel": lib.root_lin_vel, "ang_vel": lib.root_ang_vel}
    else:
      if cfg.object not in lib.objects or "root_pos" not in lib.objects[cfg.object]:
        raise ValueError(f"KinematicRootAction: object {cfg.object!r} is not a free object of command "
                         f"{cfg.command!r}'s library (its objects: {sorted(lib.objects)}); list it in the command's objects")
      ent, table = env.scene[cfg.object], lib.objects[cfg.object]
      self._root = {k: table[f"root_{k}"] for k in ("pos", "quat", "lin_vel", "ang_vel")}
    self._qpos, self._dof = ent.root_qpos_adr, ent.root_dof_adr

  def apply(self) -> None:
    c, r = self._command, self._root
    a, d = self._qpos, self._dof
    # The command shows the frame to reach by the end of this step; the root starts from the one before.
    target = c.rows
    first = c.frame == 0
    start = torch.where(first, target, target - 1)
    fps = float(c.library.fps)
    quat, quat_next = r["quat"][start], r["quat"][target]
    lin = torch.where(first[:, None], r["lin_vel"][start], (r["pos"][target] - r["pos"][start]) * fps)
    # Body-frame angular velocity that turns quat into quat_next in one step: 2 log(q^-1 q_next) / dt.
    delta = quat_mul(quat_conjugate(quat), quat_next)
    delta = torch.where(delta[:, :1] < 0, -delta, delta)
    half = torch.atan2(torch.linalg.norm(delta[:, 1:], dim=1, keepdim=True), delta[:, :1])
    axis = delta[:, 1:] / torch.linalg.norm(delta[:, 1:], dim=1, keepdim=True).clamp(min=1e-12)
    ang_b = torch.where(first[:, None], quat_apply(quat_conjugate(quat), r["ang_vel"][start]), 2 * half * axis * fps)
    self.env.sim.qpos[:, a : a + 3] = r["pos"][start]
    self.env.sim.qpos[:, a + 3 : a + 7] = quat
    self.env.sim.qvel[:, d : d + 3] = lin
    self.env.sim.qvel[:, d + 3 : d + 6] = ang_b


@dataclass
class KinematicRootActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = KinematicRootAction
  command: str = "motion"
  object: str | None = None
  """None: the command's robot root (the wrist); else a free object of the command's library."""
