"""The Dex3-1 variant of the hand stages and of WalkGrab: the hand spec's grasp lifts the bottle, the hand
library retargets the WUJI demonstrations onto it, the Dex3-1 tasks lay out and wire their terms to
its three fingers, and WalkGrabDex3 starts from the G1 + Dex3-1 demonstrations."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.motion.clip import load_clip
from coordex.motion.kinematics import forward_kinematics
from coordex.scene import Scene, SceneCfg
from coordex.scene.names import resolve_values
from coordex.sim import Simulation
from coordex.train.overrides import apply_overrides
from coordex_tasks.objects import BOTTLE_HEIGHT, SIDE_TABLE_HEIGHT, bottle, side_table
from coordex_tasks.robots import DEX3, WUJI, g1_dex3_entity, grasp_sim_cfg, write_wrist_state
from coordex_tasks.robots.dex3 import floating_dex3_entity
from coordex_tasks.robots.hands import retarget_fingers
from coordex_tasks.tracking_hand.hand_library import build_hand_library, demonstration_hand_clips
from coordex_tasks.walkgrab.walkgrab_env_cfg import DEX3_HAND

CPU = torch.device("cpu")
DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]


def _lift(grasp: dict[str, float]) -> tuple[list[float], float]:
  """Close the floating Dex3-1 to `grasp` about the task's bottle on its table (the bottle's axis along the
  palm's z through (0.14, 0.07) of the palm frame, the palm 8 cm below the bottle top), then raise the
  wrist 10 cm: (fingertip forces after closing [N], bottle rise [m])."""
  palm = (-0.14, -0.07, SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT - 0.08)
  scene = Scene(SceneCfg(
    entities={"robot": floating_dex3_entity(pos=palm), "table": side_table(),
              "bottle": bottle(pos=(0.0, 0.0, SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2 + 0.001))},
    contact_sensors=DEX3.contact_sensors("bottle/body")), CPU)
  cfg = grasp_sim_cfg()
  sim = Simulation(scene.mj_model, cfg, num_worlds=1, device="cpu", substeps=10)
  sim.reset(torch.arange(1), scene.default_qpos[None], torch.zeros(1, scene.mj_model.nv))
  hand, held = scene["robot"], scene["bottle"]
  open_pose = hand.nominal_joint_pos
  closed = open_pose.clone()
  for index, value in resolve_values({**DEX3.open_joint_pos, **grasp}, hand.joint_names, "joint").items():
    closed[index] = value
  dt = cfg.timestep * 10
  wrist = torch.tensor([palm])

  def advance(seconds: float, speed: float = 0.0) -> None:
    nonlocal wrist
    for _ in range(round(seconds / dt)):
      velocity = torch.tensor([[0.0, 0.0, speed]])
      write_wrist_state(sim, hand, wrist, torch.tensor([[1.0, 0, 0, 0]]), velocity, torch.zeros(1, 3))
      sim.step()
      wrist = wrist + velocity * dt

  for k in range(1, 13):  # close over 0.4 s, then settle
    sim.ctrl[0, hand.actuator_ids] = (open_pose + (closed - open_pose) * k / 12)[hand.actuator_joint_index]
    advance(dt)
  advance(0.4)
  forces = [float(sim.sensordata[0, scene.sensor(n).adr + 1 : scene.sensor(n).adr + 4].norm()) for n in DEX3.tip_sensors]
  start = float(sim.qpos[0, held.root_qpos_adr + 2])
  advance(1.0, speed=0.1)
  advance(0.2)
  return forces, float(sim.qpos[0, held.root_qpos_adr + 2]) - start


def test_the_dex3_power_grasp_lifts_the_bottle_and_the_open_hand_does_not():
  forces, rise = _lift(DEX3.power_grasp)
  assert min(forces) > 1.0, forces  # thumb, index and middle all press
  assert rise > 0.09, rise
  forces, rise = _lift({})
  assert max(forces) < 1.0 and rise < 0.01, (forces, rise)


def test_retargeting_by_closure_maps_open_to_open_and_power_to_power():
  wuji = np.stack([WUJI.pose({}), WUJI.pose(WUJI.power_grasp), 0.5 * (WUJI.pose({}) + WUJI.pose(WUJI.power_grasp))])
  dex3 = retarget_fingers(wuji, WUJI, DEX3)
  np.testing.assert_allclose(dex3[0], DEX3.pose({}), atol=1e-9)
  np.testing.assert_allclose(dex3[1], DEX3.pose(DEX3.power_grasp), atol=1e-9)
  np.testing.assert_allclose(dex3[2], 0.5 * (dex3[0] + dex3[1]), atol=1e-9)
  with pytest.raises(ValueError, match=r"dex3: fingers closure spans \[0.000, 1.500\], give values in \[0, 1\]"):
    DEX3.at_closure(np.zeros(2), np.array([0.0, 1.5]))


def test_the_dex3_library_puts_the_floating_palm_where_the_g1_dex3_palm_was():
  robot = Scene(SceneCfg(num_envs=1, entities={"robot": g1_dex3_entity()}), CPU)
  (clip,) = demonstration_hand_clips(DEMO, speeds=(1.0,), scene=robot, hand=DEX3)
  assert clip.robot.joint_names == DEX3.joint_names and clip.meta["fingers_retargeted_from"] == "wuji"
  demo = load_clip(DEMO)
  body = demo.robot.joint_names.index("right_elbow_joint")
  hand = Scene(SceneCfg(num_envs=1, entities={"robot": floating_dex3_entity()}, ground=False), CPU)
  floating = forward_kinematics(clip, hand.mj_model)
  # The G1 + Dex3-1 driven by the demonstration's body joints: its palm is the floating palm.
  assert np.ptp(demo.robot.joint_pos[:, body]) > 0.1  # the arm really moves in the clip
  from coordex.motion.clip import EntityMotion, MotionClip

  body_names = tuple(n for n in demo.robot.joint_names if n in robot["robot"].joint_names)
  cols = [demo.robot.joint_names.index(n) for n in body_names]
  body_clip = MotionClip(demo.fps, EntityMotion(body_names, demo.robot.joint_pos[:, cols], demo.robot.joint_vel[:, cols],
                                                demo.robot.root), {}, {})
  on_g1 = forward_kinematics(body_clip, robot.mj_model)
  np.testing.assert_allclose(floating.pose(DEX3.palm_body)[0], on_g1.pose(DEX3.palm_body)[0], atol=1e-5)
  # The retargeted fingers close when the WUJI fingers closed (the grasp), inside the Dex3-1's ranges.
  limits = np.array([hand.mj_model.jnt_range[hand.mj_model.joint(f"robot/{n}").id] for n in DEX3.joint_names])
  q = clip.robot.joint_pos
  assert (q >= limits[:, 0] - 1e-6).all() and (q <= limits[:, 1] + 1e-6).all()
  index = DEX3.joint_names.index("right_hand_index_0_joint")
  assert q[:, index].max() > 0.5 * DEX3.power_grasp["right_hand_(index|middle)_0_joint"] and q[0, index] < 0.1


@pytest.fixture(scope="module")
def dex3_library(tmp_path_factory) -> Path:
  out = tmp_path_factory.mktemp("hand_dex3")
  build_hand_library(DEMO, out, speeds=(1.0,), synthetic=1, synthetic_s=(2.0, 2.0), hand=DEX3)
  return out


def test_hand_tracking_dex3_lays_out_the_three_finger_keypoints(dex3_library):
  cfg = apply_overrides(make_task_cfg("HandTrackingDex3"),
                        [f"commands.motion.motions={dex3_library}", "scene.num_envs=2", "device=cpu"])
  assert cfg.rewards.ring_tip is None and cfg.rewards.little_tip is None and cfg.metrics.little_tip_mm is None
  groups = cfg.terminations.keypoint_error.params["groups"]
  assert set(groups) == {"thumb", "index", "middle", "level1", "level2"}
  env = ManagerBasedRlEnv(cfg)
  try:
    obs, _ = env.reset()
    # 10 keypoints x 3, 7 body velocities x 3, the wrist 9, then the prior's 6 + 3 x 7.
    assert obs["actor"].shape == (2, 30 + 21 + 9 + 27) and obs["critic"].shape == (2, 87 + 30)
    assert env.action_manager.action_dim == 7
    obs, *_ = env.step(torch.zeros(2, 7))
    assert torch.isfinite(obs["actor"]).all()
  finally:
    env.close()


def test_walkgrab_dex3_reads_the_dex3_hand_in_every_hand_term():
  cfg = make_task_cfg("WalkGrabDex3")
  for collection in (cfg.rewards, cfg.terminations, cfg.metrics, cfg.profiles):
    for f in fields(collection):
      term = getattr(collection, f.name)
      if term is not None and "hand" in term.params:
        assert term.params["hand"] is DEX3_HAND, f.name
  assert cfg.rewards.thumb_opposition.params["joint_names"] == DEX3.thumb_joints
  assert cfg.rewards.others_open.params["joint_names"] == DEX3.other_finger_joints
  assert cfg.observations.hand_prior.joint_pos.params["joint_names"] == DEX3.joint_names
  assert cfg.observations.critic.finger_vel.params["joint_names"] == DEX3.joint_names
  assert cfg.observations.hand_object.tip_forces.params["sensors"] == DEX3.tip_sensors
  assert cfg.actions.hand.prior == "priors/hand_dex3_grasp/prior"
  # The WUJI task is untouched by the variant.
  wuji = make_task_cfg("WalkGrab")
  assert wuji.rewards.grasp_force.params["hand"].tip_sensors == WUJI.tip_sensors
  assert wuji.observations.hand_prior.joint_pos.params["joint_names"] == WUJI.joint_names


def test_walkgrab_dex3_demonstration_starts_write_the_dex3_recordings_exactly():
  cfg = apply_overrides(make_task_cfg("WalkGrabDex3"),
                        ["scene.num_envs=2", "device=cpu", "events.demo_start.share=1.0"])
  assert cfg.events.demo_start.clips == "demos/walkgrab_dex3"
  env = ManagerBasedRlEnv(cfg)
  env.reset()
  robot = env.scene["robot"]
  clips = [load_clip(f, fps=60) for f in sorted((DEMO.parents[1] / "walkgrab_dex3").glob("*.npz"))]
  names = list(clips[0].robot.joint_names)
  columns = [names.index(n) for n in robot.joint_names]
  window = round(cfg.events.demo_start.window_s[0] * 60)  # the starts come from each clip's last 3.5 s
  frames = np.concatenate([c.robot.joint_pos[-window - 1:, columns] for c in clips])
  home = robot.default_joint_pos[0].numpy()
  assert np.abs(frames - home).max(axis=1).min() > 0.05  # none of those frames is the home pose
  for world in range(2):
    q = env.sim.qpos[world, robot.joint_qpos_adr].numpy()
    # Every joint, the Dex3-1's seven among them, is a recorded frame's.
    assert np.abs(frames - q).max(axis=1).min() < 1e-5
