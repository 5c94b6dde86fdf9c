"""A library of reference clips on the device: what a motion-tracking command reads each step.

All clips are loaded (and validated) against the env's robot, run through forward kinematics once,
and concatenated frame-wise: a world's reference is row `clip_start[clip] + frame` of every table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from coordex.motion.clip import MotionClip, MotionFormatError, load_clip
from coordex.motion.kinematics import forward_kinematics


def _resolve(path: str | Path) -> Path:
  from coordex.assets import resolve_asset_path

  return resolve_asset_path(path)


def motion_files(source: str | Path | tuple[str, ...] | list[str]) -> list[Path]:
  """A folder of .npz clips, one file, or a list of files; refuses an empty selection. Relative paths
  that do not exist from the working folder are looked up under assets/ (e.g. 'demos/walkgrab')."""
  if isinstance(source, (str, Path)):
    path = _resolve(source)
    if path.is_dir():
      files = sorted(path.glob("*.npz"))
      if not files:
        raise MotionFormatError(f"{path}: no .npz reference-motion files in this folder")
      return files
    files = [path]
  else:
    files = [_resolve(p) for p in source]
  if not files:
    raise MotionFormatError("no reference-motion files given")
  for path in files:
    if not path.is_file():
      raise MotionFormatError(f"{path}: no such reference-motion file or folder")
  return files


class MotionLibrary:
  """Reference tables (frames of all clips, on `device`) for the robot entity of a scene.

  joint_pos/joint_vel (F, J) in the robot entity's joint order; root_* (F, 3|4) of the pelvis;
  body_* (F, B, 3|4) of `body_names`; site_pos_w (F, S, 3) of `site_names`; objects[name] the root pose/velocity and joints of each of
  `objects` (what reset_to_motion replays with the robot; a body-tracking env leaves them out).
  """

  def __init__(self, source, scene, body_names: tuple[str, ...], fps: int, device: torch.device, prefix: str = "robot/",
               objects: tuple[str, ...] = (), site_names: tuple[str, ...] = ()):
    robot = scene[prefix.rstrip("/")]
    self.files = motion_files(source)
    clips = [load_clip(f, fps=fps, joint_names=tuple(robot.joint_names)) for f in self.files]
    for f, clip in zip(self.files, clips):
      lacking = [o for o in objects if o not in clip.objects]
      if lacking:
        raise MotionFormatError(f"{f}: has no object {lacking[0]!r} to replay; the clip's objects: {list(clip.objects)}")
    missing = [o for o in objects if o not in scene.entities]
    if missing:
      raise MotionFormatError(f"objects {missing} to replay are not in the env's scene {list(scene.entities)}")
    self.fps = fps
    self.body_names = tuple(body_names)
    self.clip_length = torch.tensor([c.num_frames for c in clips], device=device)
    self.clip_start = torch.cumsum(self.clip_length, 0) - self.clip_length
    kins = [forward_kinematics(c, scene.mj_model, prefix) for c in clips]
    cols = [kins[0].body(name) for name in body_names]

    def cat(values) -> torch.Tensor:
      return torch.as_tensor(np.concatenate(values, axis=0), dtype=torch.float32, device=device)

    self.joint_pos = cat([c.robot.joint_pos for c in clips])
    self.joint_vel = cat([c.robot.joint_vel for c in clips])
    self.root_pos = cat([c.robot.root.pos for c in clips])
    self.root_quat = cat([c.robot.root.quat for c in clips])
    self.root_lin_vel = cat([c.robot.root.lin_vel for c in clips])
    self.root_ang_vel = cat([c.robot.root.ang_vel for c in clips])
    self.body_pos_w = cat([k.body_pos_w[:, cols] for k in kins])
    self.body_quat_w = cat([k.body_quat_w[:, cols] for k in kins])
    self.body_lin_vel_w = cat([k.body_lin_vel_w[:, cols] for k in kins])
    self.body_ang_vel_w = cat([k.body_ang_vel_w[:, cols] for k in kins])
    site_cols = [kins[0].site(name) for name in site_names]
    self.site_names = tuple(site_names)
    self.site_pos_w = cat([k.site_pos_w[:, site_cols] for k in kins])
    self.objects: dict[str, dict[str, torch.Tensor]] = {}
    for name in objects:
      motions = [c.objects[name] for c in clips]
      table = {"joint_pos": cat([m.joint_pos for m in motions]), "joint_vel": cat([m.joint_vel for m in motions])}
      if motions[0].root is not None:
        for key in ("pos", "quat", "lin_vel", "ang_vel"):
          table[f"root_{key}"] = cat([getattr(m.root, key) for m in motions])
      self.objects[name] = table
    self.clips: list[MotionClip] = clips

  @property
  def num_clips(self) -> int:
    return int(self.clip_length.numel())

  @property
  def num_frames(self) -> int:
    return int(self.clip_length.sum())

  def rows(self, clip: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
    """Table rows of (clip, frame) pairs."""
    return self.clip_start[clip] + frame
