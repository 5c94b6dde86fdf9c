"""The reference-motion file: exact round trip, forward kinematics, and one clear error per bad file."""

from __future__ import annotations

import json
import zipfile

import mujoco
import numpy as np
import pytest
import torch

from coordex.motion.clip import (
  POSITION_STEP,
  VELOCITY_STEP,
  EntityMotion,
  MotionClip,
  MotionFormatError,
  RootMotion,
  load_clip,
  save_clip,
)
from coordex.motion.kinematics import forward_kinematics
from coordex.scene import Scene, SceneCfg
from coordex_tasks.robots import g1_wuji_entity

T = 12


def _quat(rng: np.random.Generator, n: int) -> np.ndarray:
  q = rng.normal(size=(n, 4))
  return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)


def _clip(joint_names: tuple[str, ...], seed: int = 0) -> MotionClip:
  rng = np.random.default_rng(seed)
  J = len(joint_names)
  f = lambda *shape: rng.normal(size=shape).astype(np.float32)  # noqa: E731
  robot = EntityMotion(joint_names, 0.1 * f(T, J), f(T, J),
                       RootMotion(f(T, 3) + [0, 0, 0.75], _quat(rng, T), f(T, 3), f(T, 3)))
  bottle = EntityMotion((), np.zeros((T, 0), np.float32), np.zeros((T, 0), np.float32),
                        RootMotion(f(T, 3), _quat(rng, T), f(T, 3), f(T, 3)))
  return MotionClip(fps=60, robot=robot, objects={"bottle": bottle}, meta={"task": "WalkGrab", "seed": seed})


@pytest.fixture(scope="module")
def robot_scene() -> Scene:
  return Scene(SceneCfg(num_envs=1, entities={"robot": g1_wuji_entity()}), torch.device("cpu"))


@pytest.fixture(scope="module")
def joints(robot_scene) -> tuple[str, ...]:
  return tuple(robot_scene["robot"].joint_names)


def test_clip_round_trips_within_half_a_quantization_step(tmp_path, joints):
  clip = _clip(joints)
  loaded = load_clip(save_clip(clip, tmp_path / "a.npz"), fps=60, joint_names=joints)
  assert loaded.fps == 60 and loaded.meta == clip.meta and loaded.num_frames == T
  assert set(loaded.objects) == {"bottle"}
  for name, motion in clip.entities().items():
    got = loaded.entities()[name]
    assert got.joint_names == motion.joint_names
    np.testing.assert_allclose(got.joint_pos, motion.joint_pos, atol=0.5 * POSITION_STEP + 1e-6, rtol=0)
    np.testing.assert_allclose(got.joint_vel, motion.joint_vel, atol=0.5 * VELOCITY_STEP + 1e-6, rtol=0)
    for key in ("pos", "quat", "lin_vel", "ang_vel"):
      step = VELOCITY_STEP if key.endswith("vel") else POSITION_STEP
      np.testing.assert_allclose(getattr(got.root, key), getattr(motion.root, key), atol=0.5 * step + 1e-6, rtol=0)


def test_files_store_quantized_differences_and_older_versions_still_read(tmp_path, joints):
  clip = _clip(joints)
  clip.robot.joint_pos[:, 0] = np.linspace(0.0, 50.0, T)  # steps of 45,000 quanta: too wide for int16
  path = save_clip(clip, tmp_path / "a.npz")
  assert {i.compress_type for i in zipfile.ZipFile(path).infolist()} == {zipfile.ZIP_BZIP2}
  with np.load(path) as data:
    assert int(data["format_version"]) == 3
    # Frame-to-frame differences of round(q / step): their running sum is the trajectory; int16
    # where every difference fits, column by column.
    assert data["robot/joint_pos"].dtype == np.int32 and data["robot/joint_vel"].dtype == np.int16
    assert data["robot/joint_pos"].flags.f_contiguous
    decoded = np.cumsum(data["robot/joint_pos"].astype(np.int64), axis=0) * float(data["position_step"])
    np.testing.assert_allclose(decoded, clip.robot.joint_pos, atol=0.5 * POSITION_STEP + 1e-6, rtol=0)
    v2 = {key: data[key] for key in data.files}
  # The same clip written again is the same bytes (fixed entry dates), and a version 2 file (the same
  # differences as int32, deflate) reads to the same trajectories.
  entries = zipfile.ZipFile(path).infolist()
  assert {(e.date_time, e.create_system) for e in entries} == {((1980, 1, 1, 0, 0, 0), 3)}
  assert save_clip(clip, tmp_path / "b.npz").read_bytes() == path.read_bytes()
  v2["format_version"] = np.array(2)
  v2.update({k: np.ascontiguousarray(v, dtype=np.int32) for k, v in v2.items() if v.dtype == np.int16})
  np.savez_compressed(tmp_path / "v2.npz", **v2)
  np.testing.assert_array_equal(load_clip(tmp_path / "v2.npz").robot.joint_vel, load_clip(path).robot.joint_vel)
  v2["robot/joint_vel"] = v2["robot/joint_vel"].astype(np.int16)
  np.savez_compressed(tmp_path / "v2_int16.npz", **v2)
  with pytest.raises(MotionFormatError, match="'robot/joint_vel': has dtype int16, version 2 stores int32"):
    load_clip(tmp_path / "v2_int16.npz")
  v1 = load_clip(_write(tmp_path, _arrays(joints)), fps=60, joint_names=joints)
  np.testing.assert_array_equal(v1.robot.joint_pos, _clip(joints).robot.joint_pos)


def test_forward_kinematics_gives_poses_and_velocities_of_every_body(robot_scene, joints):
  clip = _clip(joints)
  kin = forward_kinematics(clip, robot_scene.mj_model)
  nbody = sum(1 for b in range(robot_scene.mj_model.nbody)
              if (mujoco.mj_id2name(robot_scene.mj_model, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith("robot/"))
  assert kin.body_pos_w.shape == (T, nbody, 3) and kin.body_quat_w.shape == (T, nbody, 4)
  pelvis = kin.body("pelvis")
  np.testing.assert_allclose(kin.body_pos_w[:, pelvis], clip.robot.root.pos, atol=1e-6)
  np.testing.assert_allclose(np.abs(np.sum(kin.body_quat_w[:, pelvis] * clip.robot.root.quat, axis=1)), 1.0, atol=1e-5)
  # The root's world-frame twist comes back at the pelvis origin (the root body).
  np.testing.assert_allclose(kin.body_lin_vel_w[:, pelvis], clip.robot.root.lin_vel, atol=1e-5)
  np.testing.assert_allclose(kin.body_ang_vel_w[:, pelvis], clip.robot.root.ang_vel, atol=1e-5)
  # A fingertip's velocity matches the finite difference of its position for a slow, smooth clip.
  slow = _clip(joints)
  t = np.arange(T, dtype=np.float32)[:, None] / 60
  slow.robot.joint_pos = np.broadcast_to(0.3 * np.sin(2 * t), (T, len(joints))).astype(np.float32).copy()
  slow.robot.joint_vel = np.broadcast_to(0.6 * np.cos(2 * t), (T, len(joints))).astype(np.float32).copy()
  slow.robot.root = RootMotion(np.tile([0, 0, 0.75], (T, 1)).astype(np.float32), np.tile([1, 0, 0, 0], (T, 1)).astype(
    np.float32), np.zeros((T, 3), np.float32), np.zeros((T, 3), np.float32))
  kin = forward_kinematics(slow, robot_scene.mj_model)
  tip = kin.body("right_finger2_link4")
  numeric = (kin.body_pos_w[2:, tip] - kin.body_pos_w[:-2, tip]) * 30.0
  np.testing.assert_allclose(kin.body_lin_vel_w[1:-1, tip], numeric, atol=2e-3)
  assert kin.site("right_thumb_tip") >= 0


def _write(tmp_path, arrays: dict) -> str:
  path = tmp_path / "bad.npz"
  np.savez(path, **arrays)
  return str(path)


def _arrays(joints) -> dict:
  clip = _clip(joints)
  arrays = {"format_version": np.array(1), "fps": np.array(60), "meta": np.array(json.dumps(clip.meta)),
            "entities": np.array(["robot", "bottle"])}
  for name, motion in clip.entities().items():
    arrays[f"{name}/joint_names"] = np.array(motion.joint_names, dtype=np.str_).reshape(-1)
    arrays[f"{name}/joint_pos"] = motion.joint_pos
    arrays[f"{name}/joint_vel"] = motion.joint_vel
    for key in ("pos", "quat", "lin_vel", "ang_vel"):
      arrays[f"{name}/root_{key}"] = getattr(motion.root, key)
  return arrays


def _drop(key):
  return lambda a: a.pop(key)


def _set(key, value):
  return lambda a: a.__setitem__(key, value(a) if callable(value) else value)


def _nan(key):
  def edit(a):
    a[key] = a[key].copy()
    a[key][3, 0] = np.nan
  return edit


BAD_FILES = {
  "missing field": (_drop("robot/joint_vel"), "missing field 'robot/joint_vel'"),
  "wrong joint count": (_set("robot/joint_names", lambda a: a["robot/joint_names"][:-1]), "has 48 joints, the robot has 49"),
  "wrong joint names": (_set("robot/joint_names", lambda a: np.roll(a["robot/joint_names"], 1)),
                        "differs from the robot's joint order"),
  "NaN": (_nan("robot/joint_pos"), "NaN or Inf (first at frame 3)"),
  "Inf": (lambda a: a.__setitem__("bottle/root_pos", np.full_like(a["bottle/root_pos"], np.inf)), "NaN or Inf"),
  "fps": (_set("fps", np.array(50)), "is 50 but the env runs at 60"),
  "zero length": (lambda a: [a.__setitem__(k, v[:0]) for k, v in list(a.items()) if v.ndim == 2], "zero frames"),
  "non-unit quaternion": (lambda a: a.__setitem__("robot/root_quat", 1.1 * a["robot/root_quat"]),
                          "not a unit quaternion at frame 0"),
  "frame count mismatch": (lambda a: a.__setitem__("robot/joint_vel", a["robot/joint_vel"][:-2]), "has 10 frames"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_each_bad_file_gets_an_error_naming_the_file_and_field(tmp_path, joints, case):
  edit, message = BAD_FILES[case]
  arrays = _arrays(joints)
  edit(arrays)
  path = _write(tmp_path, arrays)
  with pytest.raises(MotionFormatError) as info:
    load_clip(path, fps=60, joint_names=joints)
  text = str(info.value)
  assert text.startswith(path) and message in text, text
  assert "\n" not in text


def test_a_good_file_loads_and_a_missing_or_foreign_file_is_refused(tmp_path, joints):
  path = _write(tmp_path, _arrays(joints))
  assert load_clip(path, fps=60, joint_names=joints).num_frames == T
  with pytest.raises(MotionFormatError, match="no such reference-motion file"):
    load_clip(tmp_path / "none.npz")
  (tmp_path / "junk.npz").write_bytes(b"not a zip")
  with pytest.raises(MotionFormatError, match="not a readable"):
    load_clip(tmp_path / "junk.npz")
