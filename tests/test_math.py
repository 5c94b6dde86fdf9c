"""The hand-written rotation helpers agree with roma, which they stand in for on hot paths."""

from __future__ import annotations

import roma
import torch

from coordex.utils.math import euler_xyz_to_quat, to_wxyz


def test_euler_xyz_closed_form_is_roma_intrinsic_xyz():
  angles = (torch.rand(512, 3, generator=torch.Generator().manual_seed(0)) - 0.5) * 4 * torch.pi
  ours = euler_xyz_to_quat(angles)
  reference = to_wxyz(roma.euler_to_unitquat("XYZ", angles))
  # q and -q are one rotation: compare up to sign.
  sign = torch.sign((ours * reference).sum(dim=-1, keepdim=True))
  torch.testing.assert_close(ours, sign * reference, atol=1e-6, rtol=0)
  torch.testing.assert_close(ours.norm(dim=-1), torch.ones(512), atol=1e-6, rtol=0)


def test_pure_yaw_is_a_rotation_about_z():
  q = euler_xyz_to_quat(torch.tensor([0.0, 0.0, torch.pi / 2]))
  torch.testing.assert_close(q, torch.tensor([2**-0.5, 0.0, 0.0, 2**-0.5]))


def test_closed_form_rotation_columns_and_gravity_match_roma():
  from coordex.utils.math import gravity_z_in_frame, quat_apply, rotmat_first_two_columns

  q = torch.nn.functional.normalize(torch.randn(64, 4, generator=torch.Generator().manual_seed(0)), dim=1)
  x = quat_apply(q, torch.tensor([1.0, 0.0, 0.0]).expand(64, 3))
  y = quat_apply(q, torch.tensor([0.0, 1.0, 0.0]).expand(64, 3))
  torch.testing.assert_close(rotmat_first_two_columns(q), torch.cat([x, y], dim=1), atol=1e-5, rtol=0)
  g_in_frame = quat_apply(torch.cat([q[:, :1], -q[:, 1:]], dim=1), torch.tensor([0.0, 0.0, -1.0]).expand(64, 3))
  torch.testing.assert_close(gravity_z_in_frame(q), g_in_frame[:, 2], atol=1e-5, rtol=0)
