"""Action terms that drive PD position actuators."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.action_manager import ActionTerm, ActionTermCfg
from coordex.scene.names import resolve_values


class JointPositionAction(ActionTerm):
  """target = offset + scale * action, written to the actuators of the selected joints.

  Optionally the target is kept inside the joints' ranges (`clip_to_joint_range`; `unclipped_target`
  keeps what the policy asked for, so a reward can penalize asking past the range) and reaches the
  actuators `delay_steps` control steps late, drawn per episode (actuation and communication latency).
  """

  cfg: JointPositionActionCfg

  def __init__(self, env: Any, cfg: JointPositionActionCfg):
    super().__init__(env, cfg)
    ent = env.scene[cfg.entity]
    joint_sel, joint_names = ent.find_joints(cfg.joint_names)
    self.ctrl_index = ent.joint_actuators(joint_sel)
    self.joint_index = torch.tensor(joint_sel, device=env.device)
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
    """What the actuators receive this step (after clipping and delay)."""
    self.unclipped_target = torch.zeros_like(self.raw_action)
    """offset + scale * action before `clip_to_joint_range`."""
    limits = ent.joint_limits[self.joint_index]
    if cfg.clip_to_joint_range:
      unlimited = [n for n, (lo, hi) in zip(joint_names, limits.tolist()) if hi <= lo]
      if unlimited:
        raise ValueError(f"clip_to_joint_range needs joint ranges; joints {unlimited} have none")
    self.range_low, self.range_high = limits[:, 0], limits[:, 1]
    """The selected joints' ranges (what clip_to_joint_range keeps targets inside)."""
    low, high = cfg.delay_steps
    # Ring of the last max-delay targets, newest first: row d is the target of d steps ago.
    self._history = torch.zeros(high + 1, env.num_envs, len(joint_names), device=env.device)
    self.delay = torch.full((env.num_envs,), low, dtype=torch.long, device=env.device)
    """Per-world delay [control steps] of this episode."""
    self._rows = torch.arange(env.num_envs, device=env.device)

  @property
  def action_dim(self) -> int:
    return len(self.joint_names)

  def _offset(self) -> torch.Tensor | float:
    return self._entity.default_joint_pos[:, self.joint_index] if self.cfg.use_default_offset else 0.0

  def process(self, actions: torch.Tensor) -> None:
    self.raw_action.copy_(actions)
    if self.cfg.clip is not None:
      actions = actions.clamp(*self.cfg.clip)
    target = self._offset() + self.scale * actions
    self.unclipped_target.copy_(target)
    if self.cfg.clip_to_joint_range:
      target = torch.maximum(torch.minimum(target, self.range_high), self.range_low)
    if self._history.shape[0] == 1:
      self.target.copy_(target)
      return
    self._history[1:] = self._history[:-1].clone()
    self._history[0] = target
    self.target.copy_(self._history[self.delay, self._rows])

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self.target

  def reset(self, env_ids: torch.Tensor) -> None:
    self.raw_action.index_fill_(0, env_ids, 0.0)
    # A new episode's delayed steps send the zero-action target (the home pose), never the last episode's.
    home = self._offset()
    home = home[env_ids] if isinstance(home, torch.Tensor) else torch.zeros_like(self.target[env_ids])
    self._history[:, env_ids] = home
    low, high = self.cfg.delay_steps
    if high > low:
      self.delay[env_ids] = torch.randint(low, high + 1, (env_ids.numel(),), device=self.delay.device)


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
  clip_to_joint_range: bool = False
  """Keep each joint target inside its joint's range (a bounded action); pair it with a penalty on
  `unclipped_target` (mdp.action_target_out_of_range) so the policy learns not to ask past it."""
  delay_steps: tuple[int, int] = (0, 0)
  """Targets reach the actuators this many control steps late, drawn per episode from [low, high]."""

  def __post_init__(self) -> None:
    if self.clip is not None and self.clip[0] > self.clip[1]:
      raise ValueError(f"action clip {self.clip} has low > high; give (low, high)")
    low, high = self.delay_steps
    if not (0 <= low <= high) or int(low) != low or int(high) != high:
      raise ValueError(f"delay_steps {self.delay_steps} must be whole control steps with 0 <= low <= high")


class ZeroWidthAction(ActionTerm):
  """A term that takes no slice of the policy action: it writes what a command or reference says."""

  def __init__(self, env: Any, cfg: ActionTermCfg):
    super().__init__(env, cfg)
    self.raw_action = torch.zeros(env.num_envs, 0, device=env.device)

  @property
  def action_dim(self) -> int:
    return 0

  def process(self, actions: torch.Tensor) -> None:
    pass


class CommandedJointPositionAction(ZeroWidthAction):
  """Zero-width term: sends a command's joint targets (e.g. arm targets from IK) to actuators."""

  cfg: CommandedJointPositionActionCfg

  def __init__(self, env: Any, cfg: CommandedJointPositionActionCfg):
    super().__init__(env, cfg)
    self._command = env.command_manager.terms[cfg.command]
    ent = env.scene[self._command.cfg.entity]
    self.ctrl_index = ent.joint_actuators(self._command.joint_index.tolist())

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self._command.command


@dataclass
class CommandedJointPositionActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = CommandedJointPositionAction
  command: str = "arm_targets"
  """Name of a JointTargetCommand whose targets are applied."""
