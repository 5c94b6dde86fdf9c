"""Reward terms: f(env, ...) -> (num_envs,). Weights and the step dt are applied by the manager."""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import state


def is_alive(env: Any) -> torch.Tensor:
  return (~env.termination_manager.terminated).float()


def is_terminated(env: Any) -> torch.Tensor:
  """1 on failure terminations (not time-outs): use a negative weight to penalize them."""
  return env.termination_manager.terminated.float()


def track_lin_vel_xy_exp(env: Any, std: float, command: str = "base_velocity", entity: str = "robot") -> torch.Tensor:
  cmd = env.command_manager.get(command)
  error = torch.sum(torch.square(cmd[:, :2] - state.root_lin_vel_b(env, entity)[:, :2]), dim=1)
  return torch.exp(-error / std**2)


def track_ang_vel_z_exp(env: Any, std: float, command: str = "base_velocity", entity: str = "robot") -> torch.Tensor:
  cmd = env.command_manager.get(command)
  error = torch.square(cmd[:, 2] - state.root_ang_vel_b(env, entity)[:, 2])
  return torch.exp(-error / std**2)


def lin_vel_z_l2(env: Any, entity: str = "robot") -> torch.Tensor:
  return torch.square(state.root_lin_vel_b(env, entity)[:, 2])


def ang_vel_xy_l2(env: Any, entity: str = "robot") -> torch.Tensor:
  return torch.sum(torch.square(state.root_ang_vel_b(env, entity)[:, :2]), dim=1)


def flat_orientation_l2(env: Any, entity: str = "robot") -> torch.Tensor:
  return torch.sum(torch.square(state.projected_gravity_b(env, entity)[:, :2]), dim=1)


def _capped(value: torch.Tensor, max_value: float | None) -> torch.Tensor:
  return value if max_value is None else value.clamp(max=max_value)


def action_rate_l2(env: Any, max_value: float | None = None) -> torch.Tensor:
  """|a_t - a_t-1|^2 of the policy action, capped at max_value if given."""
  am = env.action_manager
  return _capped(torch.sum(torch.square(am.action - am.prev_action), dim=1), max_value)


def joint_vel_l2(env: Any, entity: str = "robot", joint_names: tuple[str, ...] | None = None,
                 max_value: float | None = None) -> torch.Tensor:
  """sum q_dot^2 over the joints, capped at max_value if given."""
  return _capped(torch.sum(torch.square(state.joint_vel(env, entity, joint_names)), dim=1), max_value)


def joint_acc_l2(env: Any, entity: str = "robot", joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  return torch.sum(torch.square(env.sim.qacc[:, env.scene[entity].joint_columns(joint_names).dof]), dim=1)


def action_target_out_of_range(env: Any, term: str = "joint_pos") -> torch.Tensor:
  """How far a JointPositionAction's requested targets lie outside their joints' ranges [rad], summed."""
  action = env.action_manager.terms[term]
  target = action.unclipped_target
  return torch.sum((action.range_low - target).clamp(min=0) + (target - action.range_high).clamp(min=0), dim=1)


def action_target_out_of_range_fraction(env: Any, term: str = "joint_pos") -> torch.Tensor:
  """Share of a JointPositionAction's joints whose requested target lies outside the joint range."""
  action = env.action_manager.terms[term]
  target = action.unclipped_target
  return ((target < action.range_low) | (target > action.range_high)).float().mean(dim=1)


def joint_torques_l2(env: Any, entity: str = "robot") -> torch.Tensor:
  return torch.sum(torch.square(env.sim.actuator_force[:, env.scene[entity].actuator_ids]), dim=1)


def joint_pos_limits(env: Any, entity: str = "robot", margin: float = 0.0) -> torch.Tensor:
  """How far joints are past their limits (shrunk by `margin` rad), summed."""
  ent = env.scene[entity]
  q = state.joint_pos(env, entity)
  low, high = ent.joint_limits[:, 0] + margin, ent.joint_limits[:, 1] - margin
  limited = ent.joint_limits[:, 1] > ent.joint_limits[:, 0]
  violation = (low - q).clamp(min=0) + (q - high).clamp(min=0)
  return torch.sum(violation * limited, dim=1)


def joint_deviation_l1(env: Any, entity: str = "robot", joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  deviation = state.joint_pos(env, entity, joint_names) - state.default_joint_pos(env, entity, joint_names)
  return torch.sum(torch.abs(deviation), dim=1)


def joint_pos_target_l2(env: Any, target: float, entity: str, joint_names: tuple[str, ...]) -> torch.Tensor:
  q = state.joint_pos(env, entity, joint_names)
  return torch.sum(torch.square(q - target), dim=1)


def base_height_l2(env: Any, target: float, entity: str = "robot") -> torch.Tensor:
  return torch.square(state.root_pos_w(env, entity)[:, 2] - target)


def contact_found(env: Any, sensor: str) -> torch.Tensor:
  """1 where the contact sensor sees any contact."""
  s = env.scene.sensor(sensor)
  return (env.sim.sensordata[:, s.adr] > 0).float()


class FeetAirTime:
  """Reward each foot's swing duration (minus threshold) at touch-down, while motion is commanded.

  A class term: it keeps per-foot air timers between steps. Params: sensors (foot contact sensor
  names), threshold (s), command (velocity command name).
  """

  def __init__(self, env: Any, cfg: Any):
    n_feet = len(cfg.params["sensors"])
    self.air = torch.zeros(env.num_envs, n_feet, device=env.device)
    self.was_contact = torch.ones(env.num_envs, n_feet, dtype=torch.bool, device=env.device)
    self.adrs = torch.tensor([env.scene.sensor(s).adr for s in cfg.params["sensors"]], device=env.device)

  def __call__(self, env: Any, sensors: tuple[str, ...], threshold: float, command: str = "base_velocity"):
    contact = env.sim.sensordata[:, self.adrs] > 0
    first_contact = contact & ~self.was_contact
    self.air += env.step_dt
    reward = torch.sum((self.air - threshold) * first_contact, dim=1)
    # In place, so that a captured step keeps updating the timers it reads.
    self.air.masked_fill_(contact, 0.0)
    self.was_contact.copy_(contact)
    moving = torch.linalg.norm(env.command_manager.get(command)[:, :2], dim=1) > 0.1
    return reward * moving

  def reset(self, env_ids: torch.Tensor) -> None:
    self.air.index_fill_(0, env_ids, 0.0)
    self.was_contact.index_fill_(0, env_ids, True)


def termination_flag(env: Any, name: str) -> torch.Tensor:
  """1 on the step the termination term `name` fires (its value this step, whether or not it is the
  episode's end reason): e.g. a success bonus or a fall penalty."""
  return env.termination_manager.term_values[name].float()


def time_out_flag(env: Any, unless_metric: str | None = None) -> torch.Tensor:
  """1 on the step an episode is truncated by a time-out (and neither failed nor succeeded). With
  `unless_metric` (a reduce="last" 0/1 metric such as a task's `success`), not in episodes where that
  metric read 1 on the step before: a success that does not end the episode is not a time-out failure."""
  flag = env.termination_manager.time_outs.float()
  if unless_metric is None:
    return flag
  sums = env.metrics_manager.sums
  if unless_metric not in sums:
    raise ValueError(f"time_out_flag: unless_metric={unless_metric!r} is not a metric; metrics: {list(sums)}")
  return flag * (sums[unless_metric] <= 0.0).float()


def undesired_contacts(env: Any, sensors: tuple[str, ...], threshold: float = 1.0) -> torch.Tensor:
  """How many of the contact sensors feel more than `threshold` newtons."""
  return torch.stack([state.contact_force(env, name) > threshold for name in sensors], dim=1).float().sum(dim=1)


def upright(env: Any, std: float, entity: str = "robot") -> torch.Tensor:
  """exp(-|g_xy|^2 / std^2), g the gravity direction in the base frame."""
  return torch.exp(-torch.sum(torch.square(state.projected_gravity_b(env, entity)[:, :2]), dim=1) / std**2)


def excess_speed(env: Any, axis: str, limit: float, max_excess: float = 5.0, entity: str = "robot") -> torch.Tensor:
  """clip(|v| - limit, 0, max_excess) of the base-frame velocity along `axis`: "x", "y" (linear) or
  "yaw" (angular about z). Use with a negative weight."""
  if axis == "yaw":
    v = state.root_ang_vel_b(env, entity)[:, 2]
  else:
    v = state.root_lin_vel_b(env, entity)[:, {"x": 0, "y": 1}[axis]]
  return (torch.abs(v) - limit).clamp(0.0, max_excess)


def feet_slip(env: Any, sensors: tuple[str, ...], bodies: tuple[str, ...], threshold: float = 1.0,
              entity: str = "robot", max_value: float | None = None) -> torch.Tensor:
  """sum over the feet of 1[contact > threshold N] |v_xy| of the foot: sliding while on the ground.
  sensors and bodies pair up (one foot each); capped at max_value if given."""
  contact = torch.stack([state.contact_force(env, s) > threshold for s in sensors], dim=1)
  lin, _ = state.body_velocity_w(env, env.scene[entity].body_index(tuple(bodies)))
  return _capped((contact.float() * torch.linalg.norm(lin[..., :2], dim=-1)).sum(dim=1), max_value)


class JointTargetRateL2:
  """sum (u_t - u_t-1)^2 over the joint targets of the given action terms (for frozen-prior latent
  actions, the decoded targets: the paper's joint action rate). 0 on an episode's first step.
  Params: terms (action terms with a `target` tensor), max_value (a cap, optional)."""

  def __init__(self, env: Any, cfg: Any):
    names = tuple(cfg.params["terms"])
    for name in names:
      if not isinstance(getattr(env.action_manager.terms[name], "target", None), torch.Tensor):
        raise ValueError(f"JointTargetRateL2: action term {name!r} has no joint target tensor")
    self._previous = torch.zeros_like(self._targets(env, names))
    self._fresh = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)

  @staticmethod
  def _targets(env: Any, names: tuple[str, ...]) -> torch.Tensor:
    return torch.cat([env.action_manager.terms[n].target for n in names], dim=1)

  def __call__(self, env: Any, terms: tuple[str, ...], max_value: float | None = None) -> torch.Tensor:
    target = self._targets(env, tuple(terms))
    rate = torch.where(self._fresh, 0.0, _capped(torch.sum(torch.square(target - self._previous), dim=1), max_value))
    self._previous.copy_(target)
    self._fresh.fill_(False)
    return rate

  def reset(self, env_ids: torch.Tensor) -> None:
    self._fresh.index_fill_(0, env_ids, True)
