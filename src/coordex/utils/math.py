"""Rotation helpers in MuJoCo's (w, x, y, z) quaternion convention, delegating the math to roma.

roma uses (x, y, z, w); these wrappers only reorder so call sites read like the MuJoCo state they use.
One conversion is written out by hand (euler_xyz_to_quat): it runs on every reset, and roma's
general Euler path issues about 100 small tensor ops where the closed form needs 15.
"""

from __future__ import annotations

import roma
import torch


def to_xyzw(q_wxyz: torch.Tensor) -> torch.Tensor:
  return roma.quat_wxyz_to_xyzw(q_wxyz)


def to_wxyz(q_xyzw: torch.Tensor) -> torch.Tensor:
  return roma.quat_xyzw_to_wxyz(q_xyzw)


def quat_apply_inverse(q_wxyz: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
  """Rotate v by the inverse of q (world -> body)."""
  return roma.quat_action(roma.quat_conjugation(to_xyzw(q_wxyz)), v, is_normalized=True)


def quat_apply(q_wxyz: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
  """Rotate v by q (body -> world)."""
  return roma.quat_action(to_xyzw(q_wxyz), v, is_normalized=True)


def quat_to_rotmat(q_wxyz: torch.Tensor) -> torch.Tensor:
  """(..., 3, 3) the rotation matrix of a unit quaternion."""
  return roma.unitquat_to_rotmat(to_xyzw(q_wxyz))


def quat_conjugate(q_wxyz: torch.Tensor) -> torch.Tensor:
  return torch.cat([q_wxyz[..., :1], -q_wxyz[..., 1:]], dim=-1)


def quat_yaw(q_wxyz: torch.Tensor) -> torch.Tensor:
  """q's yaw angle [rad] (heading about world z, in (-pi, pi])."""
  w, x, y, z = q_wxyz.unbind(-1)
  return torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def wrap_to_pi(angle: torch.Tensor) -> torch.Tensor:
  """The angle in (-pi, pi] [rad]."""
  return torch.atan2(torch.sin(angle), torch.cos(angle))


def yaw_quat(q_wxyz: torch.Tensor) -> torch.Tensor:
  """The heading part of q: the rotation about world z by q's yaw angle."""
  yaw = quat_yaw(q_wxyz)
  zero = torch.zeros_like(yaw)
  return torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], dim=-1)


def quat_angle(a_wxyz: torch.Tensor, b_wxyz: torch.Tensor) -> torch.Tensor:
  """Angle [rad] of the rotation between a and b (0..pi)."""
  dot = torch.sum(a_wxyz * b_wxyz, dim=-1).abs().clamp(max=1.0)
  return 2.0 * torch.acos(dot)


def rotmat_first_two_columns(q_wxyz: torch.Tensor) -> torch.Tensor:
  """The first two columns of q's rotation matrix, (..., 6), in closed form (no constant tensors, so
  it records into a CUDA graph)."""
  w, x, y, z = q_wxyz.unbind(-1)
  return torch.stack([
    1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
    2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x),
  ], dim=-1)


def gravity_z_in_frame(q_wxyz: torch.Tensor) -> torch.Tensor:
  """z of the unit gravity direction (0, 0, -1) expressed in the frame q: -R[2, 2]."""
  _, x, y, _ = q_wxyz.unbind(-1)
  return -(1 - 2 * (x * x + y * y))


def quat_mul(a_wxyz: torch.Tensor, b_wxyz: torch.Tensor) -> torch.Tensor:
  return to_wxyz(roma.quat_product(to_xyzw(a_wxyz), to_xyzw(b_wxyz)))


def euler_xyz_to_quat(angles: torch.Tensor) -> torch.Tensor:
  """Intrinsic x-y-z Euler angles (roll, pitch, yaw), shape (..., 3), to unit quaternions (w, x, y, z).

  The same rotation as roma.euler_to_unitquat("XYZ", angles), in closed form: qx(roll) qy(pitch) qz(yaw).
  """
  c, s = torch.cos(0.5 * angles), torch.sin(0.5 * angles)
  cr, cp, cy = c.unbind(-1)
  sr, sp, sy = s.unbind(-1)
  # qx(roll) qy(pitch) = (cr cp, sr cp, cr sp, sr sp), then times qz(yaw) = (cy, 0, 0, sy)
  w, x, y, z = cr * cp, sr * cp, cr * sp, sr * sp
  return torch.stack((w * cy - z * sy, x * cy + y * sy, y * cy - x * sy, w * sy + z * cy), dim=-1)
