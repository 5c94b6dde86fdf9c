"""Command terms: base velocity and externally given joint targets."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from coordex.managers.command_manager import CommandTerm, CommandTermCfg
from coordex.mdp import state


class UniformVelocityCommand(CommandTerm):
  """(vx, vy, yaw rate) in the base frame, uniform in the configured ranges; some envs stand still.

  Metrics (episode means, logged at reset): `error_vel_xy` and `error_vel_yaw`, the per-step
  |command - measured|, which count the sway within each gait cycle; `error_mean_vel_xy` and
  `error_mean_vel_yaw`, the error of the mean velocity over each command's window (from one resample
  to the next), |command - mean measured|, weighted by the window's length: how well the base follows
  the command on average, the sway averaged out.
  """

  cfg: UniformVelocityCommandCfg

  def __init__(self, env: Any, cfg: UniformVelocityCommandCfg):
    super().__init__(env, cfg)
    self._command = torch.zeros(env.num_envs, 3, device=env.device)
    self.metrics = {
      "error_vel_xy": torch.zeros(env.num_envs, device=env.device),
      "error_vel_yaw": torch.zeros(env.num_envs, device=env.device),
      "error_mean_vel_xy": torch.zeros(env.num_envs, device=env.device),
      "error_mean_vel_yaw": torch.zeros(env.num_envs, device=env.device),
    }
    # The open window's summed signed error (vx, vy, yaw); the closed windows' |summed error| (xy norm,
    # yaw). Over the episode's steps (`_steps`), they give the length-weighted mean of |window mean error|.
    self._window_err = torch.zeros(env.num_envs, 3, device=env.device)
    self._closed_err = torch.zeros(env.num_envs, 2, device=env.device)
    low = [cfg.lin_vel_x[0], cfg.lin_vel_y[0], cfg.ang_vel_z[0]]
    high = [cfg.lin_vel_x[1], cfg.lin_vel_y[1], cfg.ang_vel_z[1]]
    self._low = torch.tensor(low, device=env.device)
    self._high = torch.tensor(high, device=env.device)
    self._steps = torch.zeros(env.num_envs, device=env.device)

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    log = super().reset(env_ids)
    for buf in (self._steps, self._window_err, self._closed_err):
      buf.index_fill_(0, env_ids, 0.0)
    return log

  @staticmethod
  def _abs(err: torch.Tensor) -> torch.Tensor:
    """(xy norm, |yaw|) of (vx, vy, yaw) errors."""
    return torch.stack((torch.linalg.norm(err[:, :2], dim=1), err[:, 2].abs()), dim=1)

  @property
  def command(self) -> torch.Tensor:
    return self._command

  def resample(self, env_mask: torch.Tensor) -> None:
    if self.cfg.external:
      return
    # The windows of the worlds drawing a new command close (in place: captured graphs replay these tensors).
    closing = env_mask[:, None]
    self._closed_err.add_(torch.where(closing, self._abs(self._window_err), torch.zeros_like(self._closed_err)))
    self._window_err.copy_(torch.where(closing, torch.zeros_like(self._window_err), self._window_err))
    cmd = self._low + torch.rand_like(self._command) * (self._high - self._low)
    standing = torch.rand_like(self._command[:, 0]) < self.cfg.rel_standing_envs
    cmd = torch.where(standing[:, None], torch.zeros_like(cmd), cmd)
    self._command.copy_(torch.where(env_mask[:, None], cmd, self._command))

  def update(self, dt: float) -> None:
    # Running mean over the episode of the tracking errors (reported at reset). Its own step count:
    # episode_length_buf starts at random values when training begins.
    self._steps += 1
    steps = self._steps
    lin = state.root_lin_vel_b(self.env, self.cfg.entity)[:, :2]
    ang = state.root_ang_vel_b(self.env, self.cfg.entity)[:, 2]
    err = self._command - torch.cat((lin, ang[:, None]), dim=1)
    err_xy, err_yaw = self._abs(err).unbind(1)
    self.metrics["error_vel_xy"] += (err_xy - self.metrics["error_vel_xy"]) / steps
    self.metrics["error_vel_yaw"] += (err_yaw - self.metrics["error_vel_yaw"]) / steps
    self._window_err.add_(err)
    # Closed windows and the open one, each weighted by its length: sum |window error sum| / steps.
    mean_err = (self._closed_err + self._abs(self._window_err)) / steps[:, None]
    self.metrics["error_mean_vel_xy"].copy_(mean_err[:, 0])
    self.metrics["error_mean_vel_yaw"].copy_(mean_err[:, 1])


@dataclass
class UniformVelocityCommandCfg(CommandTermCfg):
  cls: type[CommandTerm] = UniformVelocityCommand
  entity: str = "robot"
  """Entity whose base follows the command."""
  lin_vel_x: tuple[float, float] = (-1.0, 1.0)
  """Forward velocity range [m/s]."""
  lin_vel_y: tuple[float, float] = (-0.5, 0.5)
  """Lateral velocity range [m/s]."""
  ang_vel_z: tuple[float, float] = (-1.0, 1.0)
  """Yaw-rate range [rad/s]."""
  rel_standing_envs: float = 0.1
  """Fraction of resamples that command standing still."""
  external: bool = False
  """When True the command is written by someone else (a scripted operator) and never resampled."""


class JointTargetCommand(CommandTerm):
  """Joint targets that wander: a random goal per resample, approached at a bounded joint speed.

  Stands in for an operator's IK arm motion while a leg policy trains; at collection time an IK
  solver writes `command` directly (set `external=True` to stop the random goals).
  """

  cfg: JointTargetCommandCfg

  def __init__(self, env: Any, cfg: JointTargetCommandCfg):
    super().__init__(env, cfg)
    ent = env.scene[cfg.entity]
    ids, self.joint_names = ent.find_joints(cfg.joint_names)
    self.joint_index = torch.tensor(ids, device=env.device)
    self._entity = ent
    limits = ent.joint_limits[self.joint_index]
    unlimited = [n for n, (lo, hi) in zip(self.joint_names, limits.tolist()) if hi <= lo]
    if unlimited:
      raise ValueError(f"JointTargetCommand draws goals inside joint ranges; joints {unlimited} have no range")
    self._low, self._high = limits[:, 0], limits[:, 1]
    home = ent.nominal_joint_pos[self.joint_index]
    self._command = home.repeat(env.num_envs, 1)
    self.goal = self._command.clone()

  @property
  def command(self) -> torch.Tensor:
    return self._command

  def resample(self, env_mask: torch.Tensor) -> None:
    if self.cfg.external:
      return
    home = self._entity.nominal_joint_pos[self.joint_index]
    span = (self._high - self._low) * self.cfg.range_fraction
    goal = home + (torch.rand_like(self.goal) - 0.5) * span
    goal = torch.maximum(torch.minimum(goal, self._high), self._low)
    self.goal.copy_(torch.where(env_mask[:, None], goal, self.goal))

  def update(self, dt: float) -> None:
    if self.cfg.external:
      return
    step = (self.goal - self._command).clamp(-self.cfg.max_speed * dt, self.cfg.max_speed * dt)
    self._command += step

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    self._command[env_ids] = self._entity.nominal_joint_pos[self.joint_index]
    return super().reset(env_ids)


@dataclass
class JointTargetCommandCfg(CommandTermCfg):
  cls: type[CommandTerm] = JointTargetCommand
  entity: str = "robot"
  joint_names: tuple[str, ...] = field(default_factory=tuple)
  """Joints whose targets this command holds (e.g. the right arm)."""
  range_fraction: float = 0.5
  """Goals are drawn in home +- range_fraction/2 of each joint's range (clamped into the range)."""
  max_speed: float = 1.5
  """Joint speed [rad/s] at which targets move toward their goal."""
  external: bool = False
  """When True the command is written by someone else (IK) and never resampled."""
