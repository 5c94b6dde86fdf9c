"""Read an entity's state out of the simulation tensors (each function returns a new tensor)."""

from __future__ import annotations

from typing import Any

import torch

from coordex.utils.math import quat_apply_inverse

GRAVITY_DIR = (0.0, 0.0, -1.0)


def _floating(env: Any, entity: str):
  ent = env.scene[entity]
  if not ent.is_floating:
    raise ValueError(f"entity {entity!r} has no free root joint; base-state terms need a floating base")
  return ent


def root_pos_w(env: Any, entity: str = "robot") -> torch.Tensor:
  ent = _floating(env, entity)
  return env.sim.qpos[:, ent.root_qpos_adr : ent.root_qpos_adr + 3]


def root_quat_w(env: Any, entity: str = "robot") -> torch.Tensor:
  ent = _floating(env, entity)
  return env.sim.qpos[:, ent.root_qpos_adr + 3 : ent.root_qpos_adr + 7]


def root_lin_vel_b(env: Any, entity: str = "robot") -> torch.Tensor:
  """Base linear velocity in the base frame (MuJoCo's free-joint qvel is world-frame linear)."""
  ent = _floating(env, entity)
  lin_w = env.sim.qvel[:, ent.root_dof_adr : ent.root_dof_adr + 3]
  return quat_apply_inverse(root_quat_w(env, entity), lin_w)


def root_ang_vel_b(env: Any, entity: str = "robot") -> torch.Tensor:
  """Base angular velocity in the base frame (MuJoCo's free-joint qvel is body-frame angular)."""
  ent = _floating(env, entity)
  return env.sim.qvel[:, ent.root_dof_adr + 3 : ent.root_dof_adr + 6]


def projected_gravity_b(env: Any, entity: str = "robot") -> torch.Tensor:
  quat = root_quat_w(env, entity)
  gravity = torch.tensor(GRAVITY_DIR, device=quat.device).expand(quat.shape[0], 3)
  return quat_apply_inverse(quat, gravity)


def joint_pos(env: Any, entity: str, joint_ids: list[int] | slice = slice(None)) -> torch.Tensor:
  ent = env.scene[entity]
  return env.sim.qpos[:, ent.joint_qpos_adr[joint_ids]]


def joint_vel(env: Any, entity: str, joint_ids: list[int] | slice = slice(None)) -> torch.Tensor:
  ent = env.scene[entity]
  return env.sim.qvel[:, ent.joint_dof_adr[joint_ids]]


def joint_ids(env: Any, entity: str, joint_names: tuple[str, ...] | None) -> list[int] | slice:
  """Positions among the entity's joints for a name selection (None: all joints)."""
  if joint_names is None:
    return slice(None)
  return env.scene[entity].find_joints(joint_names)[0]
