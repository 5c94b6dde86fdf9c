"""Clip edits that keep a clip valid: re-timing, and one body of a robot taken out as a floating root.

Both return new MotionClips at the same fps that `save_clip` accepts; neither touches the input.
"""

from __future__ import annotations

import copy

import numpy as np

from coordex.motion.clip import EntityMotion, MotionClip, RootMotion
from coordex.motion.kinematics import MotionKinematics


def _slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
  dot = np.sum(q0 * q1, axis=-1, keepdims=True)
  q1 = np.where(dot < 0, -q1, q1)
  dot = np.abs(dot).clip(max=1.0)
  theta = np.arccos(dot)
  small = theta < 1e-6
  sin = np.where(small, 1.0, np.sin(theta))
  a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin)
  b = np.where(small, w, np.sin(w * theta) / sin)
  out = a * q0 + b * q1
  return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _resample(values: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> np.ndarray:
  return (1.0 - w) * values[lo] + w * values[hi]


def retime(clip: MotionClip, speed: float) -> MotionClip:
  """The clip played `speed` times as fast (speed > 0): frames interpolated (positions linearly,
  quaternions by slerp), velocities interpolated and multiplied by speed."""
  if speed <= 0:
    raise ValueError(f"speed must be positive, got {speed}")
  T = clip.num_frames
  frames = max(1, int(round((T - 1) / speed)) + 1)
  source = np.minimum(np.arange(frames) * speed, T - 1)
  lo = np.floor(source).astype(int)
  hi = np.minimum(lo + 1, T - 1)
  w = (source - lo)[:, None].astype(np.float32)

  def entity(m: EntityMotion) -> EntityMotion:
    root = None
    if m.root is not None:
      root = RootMotion(
        pos=_resample(m.root.pos, lo, hi, w), quat=_slerp(m.root.quat[lo], m.root.quat[hi], w).astype(np.float32),
        lin_vel=speed * _resample(m.root.lin_vel, lo, hi, w), ang_vel=speed * _resample(m.root.ang_vel, lo, hi, w),
      )
    return EntityMotion(m.joint_names, _resample(m.joint_pos, lo, hi, w), speed * _resample(m.joint_vel, lo, hi, w), root)

  meta = {**clip.meta, "retimed": {"speed": speed, "from_frames": T}}
  return MotionClip(clip.fps, entity(clip.robot), {k: entity(v) for k, v in clip.objects.items()}, meta)


def body_as_floating(clip: MotionClip, kinematics: MotionKinematics, body: str, joint_names: tuple[str, ...],
                     meta: dict | None = None, objects: bool = False) -> MotionClip:
  """A clip of `body` as a free root (its world pose and velocity from the kinematics) carrying the
  robot's joints `joint_names`: e.g. the palm and fingers of a hand, for a floating-hand env. With
  `objects`, the clip's objects come along (in the same world frame)."""
  cols = [clip.robot.joint_names.index(n) for n in joint_names]
  pos, quat = kinematics.pose(body)
  lin, ang = kinematics.velocity(body)
  robot = EntityMotion(tuple(joint_names), clip.robot.joint_pos[:, cols].copy(), clip.robot.joint_vel[:, cols].copy(),
                       RootMotion(pos.copy(), quat.copy(), lin.copy(), ang.copy()))
  kept = {name: copy.deepcopy(motion) for name, motion in clip.objects.items()} if objects else {}
  return MotionClip(clip.fps, robot, kept,
                    {**clip.meta, "floating_body": body, **(meta or {})})
