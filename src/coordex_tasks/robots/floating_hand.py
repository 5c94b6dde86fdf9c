"""A hand alone on a free root whose wrist follows written states (the hand-tracking teacher's robot).

Why a free root and not a mocap body: a mocap body has zero velocity for the solver, so friction cannot
carry a held object along when the wrist moves (the object is left behind). A free root with a 1000 kg
armature moves with the written velocity, so contacts see the true wrist motion, and the wrist pose
stays the written one to within microns between writes.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import torch

from coordex.utils.math import quat_apply_inverse

FLOATING_ROOT_ARMATURE = 1.0e3
"""Inertia added to the floating hand's free joint [kg, kg m^2]: contact and gravity forces of a few
newtons move a 1000 kg root by microns per control step, so it coasts at the written velocity."""


def floating_spec(hand_spec: Callable[[], mujoco.MjSpec], palm_body: str) -> mujoco.MjSpec:
  """The hand of `hand_spec()` with a free joint `wrist_root` on `palm_body` and the large root armature."""
  spec = hand_spec()
  joint = spec.body(palm_body).add_freejoint(name="wrist_root")
  joint.armature = FLOATING_ROOT_ARMATURE
  return spec


def write_wrist_state(
  sim, entity, pos: torch.Tensor, quat: torch.Tensor, lin_vel: torch.Tensor, ang_vel: torch.Tensor,
  env_ids: torch.Tensor | None = None,
) -> None:
  """Set the floating hand's wrist pose (w, x, y, z) and world-frame twist in the given worlds.

  Call every control step, before sim.step(). The free joint's angular velocity is in the palm
  frame, so the world-frame ang_vel is rotated into it here.
  """
  rows = slice(None) if env_ids is None else env_ids
  q = entity.root_qpos_adr
  d = entity.root_dof_adr
  sim.qpos[rows, q : q + 3] = pos
  sim.qpos[rows, q + 3 : q + 7] = quat
  sim.qvel[rows, d : d + 3] = lin_vel
  sim.qvel[rows, d + 3 : d + 6] = quat_apply_inverse(quat, ang_vel)

