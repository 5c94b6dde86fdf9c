"""Action terms that drive PD position actuators."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.action_manager import ActionTerm, ActionTermCfg
from coordex.scene.names import resolve_values


class JointPositionAction(ActionTerm):
  """target = offset + scale * action, written to the actuators of the selected joints."""

  cfg: JointPositionActionCfg

  def __init__(self, env: Any, cfg: JointPositionActionCfg):
    super().__init__(env, cfg)
    ent = env.scene[cfg.entity]
    joint_sel, joint_names = ent.find_joints(cfg.joint_names)
    act_of_joint = {int(j): a for a, j in enumerate(ent.actuator_joint_index.tolist())}
    missing = [n for j, n in zip(joint_sel, joint_names) if j not in act_of_joint]
    if missing:
      raise ValueError(f"joints {missing} of {cfg.entity!r} have no actuator; declare an ActuatorCfg for them")
    self.joint_index = torch.tensor(joint_sel, device=env.device)
    self.ctrl_index = ent.actuator_ids[[act_of_joint[j] for j in joint_sel]]
    self.joint_names = joint_names
    self._entity = ent
    if isinstance(cfg.scale, dict):
      per_joint = resolve_values(cfg.scale, joint_names, "joint")
      missing = [n for i, n in enumerate(joint_names) if i not in per_joint]
      if missing:
        raise ValueError(f"action scale dict leaves joints {missing} without a scale")
      self.scale = torch.tensor([per_joint[i] for i in range(len(joint_names))], device=env.device)
    else:
      self.scale = torch.full((len(joint_names),), float(cfg.scale), device=env.device)
    self.raw_action = torch.zeros(env.num_envs, len(joint_names), device=env.device)
    self.target = torch.zeros_like(self.raw_action)

  @property
  def action_dim(self) -> int:
    return len(self.joint_names)

  def process(self, actions: torch.Tensor) -> None:
    self.raw_action.copy_(actions)
    if self.cfg.clip is not None:
      actions = actions.clamp(*self.cfg.clip)
    offset = self._entity.default_joint_pos[:, self.joint_index] if self.cfg.use_default_offset else 0.0
    self.target = offset + self.scale * actions

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self.target

  def reset(self, env_ids: torch.Tensor) -> None:
    self.raw_action.index_fill_(0, env_ids, 0.0)


@dataclass
class JointPositionActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = JointPositionAction
  entity: str = "robot"
  """Entity whose actuators are driven."""
  joint_names: tuple[str, ...] = (".*",)
  """Regex patterns selecting the joints (each must have an actuator)."""
  scale: float | dict[str, float] = 1.0
  """Action-to-radian scale, one value or {pattern: value}."""
  use_default_offset: bool = True
  """Add the (per-world) default joint position, so zero action holds the home pose."""
  clip: tuple[float, float] | None = None
  """Clamp raw actions to this range before scaling (declared, so never a silent change)."""

  def __post_init__(self) -> None:
    if self.clip is not None and self.clip[0] > self.clip[1]:
      raise ValueError(f"action clip {self.clip} has low > high; give (low, high)")


class CommandedJointPositionAction(ActionTerm):
  """Zero-width term: sends a command's joint targets (e.g. arm targets from IK) to actuators."""

  cfg: CommandedJointPositionActionCfg

  def __init__(self, env: Any, cfg: CommandedJointPositionActionCfg):
    super().__init__(env, cfg)
    self._command = env.command_manager.terms[cfg.command]
    ent = env.scene[self._command.cfg.entity]
    act_of_joint = {int(j): a for a, j in enumerate(ent.actuator_joint_index.tolist())}
    self.ctrl_index = ent.actuator_ids[[act_of_joint[int(j)] for j in self._command.joint_index.tolist()]]
    self.raw_action = torch.zeros(env.num_envs, 0, device=env.device)

  @property
  def action_dim(self) -> int:
    return 0

  def process(self, actions: torch.Tensor) -> None:
    pass

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self._command.command


@dataclass
class CommandedJointPositionActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = CommandedJointPositionAction
  command: str = "arm_targets"
  """Name of a JointTargetCommand whose targets are applied."""
