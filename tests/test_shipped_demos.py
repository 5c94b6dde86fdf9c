"""The shipped demonstration sets: each clip loads, lasts 8-15 s and shows its task's success in the
recorded state (not only in the operator's word), and the sets are what their report says."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.motion.clip import load_clip
from coordex.motion.kinematics import forward_kinematics
from coordex.scene import Scene, SceneCfg
from coordex_tasks.robots import DEX3, WUJI
from coordex_tasks.tracking_hand.hand_library import recorded_hand

DEMOS = Path(__file__).resolve().parents[1] / "assets" / "demos"


def _clips(task: str):
  folder = DEMOS / task
  report = json.loads((folder / "report.json").read_text())
  files = sorted(folder.glob("*.npz"))
  assert [f.name for f in files] == sorted(a["file"] for a in report["attempts"] if a["file"])
  assert report["summary"]["clips"] == len(files) >= 20
  return [load_clip(f, fps=60) for f in files]


@pytest.mark.parametrize("task", ["walkgrab", "walkgrab_dex3"])
def test_walkgrab_clips_carry_the_bottle_past_2_m(task):
  for clip in _clips(task):
    assert 8.0 <= clip.duration_s <= 15.0
    bottle = clip.objects["bottle"].root.pos
    assert clip.robot.root.pos[:, 0].max() > 2.0 and bottle[:, 2].max() - bottle[0, 2] > 0.02


@pytest.mark.parametrize("task", ["walkgrab", "walkgrab_dex3"])
def test_walkgrab_clips_grip_the_bottle_with_their_hand_while_carrying_it(task):
  hand = {"walkgrab": WUJI, "walkgrab_dex3": DEX3}[task]
  model = Scene(SceneCfg(num_envs=1, entities={"robot": hand.robot()}), torch.device("cpu")).mj_model
  for clip in _clips(task)[:4]:
    assert recorded_hand(clip.robot.joint_names) is hand
    kin = forward_kinematics(clip, model)
    tips = np.stack([kin.site_pos_w[:, kin.site(s)] for s in hand.fingertip_sites], axis=1)
    bottle = clip.objects["bottle"].root.pos
    # 1 s before the end (the carry): the fingertips lie around the 3.25 cm bottle, off its axis by
    # 3-8 cm on average (measured on the first four clips: Dex3-1 4.3-4.6 cm, WUJI 5.4-5.9 cm).
    off_axis = np.linalg.norm((tips[-60] - bottle[-60])[:, :2], axis=1).mean()
    assert 0.03 < off_axis < 0.08, (task, off_axis)


def test_openfridge_clips_open_the_door_past_60_degrees_and_hold_it():
  for clip in _clips("openfridge"):
    assert 8.0 <= clip.duration_s <= 15.0
    door = clip.objects["fridge"].joint_pos[:, list(clip.objects["fridge"].joint_names).index("hinge")]
    assert door[0] == pytest.approx(0.0, abs=1e-3)
    assert door.max() >= math.radians(60.0) and door[-1] >= math.radians(60.0)
    assert np.sum(door >= math.radians(35.0)) >= 30


def test_walkpickturn_clips_lift_the_cube_and_turn_round_with_it():
  for clip in _clips("walkpickturn"):
    assert 8.0 <= clip.duration_s <= 15.0
    cube = clip.objects["cube"].root.pos
    assert cube[:, 2].max() - cube[0, 2] > 0.10 and cube[-1, 2] - cube[0, 2] > 0.10  # lifted, and still held
    w, x, y, z = clip.robot.root.quat.T
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    turned = np.angle(np.exp(1j * (yaw[-1] - yaw[0] - np.pi)))  # how far from half a turn
    assert abs(turned) < 0.4
