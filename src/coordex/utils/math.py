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


def quat_apply_inverse(q_wxyz: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
  """Rotate v by the inverse of q (world -> body)."""
  return roma.quat_action(roma.quat_conjugation(to_xyzw(q_wxyz)), v, is_normalized=True)


def quat_mul(a_wxyz: torch.Tensor, b_wxyz: torch.Tensor) -> torch.Tensor:
  return to_wxyz(roma.quat_product(to_xyzw(a_wxyz), to_xyzw(b_wxyz)))
