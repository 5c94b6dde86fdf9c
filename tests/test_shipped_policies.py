"""The policies shipped in assets/policies still do their job in today's framework on the cpu, and
the ONNX file beside each walking policy computes what its checkpoint computes on the observations of
that rollout. The tracking teachers ship no ONNX (they read the reference motion, and no robot runs
them): theirs is exported here from the shipped checkpoint and checked the same way.

A change to an observation term, an action scale, a joint order or the physics settings that the
checkpoint was trained with shows up here as a robot that falls or stops following its command; a
checkpoint replaced without exporting its ONNX again shows up as actions that differ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.cli.args import build_task_cfg, load_run
from coordex.envs import ManagerBasedRlEnv
from coordex.mdp import state
from coordex.train.export import export_policy_onnx, read_metadata, run_onnx
from coordex.train.play import load_policy, load_runner
from coordex_tasks.robots.hands import DEX3, WUJI

POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"


def _assert_onnx_acts_like_the_checkpoint(folder: str, policy, obs, path: Path | None = None) -> None:
  """The ONNX file at `path` (by default the shipped policy.onnx of `folder`), for the task in the folder's
  task.json, on the groups its metadata names."""
  path = path or POLICIES / folder / "policy.onnx"
  meta = read_metadata(path)
  assert meta["task"] == load_run("checkpoint", str(POLICIES / folder))[1]["task"]
  flat = torch.cat([obs[g["group"]] for g in meta["observation"]], dim=-1).numpy()
  with torch.inference_mode():
    expected = policy(obs).numpy()
  np.testing.assert_allclose(run_onnx(path, flat), expected, atol=1e-5, rtol=1e-5)


def test_shipped_g1_velocity_policy_walks_at_the_commanded_speed():
  checkpoint, info = load_run("checkpoint", str(POLICIES / "g1_velocity"))
  speed = 0.6
  cfg = build_task_cfg(info["task"], info["overrides"] + [
    "device=cpu", "scene.num_envs=4", "events.push_robot=None",
    f"commands.base_velocity.lin_vel_x=[{speed},{speed}]", "commands.base_velocity.lin_vel_y=[0.0,0.0]",
    "commands.base_velocity.ang_vel_z=[0.0,0.0]", "commands.base_velocity.rel_standing_envs=0.0",
  ])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  forward = []
  with torch.inference_mode():
    for step in range(150):  # 2.5 s at 60 Hz
      obs, _, dones, _ = vec_env.step(policy(obs))
      assert not dones.any(), f"a world fell or reset at step {step}"
      if step >= 60:  # after the first second, from standing to walking
        forward.append(state.root_lin_vel_b(env, "robot")[:, 0].clone())
  mean_forward = torch.stack(forward).mean(dim=0)
  assert torch.all((mean_forward - speed).abs() < 0.2), f"forward speed {mean_forward.tolist()} against {speed} m/s"
  _assert_onnx_acts_like_the_checkpoint("g1_velocity", policy, obs)


def test_shipped_leg_controller_walks_and_turns_with_the_hand_moving(tmp_path):
  """The G1 + WUJI leg controller tracks 0.4 m/s and 0.5 rad/s while its arms and fingers wander; its
  exported ONNX acts alike."""
  checkpoint, info = load_run("checkpoint", str(POLICIES / "g1_wuji_velocity"))
  cfg = build_task_cfg(info["task"], info["overrides"] + [
    "device=cpu", "scene.num_envs=4", "events.push_robot=None",
    "commands.base_velocity.lin_vel_x=[0.4,0.4]", "commands.base_velocity.lin_vel_y=[0.0,0.0]",
    "commands.base_velocity.ang_vel_z=[0.5,0.5]", "commands.base_velocity.rel_standing_envs=0.0",
  ])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy, module = _teacher(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  forward, yaw_rate = [], []
  with torch.inference_mode():
    for step in range(240):  # 4 s at 60 Hz
      obs, _, dones, _ = vec_env.step(policy(obs))
      assert not dones.any(), f"a world fell or reset at step {step}"
      if step >= 60:
        forward.append(state.root_lin_vel_b(env, "robot")[:, 0].clone())
        yaw_rate.append(state.root_ang_vel_b(env, "robot")[:, 2].clone())
  mean_forward = torch.stack(forward).mean(dim=0)
  mean_yaw = torch.stack(yaw_rate).mean(dim=0)
  assert torch.all((mean_forward - 0.4).abs() < 0.15), f"forward speed {mean_forward.tolist()} against 0.4 m/s"
  assert torch.all((mean_yaw - 0.5).abs() < 0.15), f"yaw rate {mean_yaw.tolist()} against 0.5 rad/s"
  onnx = export_policy_onnx(env, cfg.task_name, module, tmp_path / "policy.onnx")
  _assert_onnx_acts_like_the_checkpoint("g1_wuji_velocity", policy, obs, onnx)


def _rollout_metrics(env, vec_env, policy, steps: int) -> tuple[dict[str, float], dict]:
  """Run the policy; the motion command's running errors, how many worlds failed (not clip ends),
  and the last observations."""
  obs = vec_env.get_observations()
  failures = 0
  with torch.inference_mode():
    for _ in range(steps):
      obs, _, _, extras = vec_env.step(policy(obs))
      failures += int(env.termination_manager.terminated.sum())
  cmd = env.command_manager.terms["motion"]
  return {"failures": failures, **{k: float(v.mean()) for k, v in cmd.metrics.items()}}, obs


def _teacher(env, cfg, checkpoint, info):
  """The teacher's env wrapper, inference policy and policy module (what its ONNX is exported from)."""
  vec_env, runner = load_runner(env, cfg, checkpoint, info)
  return vec_env, runner.get_inference_policy(device=str(env.device)), runner.alg.get_policy()


def test_shipped_body_teacher_tracks_the_walkgrab_clips(tmp_path):
  """The body-tracking teacher (a compact int8 checkpoint) follows the shipped WalkGrab demonstrations."""
  checkpoint, info = load_run("checkpoint", str(POLICIES / "body_tracking_walkgrab"))
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=4", "events.push_robot=None"])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy, module = _teacher(env, cfg, checkpoint, info)
  m, obs = _rollout_metrics(env, vec_env, policy, 120)
  # On the cpu it read: body positions 2.2 cm from their targets, anchor 7 cm, no failures.
  assert m["failures"] == 0, m
  assert m["error_body_pos"] < 0.05 and m["error_anchor_pos"] < 0.15, m
  onnx = export_policy_onnx(env, cfg.task_name, module, tmp_path / "policy.onnx")
  _assert_onnx_acts_like_the_checkpoint("body_tracking_walkgrab", policy, obs, onnx)


@pytest.mark.parametrize("folder, hand, demos, min_force", [("hand_grasp_tracking_wuji", WUJI, "walkgrab", 0.5),
                                                            ("hand_grasp_tracking_dex3", DEX3, "walkgrab_dex3", None)],
                         ids=["wuji", "dex3"])
def test_shipped_hand_teacher_tracks_fingertips_within_millimetres(tmp_path, folder, hand, demos, min_force):
  """The grasp teachers on a library of the demonstrations' hand with its bottle, as they were trained."""
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  demo = sorted((POLICIES.parent / "demos" / demos).glob("*.npz"))[0]
  library = tmp_path / "library"
  build_hand_library(demo, library, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0), hand=hand,
                     objects=True)
  checkpoint, info = load_run("checkpoint", str(POLICIES / folder))
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=4",
                                                          f"commands.motion.motions={library}"])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy, module = _teacher(env, cfg, checkpoint, info)
  failures, tips = 0, []
  obs = vec_env.get_observations()
  metrics = env.metrics_manager
  with torch.inference_mode():
    for _ in range(90):
      obs, _, _, _ = vec_env.step(policy(obs))
      failures += int(env.termination_manager.terminated.sum())
      running = metrics.steps > 0
      tips.append((metrics.sums["fingertips_mm"][running] / metrics.steps[running]).mean())
  force = float((metrics.sums["tip_force_n"][running] / metrics.steps[running]).mean())
  # Zero actions (fingers held at the default pose) end 4 (WUJI) and 2 (Dex3-1) episodes of these 90 steps.
  # Their fingertip means stay low (1.7 and 2.4 mm): the keypoint-error termination ends a world before its
  # error grows. The teachers read 5.2 and 8.2 mm with no failure. The WUJI teacher presses on the bottle
  # with 1.17 N per fingertip on average (zero actions: 0); the Dex3-1 clip's first 1.5 s end before its grasp.
  assert failures == 0
  if min_force is not None:
    assert force > min_force, force
  # The last steps' running means over each world's episode so far: a few millimetres when trained.
  assert float(torch.stack(tips[-30:]).mean()) < 15.0, tips[-1]
  onnx = export_policy_onnx(env, cfg.task_name, module, tmp_path / "policy.onnx")
  _assert_onnx_acts_like_the_checkpoint(folder, policy, obs, onnx)
