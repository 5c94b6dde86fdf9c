"""Bad input through the real entry points: one `error:` line naming what was wrong, exit code 1,
no traceback, and nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from coordex.cli import bench as bench_cli
from coordex.cli import eval as eval_cli
from coordex.cli import train as train_cli

POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"


def _fails(main, argv: list[str], *fragments: str) -> None:
  with pytest.raises(SystemExit) as info:
    main(argv)
  message = str(info.value.code)
  assert message.startswith("error: ") and "\n" not in message, message
  for fragment in fragments:
    assert fragment in message, message


def test_missing_motion_files_stop_before_the_env_is_built(tmp_path):
  _fails(train_cli.main, ["task=BodyTracking", f"commands.motion.motions={tmp_path / 'nowhere'}", f"log_root={tmp_path}",
                          "device=cpu"], "commands.motion.motions", "nowhere", "no such reference-motion file")
  assert not any(tmp_path.iterdir())


def test_reference_clips_of_another_robot_are_refused_by_the_tracking_teachers(tmp_path):
  demos = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab"
  # The whole robot's demonstrations given to the floating hand's teacher, and to the Dex3-1 hand's.
  _fails(train_cli.main, ["task=HandTracking", f"commands.motion.motions={demos}", f"log_root={tmp_path}", "device=cpu"],
         "walkgrab_s0_000.npz", "has 49 joints, the robot has 20")
  _fails(train_cli.main, ["task=HandTrackingDex3", f"commands.motion.motions={demos}", f"log_root={tmp_path}",
                          "device=cpu"], "has 49 joints, the robot has 7")
  assert not any(tmp_path.iterdir())


def test_a_missing_teacher_stops_a_distillation_run_before_the_env_is_built(tmp_path):
  _fails(train_cli.main, ["task=BodyPrior", f"agent.teacher={tmp_path / 'gone'}", f"log_root={tmp_path}", "device=cpu"],
         "agent.teacher=", "no such run folder or checkpoint")
  _fails(train_cli.main, ["task=BodyPrior", "agent.teacher=", f"log_root={tmp_path}", "device=cpu"], "agent.teacher is empty")
  assert not any(tmp_path.iterdir())


def test_a_corrupted_checkpoint_is_refused_with_its_path(tmp_path):
  run = tmp_path / "run"
  shutil.copytree(POLICIES / "g1_velocity", run)
  (run / "model_993.pt").write_bytes(b"not a checkpoint")
  _fails(eval_cli.main, [f"checkpoint={run}", "episodes=1", "scene.num_envs=2", "device=cpu"],
         "model_993.pt", "not a readable checkpoint")


def test_a_checkpoint_copied_into_the_wrong_run_is_refused_by_its_own_sizes(tmp_path):
  # The G1 leg controller's weights under a run file that says G1Velocity: task.json agrees, the tensors do not.
  run = tmp_path / "run"
  shutil.copytree(POLICIES / "g1_velocity", run)
  (run / "model_993.pt").unlink()
  torch.save(torch.load(POLICIES / "hand_tracking_wuji" / "model_315.pt", weights_only=False), run / "model_993.pt")
  _fails(eval_cli.main, [f"checkpoint={run}", "episodes=1", "scene.num_envs=2", "device=cpu"],
         "model_993.pt", "does not fit the models of this env")


@pytest.mark.parametrize("arg", ["num_envs=0", "num_envs=four", "steps=-3"])
def test_bench_counts_must_be_whole_and_positive(arg):
  _fails(bench_cli.main, ["task=Cartpole", arg, "device=cpu"], arg.split("=")[0])


def test_eval_episode_count_must_be_positive():
  _fails(eval_cli.main, [f"checkpoint={POLICIES / 'g1_velocity'}", "episodes=0", "device=cpu"], "episodes='0'",
         "at least 1")


def test_show_config_lists_every_key_with_its_value_in_override_form(capsys):
  train_cli.main(["task=Cartpole", "--show-config", "agent.max_iterations=7", "device=cpu"])
  lines = capsys.readouterr().out.splitlines()
  assert "agent.max_iterations=7" in lines and "sim.integrator=implicitfast" in lines
  assert all("=" in line for line in lines) and len(lines) > 50
  assert not any(line.startswith("scene=") for line in lines)  # leaves only, not whole sections
