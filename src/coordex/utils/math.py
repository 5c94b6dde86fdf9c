"""Rotation helpers in MuJoCo's (w, x, y, z) quaternion convention, delegating the math to roma.

roma uses (x, y, z, w); these wrappers only reorder so call sites read like the MuJoCo state they use.
"""

from __future__ import annotations

import roma
import torch


def to_xyzw(q_wxyz: torch.Tensor) -> torch.Tensor:
  return roma.quat_wxyz_to_xyzw(q_wxyz)


def to_wxyz(q_xyzw: torch.Tensor) -> torch.Tensor:
  return roma.quat_xyzw_to_wxyz(q_xyzw)


def quat_apply(q_wxyz: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
  """Rotate v by q (body -> world for a body's orientation)."""
  return roma.quat_action(to_xyzw(q_wxyz), v, is_normalized=True)


def quat_apply_inverse(q_wxyz: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
  """Rotate v by the inverse of q (world -> body)."""
  return roma.quat_action(roma.quat_conjugation(to_xyzw(q_wxyz)), v, is_normalized=True)


def quat_mul(a_wxyz: torch.Tensor, b_wxyz: torch.Tensor) -> torch.Tensor:
  return to_wxyz(roma.quat_product(to_xyzw(a_wxyz), to_xyzw(b_wxyz)))


def yaw_from_quat(q_wxyz: torch.Tensor) -> torch.Tensor:
  """Heading angle about world z of the body's x axis."""
  w, x, y, z = q_wxyz.unbind(-1)
  return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quat_from_yaw(yaw: torch.Tensor) -> torch.Tensor:
  half = 0.5 * yaw
  zeros = torch.zeros_like(yaw)
  return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def wrap_to_pi(angle: torch.Tensor) -> torch.Tensor:
  return torch.remainder(angle + torch.pi, 2 * torch.pi) - torch.pi
