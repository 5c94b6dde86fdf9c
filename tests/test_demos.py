"""Demonstrations on the cpu: a fixed-seed WalkGrab attempt succeeds and its clip is physical and valid."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coordex.cli.demos import main as demos_main
from coordex.motion.clip import load_clip
from coordex.motion.collect import collect
from coordex.motion.demo_cfg import list_demos, make_demo_cfg
from coordex_tasks.objects import SIDE_TABLE_HEIGHT


# Attempt 0 of seed 6 succeeds whether it runs alone or beside 1-3 other worlds: contacts are solved per
# batch and Warp compiles its CPU kernels for the machine, so the physics differs at float precision, and
# a grasp near its margin can flip. Seed 0's first attempt drops the bottle in some of these runs.
SEED = 6


def test_fixed_seed_walkgrab_demonstration_succeeds(tmp_path):
  cfg = make_demo_cfg("WalkGrab")
  cfg.num_worlds = 1
  report = collect(cfg, num=1, seed=SEED, out=tmp_path, progress=False)
  attempt = report.attempts[0]
  assert attempt.success and not attempt.fell and attempt.file, attempt
  clip = load_clip(tmp_path / attempt.file, fps=60)
  assert 8.0 <= clip.duration_s <= 15.0
  robot, bottle = clip.robot.root, clip.objects["bottle"].root
  # Success (tab:task_success): root past x = 2 m, the bottle lifted more than 2 cm, never a fall.
  assert robot.pos[-1, 0] > 2.0
  assert bottle.pos[-1, 2] - bottle.pos[0, 2] > 0.02
  assert robot.pos[:, 2].min() > 0.5
  # The bottle starts on the table and is carried with the hand: it moves as far as the robot.
  assert bottle.pos[0, 2] == pytest.approx(SIDE_TABLE_HEIGHT + 0.11, abs=0.01)
  assert bottle.pos[-1, 0] - bottle.pos[0, 0] > 0.3
  # The grasp happened while walking (the paper's walking grasp), not standing still.
  assert attempt.meta["mean_speed_while_grasping"] > 0.2
  # Consecutive frames are one control step apart: positions move by velocity * dt.
  step = np.diff(robot.pos, axis=0) * clip.fps
  assert np.abs(step - 0.5 * (robot.lin_vel[1:] + robot.lin_vel[:-1])).mean() < 0.05
  summary = json.loads((tmp_path / "report.json").read_text())["summary"]
  assert summary["clips"] == 1 and summary["attempts"] == 1


def test_demos_cli_refuses_bad_input_before_any_work(tmp_path, capsys):
  assert "WalkGrab" in list_demos()
  for argv, message in [
    (["task=Nope"], "no demonstrations for task 'Nope'"),
    (["task=WalkGrab", "num=0"], "num='0': must be at least 1"),
    (["task=WalkGrab", "num=two"], "num='two': expected a whole number"),
    (["task=WalkGrab", "device=tpu"], "device='tpu'"),
    (["task=WalkGrab", "colour=red"], "unknown option 'colour'"),
    (["play=" + str(tmp_path / "none.npz"), "video=x.mp4"], "no such reference-motion file"),
    (["play=" + str(tmp_path / "none.npz")], "needs video="),
  ]:
    with pytest.raises(SystemExit) as info:
      demos_main(argv)
    assert message in str(info.value), (argv, info.value)
  (tmp_path / "a.npz").write_bytes(b"")
  with pytest.raises(SystemExit, match="already holds clips"):
    demos_main(["task=WalkGrab", f"out={tmp_path}"])
