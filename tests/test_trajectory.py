"""Trajectory export for hardware replay: the npz and csv files round-trip, the joints are the G1's
29 in the SDK's motor order with their PD gains, and native MuJoCo replaying the exported targets
open loop from the recorded state tracks the recorded joints."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from coordex.cli import play as play_cli
from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.train.overrides import apply_overrides
from coordex.train.trajectory import load_trajectory, native_model, replay_open_loop
from coordex_tasks.robots import G1_JOINT_NAMES

POLICY = Path(__file__).resolve().parents[1] / "assets" / "policies" / "g1_velocity"


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
  out = tmp_path_factory.mktemp("traj") / "walk.npz"
  play_cli.main([f"checkpoint={POLICY}", "steps=90", f"export={out}", "device=cpu"])
  return out


def test_the_export_names_the_sdk_joints_with_their_gains_and_round_trips_through_csv(exported, tmp_path):
  from coordex.train.trajectory import save_trajectory

  traj = load_trajectory(exported)
  assert traj.joint_names == list(G1_JOINT_NAMES)  # left leg, right leg, waist, left arm, right arm
  assert traj.target.shape == traj.measured.shape == (90, 29) and traj.control_dt == pytest.approx(1 / 60)
  np.testing.assert_allclose(np.diff(traj.time), 1 / 60, rtol=1e-6)
  assert np.all(traj.kp > 0) and np.all(traj.kd > 0) and traj.substeps == 4
  csv_path = save_trajectory(traj, tmp_path / "walk.csv")
  back = load_trajectory(csv_path)
  assert back.joint_names == traj.joint_names
  for name in ("time", "target", "measured", "kp", "kd", "default_joint_pos"):
    np.testing.assert_array_equal(getattr(back, name), getattr(traj, name), err_msg=name)
  with pytest.raises(ValueError, match="no initial state"):
    replay_open_loop(back, None)


def test_native_mujoco_replaying_the_targets_open_loop_tracks_the_recorded_joints(exported):
  traj = load_trajectory(exported)
  info = json.loads((POLICY / "task.json").read_text())
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg(info["task"]), [*info["overrides"], "scene.num_envs=1",
                                                                         "device=cpu"]))
  replayed = replay_open_loop(traj, native_model(env, 0))
  # 1.5 s of walking: the open-loop replay stays within 1e-3 rad of every recorded joint.
  assert np.abs(replayed - traj.measured).max() < 1e-3
  assert np.abs(np.diff(traj.measured, axis=0)).max() > 1e-3  # it walked: the joints moved


def test_a_bad_export_path_is_refused_before_the_env_is_built(tmp_path):
  with pytest.raises(SystemExit, match=r"export=.*\.npz or \.csv"):
    play_cli.main([f"checkpoint={POLICY}", f"export={tmp_path / 'walk.txt'}"])
  with pytest.raises(SystemExit, match="missing does not exist"):
    play_cli.main([f"checkpoint={POLICY}", f"export={tmp_path / 'missing' / 'walk.npz'}"])


def test_the_shipped_walkgrab_export_replays_open_loop_for_two_seconds():
  """assets/trajectories/walkgrab_g1_wuji.npz: the G1's 29 joints then the WUJI hand's 20; native MuJoCo replaying
  its targets from its recorded state (robot and bottle) tracks the recorded joints over the first 2 s."""
  from coordex_tasks.robots import WUJI

  path = Path(__file__).resolve().parents[1] / "assets" / "trajectories" / "walkgrab_g1_wuji.npz"
  traj = load_trajectory(path)
  assert traj.joint_names == [*G1_JOINT_NAMES, *WUJI.joint_names] and traj.target.shape == (300, 49)
  info = json.loads((POLICY.parent / "walkgrab" / "task.json").read_text())
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg(info["task"]), [*info["overrides"], "scene.num_envs=1",
                                                                         "device=cpu"]))
  two_s = dataclasses.replace(traj, **{name: getattr(traj, name)[:120] for name in ("time", "target", "measured")})
  error = np.abs(replay_open_loop(two_s, native_model(env, 0)) - two_s.measured)
  # Measured: body 1.7e-3 rad, hand 1.35e-2 rad (the fingers on the bottle); the robot falls open loop after ~3 s.
  assert error[:, :29].max() < 5e-3 and error[:, 29:].max() < 3e-2, (error[:, :29].max(), error[:, 29:].max())
  assert np.abs(np.diff(traj.measured[:120], axis=0)).max() > 1e-3  # the joints moved over those 2 s
