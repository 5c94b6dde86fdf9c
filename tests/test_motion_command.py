"""The motion-tracking command on the shipped WalkGrab clips: reference-state init, frame stepping,
relative targets and adaptive start sampling."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv
from coordex.managers import EventTermCfg, TerminationTermCfg, term
from coordex.utils.math import quat_angle, quat_mul
from coordex_tasks.demos.walkgrab import WalkGrabDemoCfg
from coordex_tasks.robots import G1_JOINT_NAMES
from coordex_tasks.velocity.g1_wuji_env_cfg import G1WujiVelocityCommands, G1WujiVelocityEvents
from coordex_tasks.velocity.velocity_env_cfg import G1VelocityTerminations

CLIPS = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab"
TRACKED = (
  "pelvis", "left_hip_roll_link", "left_knee_link", "left_ankle_roll_link", "right_hip_roll_link", "right_knee_link",
  "right_ankle_roll_link", "torso_link", "left_shoulder_roll_link", "left_elbow_link", "left_wrist_yaw_link",
  "right_shoulder_roll_link", "right_elbow_link", "right_wrist_yaw_link",
)
FILES = tuple(str(p) for p in sorted(CLIPS.glob("*.npz"))[:2])


@dataclass
class Commands(G1WujiVelocityCommands):
  motion: mdp.MotionCommandCfg = term(
    mdp.MotionCommandCfg, motions=FILES, body_names=TRACKED, anchor_body="torso_link", command_joints=G1_JOINT_NAMES,
    objects=("bottle",),
  )


@dataclass
class Events(G1WujiVelocityEvents):
  rsi: EventTermCfg = term(EventTermCfg, func=mdp.reset_to_motion, mode="reset")


@dataclass
class Terminations(G1VelocityTerminations):
  motion_end: TerminationTermCfg = term(TerminationTermCfg, func=mdp.motion_ended, time_out=True)


@pytest.fixture(scope="module")
def env() -> ManagerBasedRlEnv:
  cfg = WalkGrabDemoCfg().env_cfg(2)
  cfg.device = "cpu"
  cfg.commands = Commands()
  cfg.events = Events(**{name: None for name in ("link_mass", "torso_com", "pd_gains", "encoder_offset",
                                                  "foot_friction", "push_robot", "reset_base", "reset_joints")})
  cfg.terminations = Terminations()
  cfg.sim.reset_forward = "full"  # the tracking terms read body poses right after a reset
  return ManagerBasedRlEnv(cfg)


def test_reset_writes_the_reference_state_of_the_sampled_frame(env):
  cmd = env.command_manager.terms["motion"]
  env.reset(seed=3)
  # The command shows the frame after the written one: the frame the robot is to reach next.
  cmd.frame -= 1
  lib, rows = cmd.library, cmd.rows
  robot = env.scene["robot"]
  a = robot.root_qpos_adr
  torch.testing.assert_close(env.sim.qpos[:, robot.joint_qpos_adr], lib.joint_pos[rows])
  torch.testing.assert_close(env.sim.qpos[:, a : a + 3], lib.root_pos[rows])
  torch.testing.assert_close(env.sim.qpos[:, a + 3 : a + 7], lib.root_quat[rows])
  bottle = env.scene["bottle"]
  torch.testing.assert_close(env.sim.qpos[:, bottle.root_qpos_adr : bottle.root_qpos_adr + 3],
                             lib.objects["bottle"]["root_pos"][rows])
  # The env's kinematics of the written state are the library's forward kinematics of that frame.
  torch.testing.assert_close(cmd.robot_body_pos_w, lib.body_pos_w[rows], atol=1e-5, rtol=0)
  rel_pos, rel_quat = cmd.relative_targets()
  torch.testing.assert_close(rel_pos, cmd.robot_body_pos_w, atol=1e-5, rtol=0)
  assert quat_angle(rel_quat, cmd.robot_body_quat_w).max() < 1e-3
  cmd.frame += 1


def test_the_reference_advances_one_frame_per_step_and_the_clip_end_ends_the_episode(env):
  cmd = env.command_manager.terms["motion"]
  env.reset(seed=4)
  frame = cmd.frame.clone()
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  env.step(zero)
  assert torch.equal(cmd.frame, frame + 1)
  lib, rows = cmd.library, cmd.rows
  cols = cmd._cmd_cols
  torch.testing.assert_close(env.command_manager.get("motion"), torch.cat([lib.joint_pos[rows][:, cols],
                                                                            lib.joint_vel[rows][:, cols]], 1))
  assert env.command_manager.get("motion").shape == (env.num_envs, 2 * len(G1_JOINT_NAMES))
  cmd.frame[:] = lib.clip_length[cmd.clip] - 1  # the policy saw the last frame: this step ends it
  _, _, terminated, time_outs, _ = env.step(zero)
  assert time_outs.all() and not terminated.any()


def test_adaptive_sampling_draws_starts_where_episodes_failed(env):
  cmd = env.command_manager.terms["motion"]
  lib = cmd.library
  # A failure at frame 150 of clip 1 lands in the bin of that clip that holds frame 150.
  cmd.clip[:] = 1
  cmd.frame[:] = 150
  env.termination_manager.terminated[:] = torch.tensor([True, False])
  cmd._record_failures(torch.ones(2, dtype=torch.bool))
  bins, length = int(cmd.bins_per_clip[1]), int(lib.clip_length[1])
  local = 150 * bins // length
  hit = int(cmd.bin_offset[1]) + local
  assert cmd._step_failures[hit] == 1.0 and cmd._step_failures.sum() == 1.0
  cmd._step_failures.zero_()
  # With every failure in that bin, 90% of the weight goes there, the rest is spread evenly.
  cmd.bin_failures.zero_()
  cmd.bin_failures[hit] = 1.0
  weights = cmd.sampling_weights()
  total = cmd.bin_failures.numel()
  assert weights[hit] == pytest.approx((1.0 + 0.1 / total) / 1.1)
  starts = []
  for _ in range(200):
    cmd.sample(torch.arange(2))
    starts.append(torch.stack([cmd.clip, cmd.frame], 1))
  starts = torch.cat(starts)
  low, high = local / bins * (length - 1), (local + 1) / bins * (length - 1)
  in_bin = (starts[:, 0] == 1) & (starts[:, 1] >= int(low)) & (starts[:, 1] <= high)
  assert 0.85 < in_bin.float().mean() <= 1.0
  assert (starts[:, 1] < lib.clip_length[starts[:, 0]]).all()
  cmd.bin_failures.zero_()


def test_from_clip_start_starts_every_draw_at_its_clips_first_frame(env):
  cmd = env.command_manager.terms["motion"]
  cmd.sample(torch.arange(2))
  frames = []
  cmd.cfg.from_clip_start = True
  try:
    for _ in range(20):
      cmd.sample(torch.arange(2))
      frames.append(cmd.frame.clone())
  finally:
    cmd.cfg.from_clip_start = False
  assert torch.cat(frames).eq(0).all()
  cmd.sample(torch.arange(2))
  assert cmd.frame.gt(0).any()  # drawn inside the clips again


def test_relative_targets_move_the_reference_onto_a_shifted_and_turned_robot(env):
  """The robot displaced from its reference by a turn about the vertical, an xy shift and a rise: the
  targets take the anchor's xy and heading from the robot and its height from the reference, so they
  coincide with the robot's bodies, lowered by the rise."""
  cmd = env.command_manager.terms["motion"]
  env.reset(seed=5)
  robot = env.scene["robot"]
  a = robot.root_qpos_adr
  turn, shift = 0.7, torch.tensor([0.3, -0.2, 0.05])
  half = torch.tensor([math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)])
  cmd.frame -= 1  # the frame the robot was written at
  qpos = env.sim.qpos.clone()
  qpos[:, a : a + 3] += shift
  qpos[:, a + 3 : a + 7] = quat_mul(half.expand(qpos.shape[0], 4), qpos[:, a + 3 : a + 7])
  env.sim.qpos.copy_(qpos)  # a turn about the root: every body turns about the pelvis
  env.sim.forward()
  rel_pos, rel_quat = cmd.relative_targets()
  root = qpos[:, None, a : a + 3] - shift
  ref = cmd.library.body_pos_w[cmd.rows]
  c, s = math.cos(turn), math.sin(turn)
  rotated = torch.stack([c * (ref[..., 0] - root[..., 0]) - s * (ref[..., 1] - root[..., 1]),
                         s * (ref[..., 0] - root[..., 0]) + c * (ref[..., 1] - root[..., 1]),
                         ref[..., 2] - root[..., 2]], dim=-1) + root
  expected = rotated + torch.tensor([shift[0], shift[1], 0.0])  # the rise is not taken over
  torch.testing.assert_close(rel_pos, expected, atol=1e-4, rtol=0)
  torch.testing.assert_close(rel_pos, cmd.robot_body_pos_w - torch.tensor([0.0, 0.0, 0.05]), atol=1e-4, rtol=0)
  assert quat_angle(rel_quat, cmd.robot_body_quat_w).max() < 1e-3
  cmd.frame += 1
