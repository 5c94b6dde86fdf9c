"""Hand-object terms shared by the manipulation tasks: fingertip contact forces, object and body poses
in the robot's base frame or in a hand frame, the object's lift, and the grasp predicate of the paper
(tab:task_success): the fingertips' mean (WalkGrab) or smallest (WalkPickTurn) distance to the object
below `distance`, at least `min_contacts` fingertip sensors above `force` newtons, one of them the thumb
(the first sensor) where the task asks for it.
The predicate is computed once per step and shared by every term that asks.

Contact sensors are MuJoCo contact sensors reading (found, net force x, y, z), as
`coordex_tasks.robots.fingertip_contact_sensors` declares them, thumb first; forces are as the sensor
reports them (a netforce sensor: the world frame), or in a body's frame (`fingertip_forces(frame_body=)`).
Site names resolve to cached device indices, so the terms run inside captured steps.
"""

from __future__ import annotations

from typing import Any

import torch

from coordex.mdp import state
from coordex.utils.math import (quat_apply, quat_apply_inverse, quat_conjugate, quat_mul, quat_to_rotmat,
                               rotmat_first_two_columns)


def fingertip_forces(env: Any, sensors: tuple[str, ...], frame_body: str | None = None, frame_entity: str = "robot"
                     ) -> torch.Tensor:
  """(N, 3 S) contact force of each fingertip sensor (flattened, thumb first): in the world frame, as a
  netforce sensor reports it, or, with `frame_body`, in that body's frame (e.g. the palm's, so that the
  forces read the same whichever way the robot faces)."""
  forces = torch.stack([state.contact_force_vector(env, s) for s in sensors], dim=1)
  if frame_body is not None:
    quat = env.sim.xquat[:, env.scene[frame_entity].body_index(frame_body)][:, 0]
    forces = quat_apply_inverse(quat[:, None].expand(-1, forces.shape[1], -1), forces)
  return forces.flatten(1)


def fingertip_force_magnitudes(env: Any, sensors: tuple[str, ...]) -> torch.Tensor:
  """(N, S) contact force magnitude of each fingertip sensor."""
  return torch.stack([state.contact_force(env, s) for s in sensors], dim=1)


def object_point(env: Any, object: str, site: str | None = None) -> torch.Tensor:
  """(N, 3) the object's root position, or that of its `site` (a fixed object's handle point)."""
  if site is None:
    return state.root_pos_w(env, object)
  return env.sim.site_xpos[:, env.scene[object].site_index(site)][:, 0]


def fingertip_object_distance(env: Any, object: str, sites: tuple[str, ...], entity: str = "robot",
                              reduce: str = "mean", object_site: str | None = None) -> torch.Tensor:
  """(N,) mean (reduce="mean") or smallest ("min") distance of the fingertip sites to the object's root
  position (or to its `object_site`)."""
  tips = env.sim.site_xpos[:, env.scene[entity].site_index(tuple(sites))]
  d = torch.linalg.norm(tips - object_point(env, object, object_site)[:, None], dim=-1)
  return d.amin(dim=1) if reduce == "min" else d.mean(dim=1)


def object_grasped(
  env: Any, object: str, sites: tuple[str, ...], sensors: tuple[str, ...], distance: float = 0.10, force: float = 1.0,
  min_contacts: int = 2, entity: str = "robot", reduce: str = "mean", require_thumb: bool = True,
  object_site: str | None = None,
) -> torch.Tensor:
  """(N,) bool: the tips' mean (or, reduce="min", nearest) distance to the object (its root, or its
  `object_site`) below `distance` and >= min_contacts tips pressing with more than `force` N, the thumb
  (first sensor) among them if require_thumb."""
  def compute() -> torch.Tensor:
    pressing = fingertip_force_magnitudes(env, sensors) > force
    near = fingertip_object_distance(env, object, sites, entity, reduce, object_site) < distance
    ok = near & (pressing.sum(dim=1) >= min_contacts)
    return ok & pressing[:, 0] if require_thumb else ok

  key = ("object_grasped", object, sites, sensors, distance, force, min_contacts, reduce, require_thumb, object_site)
  return state._cached(env, key, compute)


def object_lift(env: Any, object: str, rest_height: float) -> torch.Tensor:
  """(N,) how far the object's origin is above `rest_height` (where it rests at the start) [m], >= 0."""
  return (state.root_pos_w(env, object)[:, 2] - rest_height).clamp(min=0.0)


def object_pose_b(env: Any, object: str, entity: str = "robot") -> torch.Tensor:
  """(N, 9) the object's position and orientation (first two rotation-matrix columns) in the robot's
  base frame."""
  return _relative_pose(state.root_pos_w(env, entity), state.root_quat_w(env, entity), state.root_pos_w(env, object),
                        state.root_quat_w(env, object))


def body_pose_in(env: Any, entity: str, body: str, frame_entity: str = "robot", frame_body: str | None = None
                 ) -> torch.Tensor:
  """(N, 9) the pose of `body` of `entity` (fixed or free: e.g. a table top, a bottle) in the frame of
  `frame_body` of `frame_entity`, or of that entity's root (base frame) when frame_body is None."""
  # Index with the (1,) id tensor, then drop the axis: a 0-d tensor index would read the id on the host.
  ids = env.scene[entity].body_index(body)
  pos, quat = env.sim.xpos[:, ids][:, 0], env.sim.xquat[:, ids][:, 0]
  if frame_body is None:
    frame_pos, frame_quat = state.root_pos_w(env, frame_entity), state.root_quat_w(env, frame_entity)
  else:
    fid = env.scene[frame_entity].body_index(frame_body)
    frame_pos, frame_quat = env.sim.xpos[:, fid][:, 0], env.sim.xquat[:, fid][:, 0]
  return _relative_pose(frame_pos, frame_quat, pos, quat)


def _relative_pose(frame_pos: torch.Tensor, frame_quat: torch.Tensor, pos: torch.Tensor, quat: torch.Tensor
                   ) -> torch.Tensor:
  inv = quat_conjugate(frame_quat)
  return torch.cat([quat_apply(inv, pos - frame_pos), rotmat_first_two_columns(quat_mul(inv, quat))], dim=1)


def site_pose_in(env: Any, entity: str, site: str, frame_entity: str = "robot", frame_body: str | None = None
                 ) -> torch.Tensor:
  """(N, 9) the pose of `site` of `entity` (e.g. the fridge's handle point) in the frame of `frame_body` of
  `frame_entity`, or of that entity's root when frame_body is None: position, then the first two
  columns of the relative rotation matrix."""
  sid = env.scene[entity].site_index(site)
  pos, rot = env.sim.site_xpos[:, sid][:, 0], env.sim.site_xmat[:, sid][:, 0]
  if frame_body is None:
    frame_pos, frame_quat = state.root_pos_w(env, frame_entity), state.root_quat_w(env, frame_entity)
    frame_rot = quat_to_rotmat(frame_quat)
  else:
    fid = env.scene[frame_entity].body_index(frame_body)
    frame_pos, frame_rot = env.sim.xpos[:, fid][:, 0], env.sim.xmat[:, fid][:, 0]
  rel = frame_rot.transpose(1, 2) @ rot
  local = (frame_rot.transpose(1, 2) @ (pos - frame_pos)[..., None])[..., 0]
  return torch.cat([local, rel[:, :, 0], rel[:, :, 1]], dim=1)
