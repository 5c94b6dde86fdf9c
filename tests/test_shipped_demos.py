"""The shipped demonstration sets: each clip loads, lasts 8-15 s and shows its task's success in the
recorded state (not only in the operator's word), and the sets are what their report says."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from coordex.motion.clip import load_clip

DEMOS = Path(__file__).resolve().parents[1] / "assets" / "demos"


def _clips(task: str):
  folder = DEMOS / task
  report = json.loads((folder / "report.json").read_text())
  files = sorted(folder.glob("*.npz"))
  assert [f.name for f in files] == sorted(a["file"] for a in report["attempts"] if a["file"])
  assert report["summary"]["clips"] == len(files) >= 20
  return [load_clip(f, fps=60) for f in files]


def test_walkgrab_clips_carry_the_bottle_past_2_m():
  for clip in _clips("walkgrab"):
    assert 8.0 <= clip.duration_s <= 15.0
    bottle = clip.objects["bottle"].root.pos
    assert clip.robot.root.pos[:, 0].max() > 2.0 and bottle[:, 2].max() - bottle[0, 2] > 0.02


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
