"""The reference-motion file: one clip per `.npz`, at the control rate, of a robot and its objects.

Every stage after the demonstrations reads this format (the body and hand teachers, reference-state
initialisation, the priors' data). A file stores only simulated state; body poses and velocities
come from forward kinematics when a clip is loaded against a model (`coordex.motion.kinematics`), so
files stay small.

Fields of a file (T frames, J joints of an entity; quaternions w, x, y, z; world frame):

    format_version          ()        int, FORMAT_VERSION (versions 1 and 2 are read too)
    position_step           ()        float64, quantization step of positions, angles, quaternions
    velocity_step           ()        float64, quantization step of velocities
    fps                     ()        int, frames per second: the control rate of the env that recorded it
    meta                    ()        str, JSON: task, seed, operator settings, outcome
    entities                (E,)      str, entity names; 'robot' first
    <entity>/joint_names    (J,)      str, hinge/slide joint names in the order of the columns below
    <entity>/joint_pos      (T, J)    float32 [rad or m]
    <entity>/joint_vel      (T, J)    float32 [rad/s or m/s]
    <entity>/root_pos       (T, 3)    float32, free-root entities only (robot, bottle, cube) [m]
    <entity>/root_quat      (T, 4)    float32, unit quaternions
    <entity>/root_lin_vel   (T, 3)    float32, world frame [m/s]
    <entity>/root_ang_vel   (T, 3)    float32, world frame [rad/s] (MuJoCo's free-joint qvel holds it
                                      in the body frame; the recorder rotates it)

Version 3 stores each trajectory field as integer frame-to-frame differences of round(value / step)
(the first row holds the first frame), for an error of at most half a step (POSITION_STEP,
VELOCITY_STEP: 0.05 mm or mrad, 5 mm/s or mrad/s), far below what tracking resolves (its reward
sigmas are centimetres and metres per second). A field is int16 when every difference fits, else
int32; it is stored column by column (Fortran order, so each joint's differences lie together) in a
bzip2-compressed .npz, which `numpy.load` reads like any other. That is lossless against version 2
(same integers) and 29% smaller: the 40 shipped WalkGrab and OpenFridge clips went from 4.36 to
3.10 MB. Version 2 was the same differences, always int32, row by row, deflate-compressed; version 1
stored float32 as is.

An entity without a free root (the fridge) has no root_* fields; one without joints (a bottle) has
J = 0. `load_clip` checks every field and refuses a file with a clear message that names the file
and the field: nothing is repaired on the way in.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
POSITION_STEP = 1e-4
"""Quantization step of positions [m], angles [rad] and quaternion components written to version 2 and 3 files
(each file stores its own steps; files with 1e-5 read the same way)."""
VELOCITY_STEP = 1e-2
"""Quantization step of linear [m/s] and angular [rad/s] velocities written to version 2 and 3 files. With 1e-5
and 1e-4 the 20 WalkGrab clips took 3.46 MB in version 2, with these 2.17 MB (1.55 MB in version 3)."""
QUAT_TOLERANCE = 1e-3
"""Largest | |q| - 1 | accepted for a stored quaternion."""
_ROOT_FIELDS = {"root_pos": 3, "root_quat": 4, "root_lin_vel": 3, "root_ang_vel": 3}
_JOINT_FIELDS = ("joint_pos", "joint_vel")


class MotionFormatError(ValueError):
  """A reference-motion file that does not meet the format; the message names the file and field."""


@dataclass
class RootMotion:
  """A free root's trajectory (world frame)."""

  pos: np.ndarray
  quat: np.ndarray
  lin_vel: np.ndarray
  ang_vel: np.ndarray


@dataclass
class EntityMotion:
  """One entity's trajectory: its joints and, if it has a free root, the root."""

  joint_names: tuple[str, ...]
  joint_pos: np.ndarray
  joint_vel: np.ndarray
  root: RootMotion | None = None

  @property
  def num_frames(self) -> int:
    return int(self.joint_pos.shape[0])


@dataclass
class MotionClip:
  """A clip of a robot and its objects at `fps` frames per second."""

  fps: int
  robot: EntityMotion
  objects: dict[str, EntityMotion] = field(default_factory=dict)
  meta: dict[str, Any] = field(default_factory=dict)

  @property
  def num_frames(self) -> int:
    return self.robot.num_frames

  @property
  def duration_s(self) -> float:
    return self.num_frames / self.fps

  def entities(self) -> dict[str, EntityMotion]:
    return {"robot": self.robot, **self.objects}


def save_clip(clip: MotionClip, path: str | Path) -> Path:
  """Write `clip` as one compressed version 3 .npz; validates it first, as load_clip would."""
  path = Path(path)
  arrays: dict[str, np.ndarray] = {
    "format_version": np.array(FORMAT_VERSION),
    "fps": np.array(int(clip.fps)),
    "meta": np.array(json.dumps(clip.meta, sort_keys=True)),
    "entities": np.array(list(clip.entities()), dtype=np.str_),
  }
  for name, motion in clip.entities().items():
    arrays[f"{name}/joint_names"] = np.array(motion.joint_names, dtype=np.str_).reshape(-1)
    arrays[f"{name}/joint_pos"] = np.asarray(motion.joint_pos, dtype=np.float32)
    arrays[f"{name}/joint_vel"] = np.asarray(motion.joint_vel, dtype=np.float32)
    if motion.root is not None:
      for key in _ROOT_FIELDS:
        arrays[f"{name}/{key}"] = np.asarray(getattr(motion.root, key.removeprefix("root_")), dtype=np.float32)
  _validate(arrays, str(path), fps=None, joint_names=None)
  arrays["position_step"], arrays["velocity_step"] = np.array(POSITION_STEP), np.array(VELOCITY_STEP)
  for key in _trajectory_keys(arrays):
    value = arrays[key].astype(np.float64)
    q = np.round(value / _step(arrays, key)).astype(np.int64)
    if q.size and np.abs(q).max() >= 2**31 // 2:
      raise MotionFormatError(f"{path}: field {key!r}: values up to {np.abs(value).max():.3g} do not fit the "
                              "int32 encoding; a clip holds positions within kilometres and sane velocities")
    diff = np.diff(q, axis=0, prepend=np.zeros((1, q.shape[1]), np.int64))
    narrow = np.int16 if diff.size == 0 or np.abs(diff).max() <= np.iinfo(np.int16).max else np.int32
    arrays[key] = np.asfortranarray(diff.astype(narrow))
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_name(path.name + ".tmp.npz")
  _write_npz(tmp, arrays)
  tmp.replace(path)
  return path


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
  """np.savez with bzip2 instead of deflate (numpy.load reads either) and fixed entry dates and
  attributes, so the same clip always gives the same bytes."""
  with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_BZIP2) as archive:  # bzip2's default level, 9
    for key, value in arrays.items():
      entry = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
      entry.compress_type = zipfile.ZIP_BZIP2
      entry.create_system, entry.external_attr = 3, 0o644 << 16  # the same header bytes on every OS
      with archive.open(entry, "w", force_zip64=True) as out:
        np.lib.format.write_array(out, np.asanyarray(value), allow_pickle=False)


def load_clip(path: str | Path, fps: int | None = None, joint_names: tuple[str, ...] | None = None) -> MotionClip:
  """Read and check a clip. `fps` (the control rate of the env it will drive) and `joint_names` (the
  robot's joints, in order), when given, must match the file exactly."""
  path = Path(path)
  if not path.is_file():
    raise MotionFormatError(f"{path}: no such reference-motion file")
  try:
    with np.load(path, allow_pickle=False) as data:
      arrays = {key: data[key] for key in data.files}
  except (OSError, ValueError, EOFError) as err:
    raise MotionFormatError(f"{path}: not a readable .npz reference-motion file ({err})") from None
  _decode(arrays, str(path))
  _validate(arrays, str(path), fps, joint_names)
  entities = {}
  for name in arrays["entities"].tolist():
    root = None
    if f"{name}/root_pos" in arrays:
      root = RootMotion(*(arrays[f"{name}/{key}"] for key in _ROOT_FIELDS))
    entities[name] = EntityMotion(
      joint_names=tuple(arrays[f"{name}/joint_names"].tolist()),
      joint_pos=arrays[f"{name}/joint_pos"],
      joint_vel=arrays[f"{name}/joint_vel"],
      root=root,
    )
  robot = entities.pop("robot")
  meta = json.loads(str(arrays["meta"]))
  return MotionClip(fps=int(arrays["fps"]), robot=robot, objects=entities, meta=meta)


def _trajectory_keys(arrays: dict[str, np.ndarray]) -> list[str]:
  fields = (*_JOINT_FIELDS, *_ROOT_FIELDS)
  return [k for k in arrays if "/" in k and k.split("/", 1)[1] in fields]


def _step(arrays: dict[str, np.ndarray], key: str) -> float:
  return float(arrays["velocity_step" if key.endswith("_vel") else "position_step"])


def _decode(arrays: dict[str, np.ndarray], where: str) -> None:
  """Turn a version 2 or 3 file's quantized differences back into float32 trajectories, in place."""
  version = arrays.get("format_version")
  if version is None or version.shape != () or int(version) not in READABLE_VERSIONS:
    found = None if version is None else version.tolist()
    raise MotionFormatError(f"{where}: field 'format_version': is {found}, this reader reads versions {READABLE_VERSIONS}")
  if int(version) == 1:
    return
  for key in ("position_step", "velocity_step"):
    step = arrays.get(key)
    if step is None or step.shape != () or not float(step) > 0:
      raise MotionFormatError(f"{where}: field {key!r}: a version {int(version)} file needs a positive scalar step")
  stored = (np.int32,) if int(version) == 2 else (np.int16, np.int32)
  for key in _trajectory_keys(arrays):
    value = arrays[key]
    if value.dtype not in stored:
      names = " or ".join(np.dtype(t).name for t in stored)
      raise MotionFormatError(f"{where}: field {key!r}: has dtype {value.dtype}, version {int(version)} stores "
                              f"{names} differences")
    arrays[key] = (np.cumsum(value.astype(np.int64), axis=0) * _step(arrays, key)).astype(np.float32)


def _validate(arrays: dict[str, np.ndarray], where: str, fps: int | None, joint_names: tuple[str, ...] | None) -> None:
  def fail(key: str, message: str) -> None:
    raise MotionFormatError(f"{where}: field {key!r}: {message}")

  def need(key: str) -> np.ndarray:
    if key not in arrays:
      raise MotionFormatError(f"{where}: missing field {key!r}")
    return arrays[key]

  version = need("format_version")
  if version.shape != () or int(version) not in READABLE_VERSIONS:
    fail("format_version", f"is {version.tolist()}, this reader reads versions {READABLE_VERSIONS}")
  file_fps = need("fps")
  if file_fps.shape != () or not np.issubdtype(file_fps.dtype, np.integer) or int(file_fps) <= 0:
    fail("fps", f"must be a positive integer, got {file_fps.tolist()}")
  if fps is not None and int(file_fps) != int(fps):
    fail("fps", f"is {int(file_fps)} but the env runs at {fps} control steps per second; record or resample at {fps}")
  need("meta")
  try:
    json.loads(str(arrays["meta"]))
  except json.JSONDecodeError as err:
    fail("meta", f"is not JSON ({err})")
  names = need("entities").tolist()
  if not isinstance(names, list) or not names or names[0] != "robot":
    fail("entities", f"must list the entity names with 'robot' first, got {names}")
  frames = None
  for name in names:
    joints = need(f"{name}/joint_names").tolist()
    if len(set(joints)) != len(joints):
      fail(f"{name}/joint_names", "has duplicate names")
    if name == "robot" and joint_names is not None and tuple(joints) != tuple(joint_names):
      if len(joints) != len(joint_names):
        fail("robot/joint_names", f"has {len(joints)} joints, the robot has {len(joint_names)}: {list(joint_names)}")
      wrong = [(i, a, b) for i, (a, b) in enumerate(zip(joints, joint_names)) if a != b]
      fail("robot/joint_names", f"differs from the robot's joint order, first at column {wrong[0][0]}: "
           f"{wrong[0][1]!r} where the robot has {wrong[0][2]!r}")
    widths = {key: len(joints) for key in _JOINT_FIELDS}
    if f"{name}/root_pos" in arrays or name == "robot":
      widths.update(_ROOT_FIELDS)
    for key, width in widths.items():
      full = f"{name}/{key}"
      value = need(full)
      if value.ndim != 2 or value.shape[1] != width:
        fail(full, f"has shape {value.shape}, expected (frames, {width})")
      if not np.issubdtype(value.dtype, np.floating):
        fail(full, f"has dtype {value.dtype}, expected floating point")
      if frames is None:
        frames = value.shape[0]
        if frames == 0:
          fail(full, "has zero frames; a clip needs at least one")
      elif value.shape[0] != frames:
        fail(full, f"has {value.shape[0]} frames, other fields have {frames}")
      bad = ~np.isfinite(value)
      if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        fail(full, f"holds NaN or Inf (first at frame {frame})")
    quat_key = f"{name}/root_quat"
    if quat_key in arrays:
      norm_error = np.abs(np.linalg.norm(arrays[quat_key], axis=1) - 1.0)
      if norm_error.max() > QUAT_TOLERANCE:
        frame = int(norm_error.argmax())
        fail(quat_key, f"is not a unit quaternion at frame {frame} (norm {1 + norm_error[frame]:.6f}); "
             "store normalized (w, x, y, z) quaternions")


def clip_summary(clip: MotionClip) -> str:
  objects = ", ".join(clip.objects) or "none"
  return (f"{clip.num_frames} frames at {clip.fps} fps ({clip.duration_s:.2f} s), "
          f"{len(clip.robot.joint_names)} robot joints, objects: {objects}")
