"""Hand-object terms on a recorded WalkGrab grasp: the grasp predicate agrees with the scripted
operator's, holds after the recorded success and not at the start; the object's pose in the base
frame; fingertip forces, in the world and in the palm frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv
from coordex.mdp import manipulation
from coordex.motion.clip import load_clip
from coordex.motion.demo_cfg import make_demo_cfg
from coordex.utils.math import quat_mul
from coordex_tasks.demos.common import WorldReader, finger_pose
from coordex_tasks.robots import (WUJI_FINGER_NAMES, WUJI_FINGERTIP_SITES, WUJI_JOINT_NAMES, WUJI_PALM_BODY,
                                  WUJI_POWER_GRASP)

CLIP = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab" / "walkgrab_s0_000.npz"
SENSORS = tuple(f"{f}_tip_contact" for f in WUJI_FINGER_NAMES)


@pytest.fixture(scope="module")
def env() -> ManagerBasedRlEnv:
  cfg = make_demo_cfg("WalkGrab").env_cfg(2)
  cfg.device = "cpu"
  return ManagerBasedRlEnv(cfg)


def _write(env, clip, frames: list[int]) -> None:
  """World i holds the recorded robot and bottle at frames[i], fingers commanded to close."""
  robot, bottle = env.scene["robot"], env.scene["bottle"]
  for w, k in enumerate(frames):
    a = robot.root_qpos_adr
    env.sim.qpos[w, a : a + 3] = torch.as_tensor(clip.robot.root.pos[k])
    env.sim.qpos[w, a + 3 : a + 7] = torch.as_tensor(clip.robot.root.quat[k])
    env.sim.qpos[w, robot.joint_qpos_adr] = torch.as_tensor(clip.robot.joint_pos[k])
    b = bottle.root_qpos_adr
    env.sim.qpos[w, b : b + 3] = torch.as_tensor(clip.objects["bottle"].root.pos[k])
    env.sim.qpos[w, b + 3 : b + 7] = torch.as_tensor(clip.objects["bottle"].root.quat[k])
  env.sim.qvel.zero_()
  cols = [robot.joint_names.index(j) for j in WUJI_JOINT_NAMES]
  closed = finger_pose(WUJI_POWER_GRASP, np.zeros(len(WUJI_JOINT_NAMES)))
  act_of_joint = {int(j): i for i, j in enumerate(robot.actuator_joint_index.tolist())}
  ctrl = robot.actuator_ids[[act_of_joint[c] for c in cols]]
  env.sim.ctrl[:, ctrl] = torch.as_tensor(closed, dtype=torch.float32)
  env.sim.forward()


def test_grasp_predicate_matches_the_operator_after_success_and_not_at_the_start(env):
  clip = load_clip(CLIP)
  success = clip.meta["success_frame"]
  _write(env, clip, [0, success])
  grasped = manipulation.object_grasped(env, "bottle", WUJI_FINGERTIP_SITES, SENSORS)
  assert grasped.tolist() == [False, True]
  reader = WorldReader(env)
  forces = reader.tip_forces()
  tips, bottle = reader.tips(), env.sim.qpos[:, env.scene["bottle"].root_qpos_adr : env.scene["bottle"].root_qpos_adr + 3].numpy()
  operator = [bool(np.linalg.norm(tips[w] - bottle[w], axis=1).mean() < 0.10 and forces[w, 0] > 1.0
                   and (forces[w] > 1.0).sum() >= 2) for w in range(2)]
  assert grasped.tolist() == operator
  np.testing.assert_allclose(manipulation.fingertip_force_magnitudes(env, SENSORS).numpy(), forces, rtol=1e-5, atol=1e-5)
  assert manipulation.fingertip_forces(env, SENSORS).shape == (2, 15)


def test_object_pose_in_the_base_frame(env):
  clip = load_clip(CLIP)
  _write(env, clip, [0, 0])
  pose = manipulation.object_pose_b(env, "bottle")
  assert pose.shape == (2, 9)
  # Shifting the robot and the bottle together leaves the bottle's pose in the base frame unchanged.
  before = pose.clone()
  for name in ("robot", "bottle"):
    a = env.scene[name].root_qpos_adr
    env.sim.qpos[:, a : a + 3] += torch.tensor([0.3, -0.2, 0.0])
  torch.testing.assert_close(manipulation.object_pose_b(env, "bottle"), before, atol=1e-5, rtol=0)
  # In front of the robot at the start (the bottle stands about 2.8 m ahead, 0.37 m to the right).
  assert 2.0 < float(before[0, 0]) < 3.5 and float(before[0, 1]) < 0.0


def test_fingertip_forces_in_the_palm_frame_turn_with_the_robot(env):
  """The same grasp in two worlds, the second turned 90 degrees about the vertical: the world-frame
  forces turn with it, the palm-frame forces stay, and each is the world force seen from the palm."""
  clip = load_clip(CLIP)
  k = clip.meta["success_frame"]
  _write(env, clip, [k, k])
  turn = torch.tensor([0.5**0.5, 0.0, 0.0, 0.5**0.5])  # wxyz, +90 degrees about z
  rot_z = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
  for name in ("robot", "bottle"):
    a = env.scene[name].root_qpos_adr
    env.sim.qpos[1, a : a + 3] = rot_z @ env.sim.qpos[1, a : a + 3]
    env.sim.qpos[1, a + 3 : a + 7] = quat_mul(turn[None], env.sim.qpos[1, a + 3 : a + 7][None])[0]
  env.sim.forward()
  world = manipulation.fingertip_forces(env, SENSORS).reshape(2, 5, 3)
  palm = manipulation.fingertip_forces(env, SENSORS, frame_body=WUJI_PALM_BODY).reshape(2, 5, 3)
  assert float(world[0].norm(dim=-1).max()) > 1.0  # the grasp presses
  torch.testing.assert_close(world[1], world[0] @ rot_z.T, atol=0.05, rtol=0.01)
  torch.testing.assert_close(palm[1], palm[0], atol=0.05, rtol=0.01)
  rot = env.sim.xmat[:, env.scene["robot"].body_index(WUJI_PALM_BODY)][:, 0]
  torch.testing.assert_close(palm, torch.einsum("nji,nsj->nsi", rot, world))
  assert not torch.allclose(palm[0], world[0], atol=0.5)
