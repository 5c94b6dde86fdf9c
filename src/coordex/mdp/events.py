"""Event terms: f(env, env_ids, ...) edit state or per-world model fields of the worlds env_ids.

Model-field events need the field listed in sim.per_world_fields, so each world owns its copy.
"""

from __future__ import annotations

import functools
from typing import Any

import torch

from coordex.utils.math import euler_xyz_to_quat, quat_mul

_POSE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


@functools.lru_cache(maxsize=256)
def _bounds(ranges: tuple[tuple[str, tuple[float, float]], ...], keys: tuple[str, ...], device) -> tuple[torch.Tensor, ...]:
  # Built once per (ranges, device): a tensor made from Python numbers is a host-to-device copy,
  # which would cost a sync on every reset and cannot be captured in a CUDA graph.
  unknown = {k for k, _ in ranges} - set(keys)
  if unknown:
    raise ValueError(f"unknown range keys {sorted(unknown)}; valid keys: {list(keys)}")
  given = dict(ranges)
  low = torch.tensor([float(given.get(k, (0.0, 0.0))[0]) for k in keys], device=device)
  high = torch.tensor([float(given.get(k, (0.0, 0.0))[1]) for k in keys], device=device)
  return low, high - low


def _uniform(ranges: dict[str, tuple[float, float]], keys: tuple[str, ...], n: int, device) -> torch.Tensor:
  low, span = _bounds(tuple((k, tuple(v)) for k, v in ranges.items()), keys, torch.device(device))
  return low + torch.rand(n, len(keys), device=device) * span


def _sample(value_range: tuple[float, float], shape: tuple[int, ...], device) -> torch.Tensor:
  low, high = value_range
  return low + torch.rand(shape, device=device) * (high - low)


def reset_root_state_uniform(
  env: Any,
  env_ids: torch.Tensor,
  pose_range: dict[str, tuple[float, float]],
  velocity_range: dict[str, tuple[float, float]] | None = None,
  entity: str = "robot",
) -> None:
  """Offset the default root pose (x, y, z, roll, pitch, yaw) and set a random root velocity."""
  ent = env.scene[entity]
  if not ent.is_floating:
    raise ValueError(f"reset_root_state_uniform needs a floating entity; {entity!r} has a fixed base")
  n = env_ids.numel()
  pose = _uniform(pose_range, _POSE_KEYS, n, env.device)
  a, v = ent.root_qpos_adr, ent.root_dof_adr
  env.sim.qpos[env_ids, a : a + 3] = ent.default_root_pose[:3] + pose[:, :3]
  delta = euler_xyz_to_quat(pose[:, 3:])
  env.sim.qpos[env_ids, a + 3 : a + 7] = quat_mul(ent.default_root_pose[3:].expand(n, 4), delta)
  if velocity_range:
    vel = _uniform(velocity_range, _POSE_KEYS, n, env.device)
    env.sim.qvel[env_ids, v : v + 6] = vel


def reset_joints_by_offset(
  env: Any,
  env_ids: torch.Tensor,
  position_range: tuple[float, float],
  velocity_range: tuple[float, float] = (0.0, 0.0),
  entity: str = "robot",
  joint_names: tuple[str, ...] | None = None,
) -> None:
  """Default joint positions plus a uniform offset, clamped into the joint range; random velocities."""
  ent = env.scene[entity]
  cols = ent.joint_columns(joint_names)
  n, k = env_ids.numel(), cols.index.numel()
  q = ent.default_joint_pos[env_ids][:, cols.index] + _sample(position_range, (n, k), env.device)
  limits = ent.joint_limits[cols.index]
  limited = limits[:, 1] > limits[:, 0]
  q = torch.where(limited, q.clamp(limits[:, 0], limits[:, 1]), q)
  env.sim.qpos[env_ids[:, None], cols.qpos] = q
  env.sim.qvel[env_ids[:, None], cols.dof] = _sample(velocity_range, (n, k), env.device)


def push_by_setting_velocity(
  env: Any, env_ids: torch.Tensor, velocity_range: dict[str, tuple[float, float]], entity: str = "robot"
) -> None:
  """Add a random base velocity kick (x, y, z linear; roll, pitch, yaw angular)."""
  ent = env.scene[entity]
  v = ent.root_dof_adr
  env.sim.qvel[env_ids, v : v + 6] += _uniform(velocity_range, _POSE_KEYS, env_ids.numel(), env.device)


def randomize_friction(
  env: Any,
  env_ids: torch.Tensor,
  friction_range: tuple[float, float],
  entity: str = "robot",
  geom_names: tuple[str, ...] = (".*",),
  include_ground: bool = True,
) -> None:
  """Sliding friction of the entity's geoms drawn uniformly per world (needs geom_friction per world).

  MuJoCo gives a contact the larger friction of its two geoms, so with include_ground the ground
  plane of that world gets the same value: the drawn friction is then what robot-ground contacts use.
  """
  geoms = env.scene[entity].geom_index(geom_names)
  ground = env.scene.ground_geom_id
  if include_ground and ground is None:
    raise ValueError("randomize_friction(include_ground=True) needs scene.ground=True")
  friction = env.sim.model_field("geom_friction")
  value = _sample(friction_range, (env_ids.numel(), 1), env.device)
  friction[env_ids[:, None], geoms, 0] = value
  if include_ground:
    friction[env_ids, ground, 0] = value[:, 0]


def randomize_body_mass(
  env: Any,
  env_ids: torch.Tensor,
  scale_range: tuple[float, float],
  entity: str = "robot",
  body_names: tuple[str, ...] = (".*",),
) -> None:
  """Scale body masses per world from the compiled values, then recompute derived inertia terms."""
  bodies = env.scene[entity].body_index(body_names)
  mass = env.sim.model_field("body_mass")
  nominal = env.scene.nominal("body_mass")[bodies]
  mass[env_ids[:, None], bodies] = nominal * _sample(scale_range, (env_ids.numel(), len(bodies)), env.device)
  env.sim.set_const()


def randomize_com_offset(
  env: Any,
  env_ids: torch.Tensor,
  offset_range: dict[str, tuple[float, float]],
  entity: str = "robot",
  body_names: tuple[str, ...] = ("torso_link",),
) -> None:
  """Shift the centre of mass (body_ipos) of the given bodies by a uniform offset (x, y, z) per world."""
  bodies = env.scene[entity].body_index(body_names)
  ipos = env.sim.model_field("body_ipos")
  nominal = env.scene.nominal("body_ipos")[bodies]
  offset = _uniform(offset_range, ("x", "y", "z"), env_ids.numel(), env.device)
  ipos[env_ids[:, None], bodies] = nominal + offset[:, None, :]
  env.sim.set_const()


def randomize_joint_default_offset(
  env: Any,
  env_ids: torch.Tensor,
  offset_range: tuple[float, float],
  entity: str = "robot",
  joint_names: tuple[str, ...] | None = None,
) -> None:
  """Per-world calibration error: the default joint pose (action offset and observation zero) moves."""
  ent = env.scene[entity]
  cols = ent.joint_columns(joint_names)
  offset = _sample(offset_range, (env_ids.numel(), cols.index.numel()), env.device)
  ent.default_joint_pos[env_ids[:, None], cols.index] = ent.nominal_joint_pos[cols.index] + offset


def randomize_actuator_gains(
  env: Any,
  env_ids: torch.Tensor,
  stiffness_scale: tuple[float, float],
  damping_scale: tuple[float, float],
  entity: str = "robot",
) -> None:
  """Scale PD gains per world (needs actuator_gainprm and actuator_biasprm per world)."""
  ent = env.scene[entity]
  acts = ent.actuator_ids
  gain = env.sim.model_field("actuator_gainprm")
  bias = env.sim.model_field("actuator_biasprm")
  kp = env.scene.nominal("actuator_gainprm")[acts, 0]
  kd = -env.scene.nominal("actuator_biasprm")[acts, 2]
  n = env_ids.numel()
  kp_new = kp * _sample(stiffness_scale, (n, len(acts)), env.device)
  kd_new = kd * _sample(damping_scale, (n, len(acts)), env.device)
  rows = env_ids[:, None]
  gain[rows, acts, 0] = kp_new
  bias[rows, acts, 1] = -kp_new
  bias[rows, acts, 2] = -kd_new
