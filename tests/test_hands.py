"""Dexterous hands: G1 + WUJI / Dex3-1 composition, the kinematically driven floating hand, a grasp."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch

from coordex.scene import EntityCfg, Scene, SceneCfg
from coordex.scene.names import resolve_values
from coordex.sim.simulation import Simulation
from coordex_tasks.objects import BOTTLE_HEIGHT, BOTTLE_RADIUS, SIDE_TABLE_HEIGHT, bottle, side_table
from coordex_tasks.robots import G1_JOINT_NAMES
from coordex_tasks.robots.dex3 import DEX3_JOINT_NAMES
from coordex_tasks.robots.g1_with_hand import g1_dex3_entity, g1_wuji_entity, grasp_sim_cfg
from coordex_tasks.robots.wuji_hand import (
  WUJI_PALM_SURFACE,
  WUJI_POWER_GRASP,
  WUJI_SIDE_GRASP_QUAT,
  WUJI_FINGER_NAMES,
  WUJI_FINGERTIP_SITES,
  WUJI_JOINT_NAMES,
  WUJI_PALM_SITE,
  floating_wuji_hand_entity,
)
from coordex_tasks.robots import fingertip_contact_sensors, write_wrist_state

CPU = torch.device("cpu")



def _robot_scene(entity: EntityCfg, num_envs: int = 1, **kwargs) -> Scene:
  return Scene(SceneCfg(num_envs=num_envs, entities={"robot": entity}, **kwargs), CPU)


@pytest.fixture(scope="module")
def g1_wuji() -> Scene:
  return _robot_scene(g1_wuji_entity())


@pytest.fixture(scope="module")
def g1_dex3() -> Scene:
  return _robot_scene(g1_dex3_entity())


@pytest.fixture(scope="module")
def floating_hand() -> Scene:
  return _robot_scene(floating_wuji_hand_entity(), ground=False)


def test_g1_wuji_counts_and_order(g1_wuji):
  m, robot = g1_wuji.mj_model, g1_wuji["robot"]
  assert (m.nq, m.nv, m.nu) == (56, 55, 49)
  assert tuple(robot.joint_names) == G1_JOINT_NAMES + WUJI_JOINT_NAMES
  assert tuple(robot.actuator_names) == G1_JOINT_NAMES + WUJI_JOINT_NAMES
  assert robot.actuator_joint_index.tolist() == list(range(49))
  # The finger servos are the MJCF's: kp 0.18-0.69 N m/rad with their own force ranges.
  finger_ids = robot.actuator_ids[29:].numpy()
  kp = m.actuator_gainprm[finger_ids, 0]
  assert kp.min() == pytest.approx(0.1803, abs=1e-3) and kp.max() == pytest.approx(0.6859, abs=1e-3)
  assert np.all(m.actuator_forcelimited[finger_ids]) and np.all(m.actuator_forcerange[finger_ids, 1] < 0.66)


def test_g1_wuji_replaces_the_rubber_hand(g1_wuji):
  m = g1_wuji.mj_model
  names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MESH, i) for i in range(m.nmesh)}
  assert "robot/right_rubber_hand" not in names and "robot/left_rubber_hand" in names
  assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "robot/right_hand_collision") == -1
  sites = g1_wuji["robot"].site_names
  assert sites.count(WUJI_PALM_SITE) == 1 and set(WUJI_FINGERTIP_SITES) <= set(sites)
  palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot/right_palm_link")
  assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.body_parentid[palm]) == "robot/right_wrist_yaw_link"
  # Every mesh left is visual: the hand collides through primitives only.
  mesh_geoms = m.geom_type == mujoco.mjtGeom.mjGEOM_MESH
  assert not np.any((m.geom_contype[mesh_geoms] != 0) | (m.geom_conaffinity[mesh_geoms] != 0))


def test_g1_dex3_counts_and_gains(g1_dex3):
  m, robot = g1_dex3.mj_model, g1_dex3["robot"]
  assert (m.nq, m.nv, m.nu) == (43, 42, 36)
  assert tuple(robot.actuator_names) == G1_JOINT_NAMES + DEX3_JOINT_NAMES
  hand_ids = robot.actuator_ids[29:].numpy()
  limits = m.actuator_forcerange[hand_ids, 1]
  np.testing.assert_allclose(limits, [2.45] + [0.7] * 6)
  # PD gains reach the torque limit at 0.2 rad of tracking error.
  np.testing.assert_allclose(m.actuator_gainprm[hand_ids, 0], limits / 0.2, rtol=1e-6)


@pytest.mark.parametrize("scene_name", ["g1_wuji", "g1_dex3", "floating_hand"])
def test_no_self_contacts_at_home(scene_name, request):
  scene = request.getfixturevalue(scene_name)
  m = scene.mj_model
  d = mujoco.MjData(m)
  d.qpos[:] = scene.default_qpos.numpy()
  mujoco.mj_forward(m, d)
  robot_geoms = set(scene["robot"].geom_ids.tolist())
  name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
  pairs = [
    (name(c.geom[0]), name(c.geom[1]))
    for c in d.contact[: d.ncon]
    if c.geom[0] in robot_geoms and c.geom[1] in robot_geoms
  ]
  assert pairs == []


@pytest.mark.parametrize("scene_name", ["g1_wuji", "g1_dex3"])
def test_models_load_in_mujoco_warp(scene_name, request):
  scene = request.getfixturevalue(scene_name)
  sim = Simulation(scene.mj_model, grasp_sim_cfg(), num_worlds=2, device="cpu", substeps=1)
  sim.reset(torch.arange(2), scene.default_qpos.repeat(2, 1), torch.zeros(2, scene.mj_model.nv))
  sim.forward()
  feet = scene["robot"].find_sites(("left_foot", "right_foot"))[0]
  foot_z = sim.site_xpos[:, scene["robot"].site_ids[feet], 2]
  assert torch.all(foot_z.abs() < 0.05)


def _quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
  aw, ax, ay, az = a.unbind(-1)
  bw, bx, by, bz = b.unbind(-1)
  return torch.stack([
    aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
    aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw,
  ], dim=-1)


def _axis_angle_quat(axis: torch.Tensor, angle: float) -> torch.Tensor:
  return torch.cat([torch.tensor([math.cos(angle / 2)]), math.sin(angle / 2) * axis])


def test_floating_hand_follows_wrist_trajectory(floating_hand):
  """Written wrist states are followed exactly; between writes the wrist coasts at the written twist."""
  num_worlds, substeps = 2, 5
  cfg = grasp_sim_cfg()
  sim = Simulation(floating_hand.mj_model, cfg, num_worlds=num_worlds, device="cpu", substeps=substeps)
  sim.reset(torch.arange(num_worlds), floating_hand.default_qpos.repeat(num_worlds, 1), torch.zeros(num_worlds, 26))
  hand = floating_hand["robot"]
  lin_vel = torch.tensor([0.2, -0.1, 0.15])
  axis = torch.tensor([1.0, 2.0, 2.0]) / 3.0
  rate = 1.5  # rad/s about a fixed world axis
  pos0 = torch.tensor([0.0, 0.0, 0.3])
  quat0 = torch.tensor([1.0, 0.0, 0.0, 0.0])
  control_dt = cfg.timestep * substeps

  def pose(t: float) -> tuple[torch.Tensor, torch.Tensor]:
    return pos0 + lin_vel * t, _quat_mul(_axis_angle_quat(axis, rate * t), quat0)

  # Fingers move meanwhile: their reaction forces must not push the wrist off its path.
  lo, hi = hand.joint_limits[:, 0], hand.joint_limits[:, 1]
  sim.ctrl[:] = lo + 0.7 * (hi - lo)
  worst_pos = worst_angle = 0.0
  for k in range(25):
    pos, quat = pose(k * control_dt)
    write_wrist_state(
      sim, hand, pos.expand(num_worlds, 3), quat.expand(num_worlds, 4), lin_vel.expand(num_worlds, 3),
      (rate * axis).expand(num_worlds, 3),
    )
    sim.step()
    want_pos, want_quat = pose((k + 1) * control_dt)
    got_pos = sim.xpos[:, hand.root_body_id]
    got_quat = sim.xquat[:, hand.root_body_id]
    worst_pos = max(worst_pos, float((got_pos - want_pos).norm(dim=-1).max()))
    # 2 |q1 - q2| is the rotation angle between them for small angles, without acos's float32 floor.
    sign = torch.sign((got_quat * want_quat).sum(-1, keepdim=True))
    worst_angle = max(worst_angle, float((2 * (got_quat - sign * want_quat).norm(dim=-1)).max()))
  assert worst_pos < 1e-4, worst_pos
  assert worst_angle < 1e-4, worst_angle


def test_floating_hand_grasps_and_lifts_a_bottle():
  """The task's bottle, standing on the task's side table, is gripped and lifted by the floating hand."""
  bottle_z = SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2
  gap = 0.003
  # The palm centre sits 6 cm below the bottle's top, where the curled thumb comes down on the top face
  # (5-6.5 cm all grip); at mid height it strikes the side of the 22 cm bottle and knocks it over.
  palm_below_top = 0.06
  # Palm face 3 mm from the bottle, the bottle in front of the finger roots.
  palm_pos = (-(BOTTLE_RADIUS + WUJI_PALM_SURFACE + gap), 0.075, SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT - palm_below_top)
  scene = Scene(
    SceneCfg(
      entities={
        "robot": floating_wuji_hand_entity(pos=palm_pos, quat=WUJI_SIDE_GRASP_QUAT),
        # 1 mm above the table top, so the first step starts without penetration.
        "bottle": bottle(pos=(0.0, 0.0, bottle_z + 0.001)),
        "table": side_table(),
      },
      # The bottle's MJCF names its body 'body'; the scene prefixes the entity name.
      contact_sensors=fingertip_contact_sensors("bottle/body"),
    ),
    CPU,
  )
  cfg = grasp_sim_cfg()
  substeps = 10
  control_dt = cfg.timestep * substeps
  sim = Simulation(scene.mj_model, cfg, num_worlds=1, device="cpu", substeps=substeps)
  sim.reset(torch.arange(1), scene.default_qpos[None], torch.zeros(1, scene.mj_model.nv))
  hand, bottle_entity = scene["robot"], scene["bottle"]
  open_pose = hand.nominal_joint_pos
  closed = open_pose.clone()
  for index, value in resolve_values(WUJI_POWER_GRASP, hand.joint_names, "joint").items():
    closed[index] = value
  wrist_pos = torch.tensor([palm_pos])
  wrist_quat = torch.tensor([WUJI_SIDE_GRASP_QUAT])
  zero = torch.zeros(1, 3)

  def tip_forces() -> list[float]:
    out = []
    for finger in WUJI_FINGER_NAMES:
      s = scene.sensor(f"{finger}_tip_contact")
      out.append(float(sim.sensordata[0, s.adr + 1 : s.adr + 4].norm()))
    return out

  def advance(duration: float, lift_speed: float = 0.0) -> None:
    nonlocal wrist_pos
    for _ in range(round(duration / control_dt)):
      velocity = torch.tensor([[0.0, 0.0, lift_speed]])
      write_wrist_state(sim, hand, wrist_pos, wrist_quat, velocity, zero)
      sim.step()
      wrist_pos = wrist_pos + velocity * control_dt

  # Close over 0.4 s, then let the grip settle.
  steps = round(0.4 / control_dt)
  for k in range(1, steps + 1):
    sim.ctrl[0, hand.actuator_ids] = (open_pose + (closed - open_pose) * k / steps)[hand.actuator_joint_index]
    advance(control_dt)
  advance(0.4)
  held = tip_forces()
  assert held[0] > 1.0, held
  assert sum(f > 1.0 for f in held[1:]) >= 1, held

  bottle_start = float(sim.qpos[0, bottle_entity.root_qpos_adr + 2])
  palm_start = float(sim.xpos[0, hand.root_body_id, 2])
  advance(1.0, lift_speed=0.1)
  advance(0.2)
  palm_rise = float(sim.xpos[0, hand.root_body_id, 2]) - palm_start
  bottle_rise = float(sim.qpos[0, bottle_entity.root_qpos_adr + 2]) - bottle_start
  assert palm_rise == pytest.approx(0.1, abs=1e-3)
  assert bottle_rise > 0.08, (bottle_rise, tip_forces())
  assert tip_forces()[0] > 1.0


def test_attached_hand_brings_its_home_pose():
  # The hand's own open pose applies when it is attached, without the parent repeating it.
  from coordex.scene import InitialStateCfg
  from coordex_tasks.robots import g1_wuji_entity

  robot = g1_wuji_entity()
  robot.init_state = InitialStateCfg(pos=robot.init_state.pos, joint_pos={"left_knee_joint": 0.5})
  robot.attachments[0].entity.init_state = InitialStateCfg(joint_pos={"right_finger1_joint1": 0.3})
  ent = Scene(SceneCfg(entities={"robot": robot}), torch.device("cpu"))["robot"]
  home = dict(zip(ent.joint_names, ent.nominal_joint_pos.tolist()))
  assert abs(home["right_finger1_joint1"] - 0.3) < 1e-6 and abs(home["left_knee_joint"] - 0.5) < 1e-6
