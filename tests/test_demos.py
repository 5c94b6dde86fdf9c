"""Demonstrations on the cpu: one of a fixed seed's first WalkGrab attempts succeeds and its clip is physical
and valid, with the WUJI hand and with the Dex3-1 (whose side grasp puts the bottle where its power grasp
holds it)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coordex.cli.demos import main as demos_main
from coordex.motion.clip import load_clip
from coordex.motion.collect import collect
from coordex.motion.demo_cfg import list_demos, make_demo_cfg
from coordex_tasks.demos.common import quat_mul, rotate, yaw_quat
from coordex_tasks.demos.walkgrab import DEX3_SIDE_GRASP, WUJI_SIDE_GRASP
from coordex_tasks.objects import SIDE_TABLE_HEIGHT
from coordex_tasks.robots import DEX3
from coordex_tasks.robots.g1_with_hand import WUJI_MOUNT_QUAT


# Contacts are solved per batch and Warp compiles its CPU kernels for the machine, so the physics differs at
# float precision between machines and batch sizes, and a grasp near its margin can flip: attempt 0 of seed 6
# succeeds alone on some machines and knocks the bottle over on others, where attempt 1 succeeds. The WalkGrab
# test records seed 6's first three attempts alone and takes the first success (the operator succeeds in
# about 60% of attempts).
SEED, ATTEMPTS = 6, 3
DEX3_SEED = 1  # attempt 0 succeeds alone and beside 3 other worlds; beside 1 it loses the grip after success


def _one_successful_attempt(demo: str, seed: int, out, attempts: int = 1):
  """Record the first `attempts` attempts of `seed`, one world at a time; one must succeed: (the first
  successful attempt, its clip)."""
  cfg = make_demo_cfg(demo)
  cfg.num_worlds = 1
  report = collect(cfg, num=attempts, seed=seed, out=out, progress=False)
  attempt = next((a for a in report.attempts if a.success), report.attempts[0])
  assert attempt.success and not attempt.fell and attempt.file, report.attempts
  return attempt, load_clip(out / attempt.file, fps=60)


def test_fixed_seed_walkgrab_demonstration_succeeds(tmp_path):
  attempt, clip = _one_successful_attempt("WalkGrab", SEED, tmp_path, ATTEMPTS)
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
  text = (tmp_path / "report.json").read_text()
  report = json.loads(text)
  summary = report["summary"]
  assert summary["attempts"] == ATTEMPTS and 1 <= summary["clips"] == sum(1 for f in tmp_path.glob("*.npz"))
  # One attempt a line, each line the whole attempt.
  lines = [line.strip().rstrip(",") for line in text.splitlines() if line.strip().startswith('{"attempt"')]
  assert [json.loads(line) for line in lines] == report["attempts"] and len(lines) == ATTEMPTS


def test_the_dex3_side_grasp_puts_the_bottle_where_its_power_grasp_holds_it_with_the_wuji_wrist_pose():
  # DEX3_POWER_GRASP closes on a bottle whose axis runs along the palm's z through (0.14, 0.07) of the
  # palm frame (tests/test_dex3_variant.py lifts it from there); the operator's grasp gap is 1.5 cm.
  for yaw in (0.0, 0.8, -2.0):
    turn = yaw_quat(yaw)
    palm = rotate(turn, DEX3_SIDE_GRASP.palm_offset(0.015))
    palm_quat = quat_mul(turn, np.array(DEX3_SIDE_GRASP.palm_quat))
    bottle_in_palm = rotate(np.array([palm_quat[0], *-palm_quat[1:]]), -palm)
    np.testing.assert_allclose(bottle_in_palm, [0.14, 0.0695, 0.0], atol=1e-3)
    # Mounted on the G1's wrist, the wrist holds the same orientation as in the WUJI hand's side grasp.
    wrists = [quat_mul(quat_mul(turn, np.array(g.palm_quat)), np.array([m[0], *-np.array(m[1:])]))
              for g, m in ((DEX3_SIDE_GRASP, (1.0, 0.0, 0.0, 0.0)), (WUJI_SIDE_GRASP, WUJI_MOUNT_QUAT))]
    assert abs(float(np.dot(*wrists))) == pytest.approx(1.0, abs=1e-9)


def test_fixed_seed_walkgrab_dex3_demonstration_grips_the_bottle_with_the_dex3(tmp_path):
  attempt, clip = _one_successful_attempt("WalkGrabDex3", DEX3_SEED, tmp_path)
  assert set(DEX3.joint_names) <= set(clip.robot.joint_names) and "right_finger1_joint1" not in clip.robot.joint_names
  bottle = clip.objects["bottle"].root.pos
  assert clip.robot.root.pos[-1, 0] > 2.0 and bottle[-1, 2] - bottle[0, 2] > 0.02
  assert attempt.meta["mean_speed_while_grasping"] > 0.2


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


@pytest.mark.parametrize("count", [0, 1, 3])
def test_a_report_reads_back_as_written_one_attempt_a_line(count):
  from coordex.motion.recorder import report_json

  summary = {"task": "WalkGrab", "attempts": count, "success_rate": 2 / 3}
  attempts = [{"attempt": i, "reason": "cube dropped\nin lift", "meta": {"x": [0.1, i], "name": "ü"}}
              for i in range(count)]
  text = report_json(summary, attempts)
  assert json.loads(text) == {"summary": summary, "attempts": attempts}
  assert sum(line.lstrip().startswith('{"attempt"') for line in text.splitlines()) == count
