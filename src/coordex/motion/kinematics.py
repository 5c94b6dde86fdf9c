"""Forward kinematics of a clip: world-frame poses and velocities of every body and site of the robot.

A clip stores joint-space state only. Loaded against the MuJoCo model of the robot that made it
(any model that holds the robot's joints under `prefix`, e.g. a task scene's `robot/`), this gives
for every frame the position, orientation (w, x, y, z), linear and angular velocity (world frame, at
the body origin) of each robot body and the position of each robot site: what tracking rewards,
keypoint targets and the wrist of the floating hand need. Velocities come from the stored joint
velocities (mj_objectVelocity), not from differences of poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from coordex.motion.clip import MotionClip, MotionFormatError
from coordex.scene.names import UnknownName


@dataclass
class MotionKinematics:
  """Per-frame world-frame quantities of the robot's bodies (T, B, .) and sites (T, S, 3)."""

  body_names: tuple[str, ...]
  body_pos_w: np.ndarray
  body_quat_w: np.ndarray
  body_lin_vel_w: np.ndarray
  body_ang_vel_w: np.ndarray
  site_names: tuple[str, ...]
  site_pos_w: np.ndarray

  def body(self, name: str) -> int:
    """Column of a body by its name (without the entity prefix)."""
    try:
      return self.body_names.index(name)
    except ValueError:
      raise UnknownName(f"no body {name!r} in the clip's kinematics; bodies: {list(self.body_names)}") from None

  def site(self, name: str) -> int:
    try:
      return self.site_names.index(name)
    except ValueError:
      raise UnknownName(f"no site {name!r} in the clip's kinematics; sites: {list(self.site_names)}") from None

  def pose(self, body: str) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) position and (T, 4) orientation of one body."""
    i = self.body(body)
    return self.body_pos_w[:, i], self.body_quat_w[:, i]

  def velocity(self, body: str) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) linear and (T, 3) angular world-frame velocity of one body's origin."""
    i = self.body(body)
    return self.body_lin_vel_w[:, i], self.body_ang_vel_w[:, i]


def _quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
  out = np.zeros(3)
  qc = q.copy()
  qc[1:] *= -1
  mujoco.mju_rotVecQuat(out, v, qc)
  return out


def forward_kinematics(clip: MotionClip, model: mujoco.MjModel, prefix: str = "robot/") -> MotionKinematics:
  """Kinematics of the clip's robot in `model` (whose joints named prefix + clip joint name)."""
  data = mujoco.MjData(model)
  qpos_adr, dof_adr = [], []
  for name in clip.robot.joint_names:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
    if j < 0:
      raise MotionFormatError(f"clip joint {name!r} has no joint {prefix + name!r} in the model")
    qpos_adr.append(model.jnt_qposadr[j])
    dof_adr.append(model.jnt_dofadr[j])
  root = _free_root(model, prefix)
  if (root is None) != (clip.robot.root is None):
    raise MotionFormatError(f"the clip's robot {'has' if clip.robot.root else 'lacks'} a free root, the model's does not")
  bodies = [b for b in range(model.nbody) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith(prefix)]
  sites = [s for s in range(model.nsite) if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s) or "").startswith(prefix)]
  T, B = clip.num_frames, len(bodies)
  pos = np.zeros((T, B, 3), np.float32)
  quat = np.zeros((T, B, 4), np.float32)
  lin = np.zeros((T, B, 3), np.float32)
  ang = np.zeros((T, B, 3), np.float32)
  site_pos = np.zeros((T, len(sites), 3), np.float32)
  qpos_adr, dof_adr = np.array(qpos_adr, int), np.array(dof_adr, int)
  velocity = np.zeros(6)
  for t in range(T):
    data.qpos[:] = model.qpos0
    data.qvel[:] = 0.0
    data.qpos[qpos_adr] = clip.robot.joint_pos[t]
    data.qvel[dof_adr] = clip.robot.joint_vel[t]
    if root is not None:
      qa, da = root
      r = clip.robot.root
      data.qpos[qa : qa + 3] = r.pos[t]
      data.qpos[qa + 3 : qa + 7] = r.quat[t]
      data.qvel[da : da + 3] = r.lin_vel[t]
      data.qvel[da + 3 : da + 6] = _quat_rotate_inverse(r.quat[t].astype(np.float64), r.ang_vel[t].astype(np.float64))
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_comVel(model, data)
    pos[t] = data.xpos[bodies]
    quat[t] = data.xquat[bodies]
    site_pos[t] = data.site_xpos[sites]
    for k, b in enumerate(bodies):
      mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, b, velocity, 0)
      ang[t, k] = velocity[:3]
      lin[t, k] = velocity[3:]
  strip = len(prefix)
  return MotionKinematics(
    body_names=tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)[strip:] for b in bodies),
    body_pos_w=pos, body_quat_w=quat, body_lin_vel_w=lin, body_ang_vel_w=ang,
    site_names=tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s)[strip:] for s in sites),
    site_pos_w=site_pos,
  )


def _free_root(model: mujoco.MjModel, prefix: str) -> tuple[int, int] | None:
  for j in range(model.njnt):
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
    if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE and (name.startswith(prefix) or _body_prefixed(model, j, prefix)):
      return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
  return None


def _body_prefixed(model: mujoco.MjModel, joint: int, prefix: str) -> bool:
  body = model.jnt_bodyid[joint]
  return (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or "").startswith(prefix)
