"""Read an entity's state out of the simulation tensors.

Quantities that take a rotation (base-frame velocity, projected gravity) are computed once per
state and shared by every term that asks (see `_cached`); treat returned tensors as read-only.
"""

from __future__ import annotations

from typing import Any

import torch

from coordex.utils.math import quat_apply_inverse

GRAVITY_DIR = (0.0, 0.0, -1.0)
_CONSTANTS: dict[tuple, torch.Tensor] = {}


def constant(values: tuple[float, ...], device: torch.device) -> torch.Tensor:
  """A constant vector on `device`, made once: a host-to-device copy every step would synchronize the
  stream, and cannot be captured in a CUDA graph. Treat it as read-only."""
  key = (tuple(values), str(device))
  if key not in _CONSTANTS:
    _CONSTANTS[key] = torch.tensor(values, dtype=torch.float32, device=device)
  return _CONSTANTS[key]


def _gravity(device: torch.device) -> torch.Tensor:
  return constant(GRAVITY_DIR, device)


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
  return _cached(env, ("root_lin_vel_b", entity), lambda: _rotate_into_base(env, entity, root_lin_vel_w(env, entity)))


def root_lin_vel_w(env: Any, entity: str = "robot") -> torch.Tensor:
  """World-frame linear velocity of the root (MuJoCo's free-joint qvel)."""
  ent = _floating(env, entity)
  return env.sim.qvel[:, ent.root_dof_adr : ent.root_dof_adr + 3]


def _rotate_into_base(env: Any, entity: str, v_w: torch.Tensor) -> torch.Tensor:
  return quat_apply_inverse(root_quat_w(env, entity), v_w)


def _cached(env: Any, key: tuple, compute):
  """Derived state shared by the terms of one step; the env clears the cache whenever the state changes."""
  value = env.state_cache.get(key)
  if value is None:
    value = compute()
    env.state_cache[key] = value
  return value


def root_ang_vel_b(env: Any, entity: str = "robot") -> torch.Tensor:
  """Base angular velocity in the base frame (MuJoCo's free-joint qvel is body-frame angular)."""
  ent = _floating(env, entity)
  return env.sim.qvel[:, ent.root_dof_adr + 3 : ent.root_dof_adr + 6]


def projected_gravity_b(env: Any, entity: str = "robot") -> torch.Tensor:
  """Unit gravity direction in the base frame ((0, 0, -1) when upright)."""

  def compute() -> torch.Tensor:
    return _rotate_into_base(env, entity, _gravity(env.device).expand(env.num_envs, 3))

  return _cached(env, ("projected_gravity_b", entity), compute)


def joint_pos(env: Any, entity: str, joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  """Positions of the selected joints (None: all), in the entity's joint order."""
  return env.sim.qpos[:, env.scene[entity].joint_columns(joint_names).qpos]


def joint_vel(env: Any, entity: str, joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  return env.sim.qvel[:, env.scene[entity].joint_columns(joint_names).dof]


def default_joint_pos(env: Any, entity: str, joint_names: tuple[str, ...] | None = None) -> torch.Tensor:
  """The per-world default pose of the selected joints (what actions and observations are relative to)."""
  ent = env.scene[entity]
  return ent.default_joint_pos[:, ent.joint_columns(joint_names).index]


def body_velocity_w(env: Any, body_ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
  """(N, B, 3) world-frame linear velocity at each body's origin and (N, B, 3) angular velocity.

  MuJoCo's cvel is the spatial velocity (angular; linear) of the point at the subtree centre of mass of
  the body's root, moving with the body: the origin's velocity is lin + w x (origin - that point).
  """
  key = ("body_velocity_w", body_ids.data_ptr(), body_ids.numel())

  def compute():
    root = _root_ids(env)[body_ids]
    cvel = env.sim.cvel[:, body_ids]
    ang, lin = cvel[..., :3], cvel[..., 3:]
    offset = env.sim.xpos[:, body_ids] - env.sim.subtree_com[:, root]
    return lin + torch.linalg.cross(ang, offset, dim=-1), ang

  return _cached(env, key, compute)


def _root_ids(env: Any) -> torch.Tensor:
  table = getattr(env.scene, "_body_root_ids", None)
  if table is None:
    table = torch.as_tensor(env.scene.mj_model.body_rootid, dtype=torch.long, device=env.device)
    env.scene._body_root_ids = table
  return table


def contact_force_vector(env: Any, sensor: str) -> torch.Tensor:
  """(N, 3) a contact sensor's net force as the sensor reports it (its values are found, then the force)."""
  s = env.scene.sensor(sensor)
  return env.sim.sensordata[:, s.adr + 1 : s.adr + 4]


def contact_force(env: Any, sensor: str) -> torch.Tensor:
  """(N,) magnitude of a contact sensor's net force."""
  return torch.linalg.norm(contact_force_vector(env, sensor), dim=1)
