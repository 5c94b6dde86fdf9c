"""Hand-object terms shared by the manipulation tasks: fingertip contact forces, object pose in the
robot's base frame, and the grasp predicate of the paper (tab:task_success): the fingertips' mean
distance to the object below `distance`, at least `min_contacts` fingertip sensors above `force`
newtons, one of them the thumb (the first sensor).

Contact sensors are MuJoCo contact sensors reading (found, net force x, y, z), as
`coordex_tasks.robots.fingertip_contact_sensors` declares them, thumb first; forces are as the sensor
reports them. Site names resolve to cached device indices, so the terms run inside captured steps.
"""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import state
from coordex.utils.math import quat_apply, quat_conjugate, quat_mul, rotmat_first_two_columns


def fingertip_forces(env: Any, sensors: tuple[str, ...]) -> torch.Tensor:
  """(N, 3 S) contact force of each fingertip sensor (flattened, thumb first)."""
  return torch.cat([state.contact_force_vector(env, s) for s in sensors], dim=1)


def fingertip_force_magnitudes(env: Any, sensors: tuple[str, ...]) -> torch.Tensor:
  """(N, S) contact force magnitude of each fingertip sensor."""
  return torch.stack([state.contact_force(env, s) for s in sensors], dim=1)


def fingertip_object_distance(env: Any, object: str, sites: tuple[str, ...], entity: str = "robot") -> torch.Tensor:
  """(N,) mean distance of the fingertip sites to the object's root position."""
  tips = env.sim.site_xpos[:, env.scene[entity].site_index(tuple(sites))]
  return torch.linalg.norm(tips - state.root_pos_w(env, object)[:, None], dim=-1).mean(dim=1)


def object_grasped(
  env: Any, object: str, sites: tuple[str, ...], sensors: tuple[str, ...], distance: float = 0.10, force: float = 1.0,
  min_contacts: int = 2, entity: str = "robot",
) -> torch.Tensor:
  """(N,) bool: tips within `distance` of the object on average and >= min_contacts tips pressing with
  more than `force` N, the thumb (first sensor) among them."""
  pressing = fingertip_force_magnitudes(env, sensors) > force
  near = fingertip_object_distance(env, object, sites, entity) < distance
  return near & pressing[:, 0] & (pressing.sum(dim=1) >= min_contacts)


def object_pose_b(env: Any, object: str, entity: str = "robot") -> torch.Tensor:
  """(N, 9) the object's position and orientation (first two rotation-matrix columns) in the robot's
  base frame."""
  base_pos, base_quat = state.root_pos_w(env, entity), state.root_quat_w(env, entity)
  inv = quat_conjugate(base_quat)
  pos = quat_apply(inv, state.root_pos_w(env, object) - base_pos)
  return torch.cat([pos, rotmat_first_two_columns(quat_mul(inv, state.root_quat_w(env, object)))], dim=1)
