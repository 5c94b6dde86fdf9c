"""WalkPickTurn's own terms: the three stage gates (paper App. B, "Stage Decomposition"), the turn, and
the stage-0 hand preparation above the cube. The hand-object terms are coordex.mdp.hand_object's; the
stages, snapshots and resets are coordex.mdp.nodemo_rsi's.

Every term takes the task's `HandObjectCfg` (`hand`): the cube, the WUJI fingertips and palm, and the
grasp predicate of tab:task_success (nearest fingertip within 8 cm, one fingertip pressing > 1 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from coordex.mdp import hand_object, manipulation, nodemo_rsi, state
from coordex.mdp.hand_object import HandObjectCfg
from coordex.utils.math import quat_yaw, wrap_to_pi


@dataclass(frozen=True)
class StageGateCfg:
  """The thresholds of the stage gates (App. B; the paper's numbers unless a field says otherwise)."""

  target_heading: float = math.pi
  """World yaw the robot turns to [rad]: it starts facing the table (+x) and turns away from it."""
  heading_tolerance: float = 0.4
  """Turn complete below this heading error [rad]."""
  min_lift: float = 0.10
  """Grasp-and-lift complete above this lift [m]."""
  hand_height: float = 0.3
  """Stage 0: the mean height of palm and fingertips above the cube within (0, hand_height] [m]."""
  hand_horizontal: float = 0.10
  """Stage 0: the mean horizontal palm/fingertip-cube distance below this [m]."""
  hand_open: float = 0.2
  """Stage 0: the hand is open, its finger joints' mean |q - q_open| below this [rad] (chosen; the paper
  does not give it)."""
  foot_stagger: float = 0.4
  """Stage 0: the feet's fore-aft offset in the heading frame below this [m]."""
  feet: tuple[str, str] = ("left_ankle_roll_link", "right_ankle_roll_link")
  table_sensors: tuple[str, ...] = ()
  """Robot-table contact sensors; stage 0 needs all of them below table_force."""
  table_force: float = 5.0
  """The paper's "no table collision" read as every table sensor at or below this [N] (chosen, as the
  table-contact penalty's 5 N)."""


def heading_error(env: Any, target: float, entity: str = "robot") -> torch.Tensor:
  """(N,) |wrap(yaw - target)| [rad]."""
  return torch.abs(wrap_to_pi(quat_yaw(state.root_quat_w(env, entity)) - target))


def heading_error_deg(env: Any, target: float, entity: str = "robot") -> torch.Tensor:
  """(N,) heading_error in degrees (the paper's evaluation unit)."""
  return torch.rad2deg(heading_error(env, target, entity))


def hand_open_deviation(env: Any, hand: HandObjectCfg, joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  """(N,) mean |q - q_open| of the finger joints [rad] (q_open: the entity's default pose, the open hand)."""
  q = state.joint_pos(env, hand.entity, joint_names)
  return torch.abs(q - state.default_joint_pos(env, hand.entity, joint_names)).mean(dim=1)


def hand_prepared(env: Any, hand: HandObjectCfg, gates: StageGateCfg, finger_joints: tuple[str, ...]) -> torch.Tensor:
  """(N,) bool, stage 0's gate: the open hand above the cube, the feet in a stable stance, no table contact."""
  points = hand_object.hand_points(env, hand)
  cube = state.root_pos_w(env, hand.object)
  height = points[..., 2].mean(dim=1) - cube[:, 2]
  horizontal = torch.linalg.norm(points[..., :2] - cube[:, None, :2], dim=-1).mean(dim=1)
  ok = (height > 0.0) & (height <= gates.hand_height) & (horizontal < gates.hand_horizontal)
  ok &= hand_open_deviation(env, hand, finger_joints) < gates.hand_open
  ok &= foot_stagger(env, gates.feet, hand.entity) < gates.foot_stagger
  for sensor in gates.table_sensors:
    ok &= state.contact_force(env, sensor) <= gates.table_force
  return ok


def foot_stagger(env: Any, feet: tuple[str, str], entity: str = "robot") -> torch.Tensor:
  """(N,) the fore-aft offset between the two feet along the robot's heading [m]."""
  ids = env.scene[entity].body_index(tuple(feet))
  delta = env.sim.xpos[:, ids][:, 0, :2] - env.sim.xpos[:, ids][:, 1, :2]
  yaw = quat_yaw(state.root_quat_w(env, entity))
  return torch.abs(delta[:, 0] * torch.cos(yaw) + delta[:, 1] * torch.sin(yaw))


def lifted(env: Any, hand: HandObjectCfg, gates: StageGateCfg) -> torch.Tensor:
  """(N,) bool, stage 1's gate: grasped with the cube more than min_lift above its rest height."""
  return hand_object.lifted_grasp(env, hand, gates.min_lift)


def turned(env: Any, hand: HandObjectCfg, gates: StageGateCfg) -> torch.Tensor:
  """(N,) bool, stage 2's gate and the task's success: still holding the cube up, facing the target."""
  return lifted(env, hand, gates) & (heading_error(env, gates.target_heading, hand.entity) < gates.heading_tolerance)


def stage_gate(env: Any, stage: torch.Tensor, hand: HandObjectCfg, gates: StageGateCfg,
               finger_joints: tuple[str, ...]) -> torch.Tensor:
  """The StageCommand's gate: whether each world's current stage (0 prepare, 1 lift, 2 turn) is complete."""
  done = torch.stack([hand_prepared(env, hand, gates, finger_joints), lifted(env, hand, gates),
                      turned(env, hand, gates)], dim=1)
  return done.gather(1, stage.clamp(max=2)[:, None]).squeeze(1)


# -- rewards ------------------------------------------------------------------------------------------------


def turn_alignment(env: Any, target: float, entity: str = "robot") -> torch.Tensor:
  """-|heading error| to the target heading [rad] (the paper's -|dpsi|, positive weight)."""
  return -heading_error(env, target, entity)


def heading_to_object(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(dpsi / pi)^2, dpsi the yaw from the robot's heading to the direction of the cube. Negative weight."""
  to_cube = state.root_pos_w(env, hand.object)[:, :2] - state.root_pos_w(env, hand.entity)[:, :2]
  bearing = torch.atan2(to_cube[:, 1], to_cube[:, 0])
  d = wrap_to_pi(bearing - quat_yaw(state.root_quat_w(env, hand.entity)))
  return torch.square(d / math.pi)


def robot_object_distance(env: Any, hand: HandObjectCfg, distance: float = 0.5) -> torch.Tensor:
  """exp(-4 (d - distance)^2), d the horizontal root-cube distance [m]."""
  d = torch.linalg.norm(state.root_pos_w(env, hand.object)[:, :2] - state.root_pos_w(env, hand.entity)[:, :2], dim=1)
  return torch.exp(-4.0 * torch.square(d - distance))


def _prep_error(env: Any, hand: HandObjectCfg, height: float) -> torch.Tensor:
  """(N, 3) mean of palm and fingertips minus the preparation point `height` above the cube."""
  target = state.root_pos_w(env, hand.object) + state.constant((0.0, 0.0, height), env.device)
  return hand_object.hand_points(env, hand).mean(dim=1) - target


def hand_target_pose(env: Any, hand: HandObjectCfg, height: float = 0.10) -> torch.Tensor:
  """exp(-25 |p_hand - p*|^2): p_hand the mean of palm and fingertips, p* `height` above the cube."""
  return torch.exp(-25.0 * torch.sum(torch.square(_prep_error(env, hand, height)), dim=1))


def prep_region_penalty(env: Any, hand: HandObjectCfg, height: float = 0.10) -> torch.Tensor:
  """1 - exp(-(60 e_xy^2 + 20 e_z^2)), e = p_hand - p* as in hand_target_pose. Negative weight."""
  e = _prep_error(env, hand, height)
  return 1.0 - torch.exp(-(60.0 * torch.sum(torch.square(e[:, :2]), dim=1) + 20.0 * torch.square(e[:, 2])))


def hand_flat(env: Any, hand: HandObjectCfg, std: float = 0.8) -> torch.Tensor:
  """1 - exp(-(a / std)^2), a the angle between the palm's normal and straight down (palm over the cube,
  facing it). Negative weight."""
  pid = env.scene[hand.entity].body_index(hand.palm_body)
  normal = env.sim.xmat[:, pid][:, 0] @ state.constant(hand.palm_normal, env.device)
  cos = -normal[:, 2] / (torch.linalg.norm(normal, dim=1) + 1e-9)
  return 1.0 - torch.exp(-torch.square(torch.acos(cos.clamp(-1.0, 1.0)) / std))


class KeepHandOpen:
  """exp(-6 dev) + 5 clip(dev_t-1 - dev_t, 0, 0.02): dev the finger joints' mean |q - q_open| [rad]; the
  second part pays for opening back up (the paper's "+5 prog"). Params: hand, joint_names."""

  def __init__(self, env: Any, cfg: Any):
    self._previous = torch.zeros(env.num_envs, device=env.device)
    self._fresh = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)

  def __call__(self, env: Any, hand: HandObjectCfg, joint_names: tuple[str, ...]) -> torch.Tensor:
    dev = hand_open_deviation(env, hand, joint_names)
    progress = torch.where(self._fresh, 0.0, self._previous - dev).clamp(0.0, 0.02)
    self._previous.copy_(dev)
    self._fresh.fill_(False)
    return torch.exp(-6.0 * dev) + 5.0 * progress

  def reset(self, env_ids: torch.Tensor) -> None:
    self._fresh.index_fill_(0, env_ids, True)


def _lift_gate(env: Any, hand: HandObjectCfg, min_lift: float) -> torch.Tensor:
  return (hand_object.lift(env, hand) > min_lift).float()


def lifted_fingertip_contact(env: Any, hand: HandObjectCfg, min_lift: float = 0.01) -> torch.Tensor:
  """[share of pressing fingertips + 0.25 ((n - 2)+ / 3)^2], n of them pressing, while the cube is lifted
  more than min_lift (pressing it on the table pays nothing)."""
  return hand_object.fingertip_contact_count(env, hand) * _lift_gate(env, hand, min_lift)


def lifted_grasp_force(env: Any, hand: HandObjectCfg, tip_force: float = 2.0, min_lift: float = 0.01) -> torch.Tensor:
  """tanh(sum of fingertip forces, each clipped to tip_force N, / 2) while the cube is lifted."""
  total = hand_object._forces(env, hand).clamp(max=tip_force).sum(dim=1)
  return torch.tanh(total / 2.0) * _lift_gate(env, hand, min_lift)


def lift_height(env: Any, hand: HandObjectCfg, height: float = 0.12) -> torch.Tensor:
  """min(lift, height) / height."""
  return hand_object.lift(env, hand).clamp(max=height) / height


def hold_object(env: Any, hand: HandObjectCfg, min_lift: float = 0.01) -> torch.Tensor:
  """1[grasped] + 1[lift > min_lift] (the paper's two indicators, each worth the weight)."""
  return hand_object.grasped(env, hand).float() + _lift_gate(env, hand, min_lift)


def not_lifted(env: Any, hand: HandObjectCfg, height: float = 0.10) -> torch.Tensor:
  """1 - clip(lift / height, 0, 1). Negative weight."""
  return 1.0 - (hand_object.lift(env, hand) / height).clamp(0.0, 1.0)


def succeeded(env: Any, hand: HandObjectCfg, gates: StageGateCfg, command: str = "stage") -> torch.Tensor:
  """(N,) bool: the stages done in order (the last gate passed) and the turn still held, cube up in hand."""
  return nodemo_rsi.stage_complete(env, command) & turned(env, hand, gates)


def success_reward(env: Any, hand: HandObjectCfg, gates: StageGateCfg) -> torch.Tensor:
  """1 on every step the success condition holds (see `succeeded`)."""
  return succeeded(env, hand, gates).float()


# -- metrics ------------------------------------------------------------------------------------------------


class DroppedAfterLift:
  """1 once the cube, after being lifted more than `min_lift` in a grasp this episode, is out of the
  hand (not grasped) and below `min_lift` again, or fell off the table (reduce="max": the paper's drop).
  Params: hand, min_lift, termination (the off-the-table termination's name)."""

  def __init__(self, env: Any, cfg: Any):
    self._lifted = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
    self._dropped = torch.zeros_like(self._lifted)

  def __call__(self, env: Any, hand: HandObjectCfg, min_lift: float = 0.05, termination: str = "dropped"
               ) -> torch.Tensor:
    self._lifted |= hand_object.lifted_grasp(env, hand, min_lift)
    loose = ~hand_object.grasped(env, hand) & (hand_object.lift(env, hand) < min_lift)
    self._dropped |= self._lifted & (loose | env.termination_manager.term_values[termination])
    return self._dropped.float()

  def reset(self, env_ids: torch.Tensor) -> None:
    self._lifted.index_fill_(0, env_ids, False)
    self._dropped.index_fill_(0, env_ids, False)


def min_tip_distance(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """The nearest fingertip's distance to the cube [m]."""
  return manipulation.fingertip_object_distance(env, hand.object, hand.tip_sites, hand.entity, reduce="min")
