"""Shaping terms between a dexterous hand and one free object (paper tab:rew-walkgrab, the object-centric
part; WalkPickTurn's hand-object stage terms are the same functions).

Every term takes one `HandObjectCfg` (`params={"hand": HAND}`): which object, which fingertip sites and
contact sensors (thumb first), the palm, and the grasp predicate's thresholds. The predicate
(`manipulation.object_grasped`) is computed once per step for all terms. Class terms keep their
per-world state in place, so they run inside captured steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch

from coordex.mdp import manipulation, state
from coordex.utils.math import quat_apply


@dataclass(frozen=True)
class HandObjectCfg:
  """The hand and the object that the hand-object terms relate."""

  object: str
  """Entity name of the object (e.g. 'bottle', or 'fridge' with object_site its handle)."""
  tip_sites: tuple[str, ...]
  """Fingertip sites of the hand entity, thumb first."""
  tip_sensors: tuple[str, ...]
  """One contact sensor per fingertip against the object, thumb first, in the order of tip_sites."""
  palm_site: str
  """Site on the palm surface."""
  palm_body: str
  """Body whose frame is the palm's (its `palm_normal` axis points out of the palm)."""
  rest_height: float | None = None
  """Height of the object's origin when it rests where the episode puts it [m] (lift is measured from it);
  a free object (no object_site) needs it."""
  object_site: str | None = None
  """A site of the object that stands for it (the fridge's handle point); None: the object's root (a free
  object). Lift, tilt and speed terms read the root and need a free object."""
  palm_normal: tuple[float, float, float] = (1.0, 0.0, 0.0)
  """The palm's outward normal in palm_body's frame."""
  entity: str = "robot"
  grasp_distance: float = 0.10
  """Fingertip-object distance (mean, or smallest: `grasp_distance_reduce`) below which a grasp can hold [m]."""
  grasp_distance_reduce: str = "mean"
  """"mean" over the fingertips (WalkGrab) or "min", the nearest one (WalkPickTurn)."""
  contact_force: float = 1.0
  """A fingertip presses when its sensor reads more than this [N]."""
  min_contacts: int = 2
  """Pressing fingertips a grasp needs."""
  require_thumb: bool = True
  """The thumb must be among the pressing fingertips."""

  def __post_init__(self) -> None:
    if len(self.tip_sites) != len(self.tip_sensors):
      raise ValueError(f"HandObjectCfg: {len(self.tip_sites)} tip sites but {len(self.tip_sensors)} tip sensors; "
                       "give one sensor per fingertip, thumb first")
    if self.object_site is None and self.rest_height is None:
      raise ValueError(f"HandObjectCfg({self.object!r}): a free object needs rest_height, the height of its origin "
                       "at rest [m], from which lift is measured")
    if self.grasp_distance_reduce not in ("mean", "min"):
      raise ValueError(f"HandObjectCfg: grasp_distance_reduce={self.grasp_distance_reduce!r}; use 'mean' or 'min'")


def grasped(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N,) bool: the paper's grasp predicate, measured to the object's site when it names one."""
  return manipulation.object_grasped(env, hand.object, hand.tip_sites, hand.tip_sensors, hand.grasp_distance,
                                     hand.contact_force, hand.min_contacts, hand.entity, hand.grasp_distance_reduce,
                                     hand.require_thumb, hand.object_site)


def lift(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N,) the object's height above its rest height [m], >= 0 (a free object's)."""
  if hand.rest_height is None:
    raise ValueError(f"lift of {hand.object!r}: its HandObjectCfg has no rest_height (a fixed object does not lift)")
  return manipulation.object_lift(env, hand.object, hand.rest_height)


def tip_distance(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N,) mean fingertip distance to the object's origin [m]."""
  if hand.object_site is None:
    return manipulation.fingertip_object_distance(env, hand.object, hand.tip_sites, hand.entity)
  return torch.linalg.norm(_tip_pos(env, hand) - object_pos(env, hand)[:, None], dim=-1).mean(dim=1)


def palm_distance(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N,) distance of the palm site to the object [m]."""
  return torch.linalg.norm(_palm_pos(env, hand) - object_pos(env, hand), dim=1)


def object_pos(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N, 3) where the hand reaches for: the object's site if it names one, else its root."""
  return manipulation.object_point(env, hand.object, hand.object_site)


def hand_points(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N, 1 + tips, 3) the palm site and the fingertips."""
  return torch.cat([_palm_pos(env, hand)[:, None], _tip_pos(env, hand)], dim=1)


def _palm_pos(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  return env.sim.site_xpos[:, env.scene[hand.entity].site_index(hand.palm_site)][:, 0]


def _tip_pos(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  return env.sim.site_xpos[:, env.scene[hand.entity].site_index(hand.tip_sites)]


def _forces(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  return manipulation.fingertip_force_magnitudes(env, hand.tip_sensors)


# -- rewards ------------------------------------------------------------------------------------------------


def hand_object_distance(env: Any, hand: HandObjectCfg, sharpness: float = 8.5,
                         far_sharpness: float = 2.0) -> torch.Tensor:
  """1/2 [exp(-sharpness d) + exp(-far_sharpness d)], d the mean distance of palm and fingertips to the object.

  The paper's printed formula is cut after its first half, exp(-8.5 d), which is flat beyond arm's length
  (0.02 at 0.45 m). The second half chosen here is a wide kernel of the same distance (0.41 at 0.45 m), so
  that bringing the hand towards the object pays from where a walking robot first can reach for it."""
  d = _hand_object_mean_distance(env, hand)
  return 0.5 * (torch.exp(-sharpness * d) + torch.exp(-far_sharpness * d))


def hand_object_proximity(env: Any, hand: HandObjectCfg, sharpness: float = 10.0) -> torch.Tensor:
  """exp(-sharpness * mean distance of palm and fingertips to the object)."""
  return torch.exp(-sharpness * _hand_object_mean_distance(env, hand))


def _hand_object_mean_distance(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  return torch.linalg.norm(hand_points(env, hand) - object_pos(env, hand)[:, None], dim=-1).mean(dim=1)


def finger_opposition(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """theta / pi, theta the angle between the thumb's pointing direction and the other fingers' mean one
  (tab:rew-walkgrab's "grasp by finger dir"; pi: thumb and fingers point at each other), counted while the
  fingertips are within the grasp distance of the object (elsewhere the angle says nothing about a grasp).

  A finger points from the origin of the body that holds its tip site (the distal link's joint) to the
  tip, so a wrap grasp, whose fingertips curl round towards the thumb, scores as opposed."""
  ent = env.scene[hand.entity]
  tips = env.sim.site_xpos[:, ent.site_index(hand.tip_sites)]
  direction = tips - env.sim.xpos[:, ent.site_body_index(hand.tip_sites)]
  direction = direction / (torch.linalg.norm(direction, dim=-1, keepdim=True) + 1e-9)
  thumb, others = direction[:, 0], direction[:, 1:].mean(dim=1)
  cos = (thumb * others).sum(dim=1) / (torch.linalg.norm(others, dim=1) + 1e-9)
  theta = torch.acos(cos.clamp(-1.0, 1.0))
  return theta / math.pi * (tip_distance(env, hand) < hand.grasp_distance).float()


def fingertip_contact(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """Share of fingertips pressing on the object (> contact_force)."""
  return (_forces(env, hand) > hand.contact_force).float().mean(dim=1)


def fingertip_contact_count(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """Share of fingertips pressing + 0.25 ((n - 2)+ / 3)^2, n of them pressing (tab:rew-fridge's fingertip
  contact: more than two pressing tips earn a bonus)."""
  pressing = (_forces(env, hand) > hand.contact_force).float()
  extra = (pressing.sum(dim=1) - 2.0).clamp(min=0.0) / 3.0
  return pressing.mean(dim=1) + 0.25 * torch.square(extra)


def thumb_contact(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """1 while the thumb (the first fingertip sensor) presses."""
  return (_forces(env, hand)[:, 0] > hand.contact_force).float()


def any_contact(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """(N,) bool: at least one fingertip presses (the contact predicate c of tab:rew-fridge)."""
  return (_forces(env, hand) > hand.contact_force).any(dim=1)


def grasp_force(env: Any, hand: HandObjectCfg, max_force: float = 2.0) -> torch.Tensor:
  """Mean fingertip force on the object [N], clipped to [0, max_force]."""
  return _forces(env, hand).mean(dim=1).clamp(0.0, max_force)


def tip_force(env: Any, hand: HandObjectCfg, max_force: float = 2.0) -> torch.Tensor:
  """Mean over the fingertips of each one's force on the object [N], each clipped to [0, max_force]: it
  pays every fingertip pressing, not one pressing hard (grasp_force clips the mean)."""
  return _forces(env, hand).clamp(0.0, max_force).mean(dim=1)


def palm_facing(env: Any, hand: HandObjectCfg, target_cos: float = 0.47, std: float = 0.25) -> torch.Tensor:
  """exp(-((cos a - target_cos) / std)^2), a the horizontal angle between the palm's normal and the
  direction from the palm to the object."""
  pid = env.scene[hand.entity].body_index(hand.palm_body)
  rot = env.sim.xmat[:, pid][:, 0]
  normal = rot @ state.constant(hand.palm_normal, env.device)
  to_object = object_pos(env, hand) - _palm_pos(env, hand)
  n, t = normal[:, :2], to_object[:, :2]
  cos = (n * t).sum(dim=1) / (torch.linalg.norm(n, dim=1) * torch.linalg.norm(t, dim=1) + 1e-6)
  return torch.exp(-torch.square((cos - target_cos) / std))


class JointPose:
  """sum_i w_i exp(-|q_i - q*_i|) over the given joints (the paper's thumb opposition, over the 4 thumb
  joints toward their power-grasp targets; weights default to 1 / number of joints).

  Params: entity, joint_names, targets (one per joint), weights (optional)."""

  def __init__(self, env: Any, cfg: Any):
    p = cfg.params
    names = tuple(p["joint_names"])
    if len(p["targets"]) != len(names):
      raise ValueError(f"JointPose: {len(p['targets'])} targets for {len(names)} joints {names}")
    _, resolved = env.scene[p["entity"]].find_joints(names)
    if list(resolved) != list(names):
      raise ValueError(f"JointPose: joints {names} resolve to {resolved}; list them in the model's order so the "
                       "targets line up")
    weights = p.get("weights") or [1.0 / len(names)] * len(names)
    self._target = torch.tensor(p["targets"], device=env.device)
    self._weight = torch.tensor(weights, device=env.device)

  def __call__(self, env: Any, entity: str, joint_names: tuple[str, ...], targets: tuple[float, ...],
               weights: tuple[float, ...] | None = None) -> torch.Tensor:
    q = state.joint_pos(env, entity, joint_names)
    return (self._weight * torch.exp(-torch.abs(q - self._target))).sum(dim=1)


class FingersKeptOpen:
  """[1 - exp(-3 dev)] + 5 clip(dev_t - dev_{t-1}, 0, 0.02): dev the mean absolute deviation of the given
  (non-thumb) finger joints from their open pose [rad]. Counted while the fingertips are farther than
  the grasp distance from the object: closing the fingers early costs, closing them on it does not.
  Use with a negative weight. Params: hand, joint_names."""

  def __init__(self, env: Any, cfg: Any):
    self._previous = torch.zeros(env.num_envs, device=env.device)
    self._fresh = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)

  def __call__(self, env: Any, hand: HandObjectCfg, joint_names: tuple[str, ...]) -> torch.Tensor:
    q = state.joint_pos(env, hand.entity, joint_names)
    dev = torch.abs(q - state.default_joint_pos(env, hand.entity, joint_names)).mean(dim=1)
    rise = torch.where(self._fresh, torch.zeros_like(dev), dev - self._previous).clamp(0.0, 0.02)
    self._previous.copy_(dev)
    self._fresh.fill_(False)
    far = (tip_distance(env, hand) >= hand.grasp_distance).float()
    return far * ((1.0 - torch.exp(-3.0 * dev)) + 5.0 * rise)

  def reset(self, env_ids: torch.Tensor) -> None:
    self._fresh.index_fill_(0, env_ids, True)


def object_lift_reward(env: Any, hand: HandObjectCfg, height: float = 0.05) -> torch.Tensor:
  """(min(lift, height) / height) exp(-2 v_z^2), while grasped."""
  v_z = state.root_lin_vel_w(env, hand.object)[:, 2]
  return (lift(env, hand).clamp(max=height) / height) * torch.exp(-2.0 * v_z**2) * grasped(env, hand).float()


def object_held(env: Any, hand: HandObjectCfg) -> torch.Tensor:
  """1 while grasped."""
  return grasped(env, hand).float()


def lifted_grasp(env: Any, hand: HandObjectCfg, min_lift: float = 0.01) -> torch.Tensor:
  """(N,) bool: grasped with the object more than min_lift above its rest height."""
  return grasped(env, hand) & (lift(env, hand) > min_lift)


class SustainedGrasp:
  """clip(seconds of uninterrupted grasp with the object lifted > min_lift / duration, 0, 1).
  Params: hand, duration [s], min_lift [m]."""

  def __init__(self, env: Any, cfg: Any):
    self._seconds = torch.zeros(env.num_envs, device=env.device)

  def __call__(self, env: Any, hand: HandObjectCfg, duration: float = 1.5, min_lift: float = 0.01) -> torch.Tensor:
    held = lifted_grasp(env, hand, min_lift)
    self._seconds.copy_(torch.where(held, self._seconds + env.step_dt, torch.zeros_like(self._seconds)))
    return (self._seconds / duration).clamp(0.0, 1.0)

  def reset(self, env_ids: torch.Tensor) -> None:
    self._seconds.index_fill_(0, env_ids, 0.0)


def object_forward_progress(env: Any, hand: HandObjectCfg, speed: float = 1.0, min_lift: float = 0.01,
                            capped_by_robot: bool = True) -> torch.Tensor:
  """clip(v_x of the object / speed, 0, 1) while it is grasped and lifted (world +x: the walking direction).

  With `capped_by_robot`, the object's v_x counts only up to the robot root's: carried forward by walking,
  not by swinging the arm (the clip at 0 would pay the forward half of every swing while standing)."""
  v_x = state.root_lin_vel_w(env, hand.object)[:, 0]
  if capped_by_robot:
    v_x = torch.minimum(v_x, state.root_lin_vel_w(env, hand.entity)[:, 0])
  return (v_x / speed).clamp(0.0, 1.0) * lifted_grasp(env, hand, min_lift).float()


class CarriedForward:
  """How far the object has moved along +x since it was first lifted in the grasp this episode [m]
  (reduce="max": tab:task_success's carry-forward distance). Params: hand, min_lift."""

  def __init__(self, env: Any, cfg: Any):
    self._start = torch.full((env.num_envs,), float("nan"), device=env.device)

  def __call__(self, env: Any, hand: HandObjectCfg, min_lift: float = 0.01) -> torch.Tensor:
    x = state.root_pos_w(env, hand.object)[:, 0]
    self._start.copy_(torch.where(torch.isnan(self._start) & lifted_grasp(env, hand, min_lift), x, self._start))
    return torch.nan_to_num(x - self._start, nan=0.0)

  def reset(self, env_ids: torch.Tensor) -> None:
    self._start.index_fill_(0, env_ids, float("nan"))


class DropPenalty:
  """1 on the step a `dropped` termination fires, `lifted_scale` times that once the object had been
  lifted more than `min_lift` while grasped this episode (dropping a carried object is worse than knocking
  it over). Use with a negative weight. Params: hand, termination (name), lifted_scale, min_lift."""

  def __init__(self, env: Any, cfg: Any):
    self._lifted = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)

  def __call__(self, env: Any, hand: HandObjectCfg, termination: str = "dropped", lifted_scale: float = 5.0,
               min_lift: float = 0.02) -> torch.Tensor:
    self._lifted |= lifted_grasp(env, hand, min_lift)
    dropped = env.termination_manager.term_values[termination].float()
    return dropped * torch.where(self._lifted, lifted_scale, 1.0)

  def reset(self, env_ids: torch.Tensor) -> None:
    self._lifted.index_fill_(0, env_ids, False)


# -- terminations -------------------------------------------------------------------------------------------


def object_dropped(env: Any, hand: HandObjectCfg, min_height: float, max_tilt: float = 1.0) -> torch.Tensor:
  """(N,) bool: the object's origin fell below min_height (e.g. off its table) or its axis tilted more than
  max_tilt [rad] from vertical (knocked over)."""
  tilt_cos = quat_apply(state.root_quat_w(env, hand.object),
                        state.constant((0.0, 0.0, 1.0), env.device).expand(env.num_envs, 3))[:, 2]
  return (state.root_pos_w(env, hand.object)[:, 2] < min_height) | (tilt_cos < math.cos(max_tilt))


class EverGrasped:
  """Per world: whether the object has been grasped this episode (updated on every call)."""

  def __init__(self, env: Any, cfg: Any):
    self.value = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)

  def update(self, env: Any, hand: HandObjectCfg) -> torch.Tensor:
    self.value |= grasped(env, hand)
    return self.value

  def reset(self, env_ids: torch.Tensor) -> None:
    self.value.index_fill_(0, env_ids, False)


class PassedWithoutGrasp(EverGrasped):
  """(N,) bool: the robot's root is more than `margin` past the object along +x and the object was never
  grasped this episode. Params: hand, margin [m]."""

  def __call__(self, env: Any, hand: HandObjectCfg, margin: float = 0.25) -> torch.Tensor:
    ever = self.update(env, hand)
    passed = state.root_pos_w(env, hand.entity)[:, 0] > state.root_pos_w(env, hand.object)[:, 0] + margin
    return passed & ~ever


# -- metrics --------------------------------------------------------------------------------------------------


def palm_reached(env: Any, hand: HandObjectCfg, distance: float = 0.10) -> torch.Tensor:
  """1 while the palm is within `distance` of the object (reduce="max": whether it ever reached)."""
  return (palm_distance(env, hand) < distance).float()


def lifted_grasp_indicator(env: Any, hand: HandObjectCfg, min_lift: float = 0.02) -> torch.Tensor:
  """1 while the object is grasped and more than `min_lift` above its rest height."""
  return lifted_grasp(env, hand, min_lift).float()

