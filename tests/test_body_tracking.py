"""BodyTracking on the cpu: exact reference-state init scores full tracking, the terms respond to the
error they measure, the fingers hold the reference, and the task trains end to end."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.mdp import state, tracking
from coordex.train.runner import train
from reset_forward_check import assert_kinematics_reset_observes_as_full_forward

CLIPS = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab"
FILES = tuple(str(p) for p in sorted(CLIPS.glob("*.npz"))[:2])


def _cfg(num_envs: int = 2):
  cfg = make_task_cfg("BodyTracking")
  cfg.device = "cpu"
  cfg.scene.num_envs = num_envs
  cfg.commands.motion.motions = FILES
  return cfg


@pytest.fixture(scope="module")
def env() -> ManagerBasedRlEnv:
  cfg = _cfg()
  for name in ("friction", "encoder_offset", "torso_com", "push_robot"):
    setattr(cfg.events, name, None)
  cfg.events.reference_state.params = {"command": "motion"}  # exact: no perturbation
  return ManagerBasedRlEnv(cfg)


def _show_written_frame(env) -> None:
  # After a reset the command shows the frame after the written one (the next step's target).
  env.command_manager.terms["motion"].frame -= 1


def test_exact_reference_state_scores_full_tracking(env):
  env.reset(seed=1)
  _show_written_frame(env)
  cmd = env.command_manager.terms["motion"]
  lin, ang = state.body_velocity_w(env, cmd.body_ids)
  torch.testing.assert_close(lin, cmd.ref_body_lin_vel_w, atol=1e-4, rtol=0)
  torch.testing.assert_close(ang, cmd.ref_body_ang_vel_w, atol=1e-4, rtol=0)
  for term in ("anchor_pos", "anchor_ori", "body_pos", "body_ori", "body_lin_vel", "body_ang_vel", "palm_keypoints"):
    cfg = getattr(env.cfg.rewards, term)
    value = cfg.func(env, **cfg.params)
    torch.testing.assert_close(value, torch.ones(env.num_envs), atol=1e-4, rtol=0, msg=term)
  assert not tracking.anchor_height_error(env, 0.25).any()
  assert not tracking.body_height_error(env, 0.25, ("left_ankle_roll_link",)).any()


def test_terms_respond_to_the_error_they_measure(env):
  env.reset(seed=2)
  _show_written_frame(env)
  robot = env.scene["robot"]
  a = robot.root_qpos_adr
  env.sim.qpos[:, a] += 0.3  # shift the robot 30 cm along x, not the reference
  env.sim.forward()
  env.state_cache.clear()
  # Global anchor position: exp(-0.3^2 / 0.3^2); the yaw-aligned relative targets move with the robot.
  torch.testing.assert_close(tracking.anchor_pos_error_exp(env, std=0.3), torch.full((2,), math.exp(-1.0)),
                             atol=1e-4, rtol=0)
  torch.testing.assert_close(tracking.body_pos_relative_error_exp(env, std=0.3), torch.ones(2), atol=1e-4, rtol=0)
  env.sim.qpos[:, a + 2] -= 0.4  # and 40 cm down: the anchor's height error ends the episode
  env.sim.forward()
  env.state_cache.clear()
  assert tracking.anchor_height_error(env, 0.25).all()


def test_fingers_hold_the_reference_finger_pose(env):
  env.reset(seed=3)
  fingers = env.action_manager.terms["fingers"]
  cmd = env.command_manager.terms["motion"]
  expected = cmd.ref_joint_pos[:, fingers._cols].clone()  # the frame the policy acts on
  env.step(torch.zeros(env.num_envs, env.action_manager.action_dim))
  torch.testing.assert_close(env.sim.ctrl[:, fingers.ctrl_index], expected)
  assert env.observation_manager.group_dims == {"actor": 514, "critic": 460}


def test_body_tracking_trains_end_to_end_on_the_cpu(tmp_path):
  cfg = _cfg(num_envs=4)
  cfg.agent.max_iterations = 2
  cfg.agent.num_steps_per_env = 8
  run = train(cfg, [], log_root=tmp_path, export_onnx=False)
  saved = torch.load(run / "model_1.pt", weights_only=False)
  assert saved["actor_state_dict"]["mlp.0.weight"].shape == (1024, 514)
  assert "Mean value loss" in (run / "train.log").read_text()


def test_the_kinematics_pass_after_a_reset_observes_what_a_full_forward_observes():
  # BodyTracking runs only kinematics after resets (sim.reset_forward): every observation it reads of
  # the written state must come out as after MuJoCo's full forward; the critic's
  # group carries no noise and holds every actor term.
  assert_kinematics_reset_observes_as_full_forward(ManagerBasedRlEnv(_cfg(num_envs=4)), torch.tensor([1, 3]))
