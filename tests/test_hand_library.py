"""Clip edits and the floating hand's motion library: valid files, kinematics kept, ranges held."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.cli.demos import main as demos_main
from coordex.motion.clip import load_clip
from coordex.motion.edit import retime
from coordex.motion.kinematics import forward_kinematics
from coordex.scene import Scene, SceneCfg
from coordex_tasks.robots import WUJI, WUJI_JOINT_NAMES, floating_wuji_hand_entity, g1_wuji_entity
from coordex_tasks.tracking_hand.hand_library import (
  _finger_limits,
  build_hand_library,
  demonstration_hand_clips,
  synthetic_hand_clip,
)

DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]


@pytest.fixture(scope="module")
def robot_scene() -> Scene:
  return Scene(SceneCfg(num_envs=1, entities={"robot": g1_wuji_entity()}), torch.device("cpu"))


@pytest.fixture(scope="module")
def hand_scene() -> Scene:
  return Scene(SceneCfg(num_envs=1, entities={"robot": floating_wuji_hand_entity()}, ground=False), torch.device("cpu"))


def test_demonstration_hand_clip_replays_the_palm_and_fingers(robot_scene, hand_scene):
  (hand,) = demonstration_hand_clips(DEMO, speeds=(1.0,), scene=robot_scene)
  demo = load_clip(DEMO)
  kin = forward_kinematics(demo, robot_scene.mj_model)
  palm_pos, palm_quat = kin.pose("right_palm_link")
  np.testing.assert_array_equal(hand.robot.root.pos, palm_pos)
  cols = [demo.robot.joint_names.index(n) for n in WUJI_JOINT_NAMES]
  np.testing.assert_array_equal(hand.robot.joint_pos, demo.robot.joint_pos[:, cols])
  # The floating hand's own kinematics of the clip put its palm where the G1's palm was.
  hand_kin = forward_kinematics(hand, hand_scene.mj_model)
  np.testing.assert_allclose(hand_kin.pose("right_palm_link")[0], palm_pos, atol=1e-5)
  np.testing.assert_allclose(hand_kin.body_pos_w[:, hand_kin.body("right_finger2_link4")],
                             kin.body_pos_w[:, kin.body("right_finger2_link4")], atol=1e-4)


def test_commanded_fingers_close_past_the_recorded_joints_on_the_bottle(robot_scene, tmp_path):
  demo = load_clip(DEMO)
  (recorded,) = demonstration_hand_clips(DEMO, speeds=(1.0,), scene=robot_scene)
  (commanded,) = demonstration_hand_clips(DEMO, speeds=(1.0,), scene=robot_scene, fingers="commanded")
  np.testing.assert_array_equal(commanded.robot.root.pos, recorded.robot.root.pos)  # the palm is unchanged
  q, target = recorded.robot.joint_pos, commanded.robot.joint_pos
  open_, closed = WUJI.pose({}), WUJI.pose(WUJI.power_grasp)
  np.testing.assert_allclose(target[0], open_, atol=1e-6)
  np.testing.assert_allclose(target[-1], closed, atol=1e-6)  # the power grasp, held to the end
  # The recorded hand stalls on the bottle well short of it: that gap is the grip.
  assert float((target[-1] - q[-1]).mean()) > 0.2
  # Closing starts with the recorded fingers' own closing (walking sways them only a little) and takes
  # the clip's close_time.
  _, recorded_closure = WUJI.closure(q)
  _, commanded_closure = WUJI.closure(target)
  start = int(np.argmax(commanded_closure > 1e-6))
  assert recorded_closure[:start].max() < 0.05 and recorded_closure[start] < 0.06
  assert recorded_closure[start + 5] > 0.2  # the recorded hand follows within a few frames
  done = int(np.argmax(commanded_closure > 1 - 1e-6))
  assert abs((done - start + 1) / demo.fps - demo.meta["operator"]["close_time"]) <= 1.0 / demo.fps
  np.testing.assert_allclose(commanded.robot.joint_vel[1:-1], (target[2:] - target[:-2]) * 30.0, atol=1e-3)
  with pytest.raises(SystemExit, match="fingers='measured': give one of recorded, commanded"):
    demos_main([f"hand_library={tmp_path / 'x'}", "fingers=measured"])
  openfridge = sorted((DEMO.parents[1] / "openfridge").glob("*.npz"))[0]
  with pytest.raises(ValueError, match="no WalkGrab demonstration"):
    demonstration_hand_clips(openfridge, speeds=(1.0,), scene=robot_scene, fingers="commanded")


def test_retime_changes_length_and_scales_velocities(robot_scene):
  (hand,) = demonstration_hand_clips(DEMO, speeds=(1.0,), scene=robot_scene)
  slow = retime(hand, 0.5)
  assert slow.num_frames == 2 * (hand.num_frames - 1) + 1
  np.testing.assert_allclose(slow.robot.joint_pos[::2], hand.robot.joint_pos, atol=1e-6)
  np.testing.assert_allclose(slow.robot.joint_vel[::2], 0.5 * hand.robot.joint_vel, atol=1e-6)
  np.testing.assert_allclose(np.linalg.norm(slow.robot.root.quat, axis=1), 1.0, atol=1e-5)
  with pytest.raises(ValueError, match="speed must be positive"):
    retime(hand, 0.0)


def test_synthetic_clip_stays_in_range_and_its_velocities_match_its_motion(robot_scene):
  limits = _finger_limits(robot_scene.mj_model, WUJI)
  clip = synthetic_hand_clip(np.random.default_rng(0), np.array([0.3, -0.2, 0.8]), np.array([1.0, 0, 0, 0]), limits, 6.0)
  q = clip.robot.joint_pos
  assert clip.num_frames == 360
  assert (q >= limits[:, 0] - 1e-6).all() and (q <= limits[:, 1] + 1e-6).all()
  assert np.ptp(q, axis=0).max() > 0.5  # the fingers really move between poses
  root = clip.robot.root
  assert np.abs(root.pos - root.pos[0]).max() < 0.13
  numeric = (root.pos[2:] - root.pos[:-2]) * 30.0
  np.testing.assert_allclose(root.lin_vel[1:-1], numeric, atol=1e-4)


def test_library_files_are_valid_floating_hand_clips_and_reproducible(tmp_path, hand_scene):
  summary = build_hand_library(DEMO, tmp_path / "a", seed=3, speeds=(0.8, 1.0), synthetic=2, synthetic_s=(2.0, 3.0))
  assert summary["clips"] == 4 and summary["from_demonstrations"] == 2
  files = sorted((tmp_path / "a").glob("*.npz"))
  assert len(files) == 4
  for f in files:
    load_clip(f, fps=60, joint_names=tuple(hand_scene["robot"].joint_names))
  build_hand_library(DEMO, tmp_path / "b", seed=3, speeds=(0.8, 1.0), synthetic=2, synthetic_s=(2.0, 3.0))
  for f in files:
    a, b = np.load(f), np.load(tmp_path / "b" / f.name)
    assert all(np.array_equal(a[k], b[k]) for k in a.files)
  with pytest.raises(SystemExit, match="already holds clips"):
    demos_main([f"hand_library={tmp_path / 'a'}"])
  with pytest.raises(SystemExit, match="synthetic=-1: must be 0 or more"):
    demos_main([f"hand_library={tmp_path / 'c'}", "synthetic=-1"])
