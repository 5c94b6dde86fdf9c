"""Task objects and scenes: files match the documented sizes, scenes load into MuJoCo-Warp, and the
objects behave (bottle and cube rest on their tables, the fridge door opens when pulled and stays open).

The physics checks share one MuJoCo-Warp model holding every object (no robot), so the kernels compile
once; the robot scenes are checked for layout in plain MuJoCo and for loading into MuJoCo-Warp.
"""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest
import torch

from coordex.scene import Scene, SceneCfg
from coordex.sim import SimCfg, Simulation
from coordex_tasks import objects
from coordex_tasks.robots import g1_entity
from coordex_tasks.scenes import SCENES, OpenFridgeLayout, WalkGrabLayout, WalkPickTurnLayout

DEVICE = os.environ.get("COORDEX_TEST_DEVICE", "cpu")
CPU = torch.device("cpu")
DT, DECIMATION = 1 / 240, 4
CONTROL_DT = DT * DECIMATION
SIM_CFG = dict(timestep=DT, iterations=10, ls_iterations=20, nconmax=64, njmax=320)

# All objects in one world, far enough apart not to touch: the physics tests' shared model.
PROPS = {
  "side_table": objects.side_table(pos=(0.0, 0.0, 0.0)),
  "bottle": objects.bottle(pos=(0.0, 0.0, objects.SIDE_TABLE_HEIGHT + objects.BOTTLE_HEIGHT / 2)),
  "table": objects.pick_table(pos=(0.0, 2.0, 0.0)),
  "cube": objects.cube(pos=(0.0, 2.0, objects.PICK_TABLE_HEIGHT + objects.CUBE_SIZE / 2)),
  "fridge": objects.fridge(pos=(0.0, -2.0, 0.0)),
}


def _mj_state(scene: Scene) -> tuple[mujoco.MjModel, mujoco.MjData]:
  data = mujoco.MjData(scene.mj_model)
  data.qpos[:] = scene.default_qpos.numpy()
  mujoco.mj_forward(scene.mj_model, data)
  return scene.mj_model, data


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
  return mujoco.mj_id2name(model, obj, i)


@pytest.fixture(scope="module")
def props_scene() -> Scene:
  return Scene(SceneCfg(num_envs=1, entities=dict(PROPS)), CPU)


def test_object_files_match_documented_sizes_and_masses(props_scene):
  model, data = _mj_state(props_scene)
  geom, body, site = model.geom, model.body, model.site
  np.testing.assert_allclose(geom("bottle/collision").size[:2], (objects.BOTTLE_RADIUS, objects.BOTTLE_HEIGHT / 2))
  assert body("bottle/body").mass[0] == pytest.approx(objects.BOTTLE_MASS)
  np.testing.assert_allclose(geom("cube/collision").size, [objects.CUBE_SIZE / 2] * 3)
  assert body("cube/body").mass[0] == pytest.approx(objects.CUBE_MASS)
  assert data.site_xpos[site("side_table/top_center").id][2] == pytest.approx(objects.SIDE_TABLE_HEIGHT)
  assert data.site_xpos[site("table/top_center").id][2] == pytest.approx(objects.PICK_TABLE_HEIGHT)
  top = geom("side_table/top").id
  np.testing.assert_allclose(model.geom_size[top][:2], objects.SIDE_TABLE_HALF_EXTENTS)
  assert data.geom_xpos[top][2] + model.geom_size[top][2] == pytest.approx(objects.SIDE_TABLE_HEIGHT)
  top = geom("table/top").id
  np.testing.assert_allclose(model.geom_size[top][:2], objects.PICK_TABLE_HALF_EXTENTS)
  assert data.geom_xpos[top][2] + model.geom_size[top][2] == pytest.approx(objects.PICK_TABLE_HEIGHT)
  np.testing.assert_allclose(geom("fridge/cabinet").size, objects.FRIDGE_HALF_EXTENTS)
  np.testing.assert_allclose(model.joint("fridge/hinge").range, objects.FRIDGE_DOOR_RANGE, atol=1e-4)
  handle = data.site_xpos[site("fridge/handle_grasp").id] - np.array(PROPS["fridge"].init_state.pos)
  np.testing.assert_allclose(handle, objects.FRIDGE_HANDLE_OFFSET, atol=1e-9)


def test_fridge_door_starts_at_the_requested_angle_within_its_range():
  scene = Scene(SceneCfg(entities={"fridge": objects.fridge(door_angle=0.5)}), CPU)
  hinge = scene["fridge"].find_joints("hinge")[0][0]
  assert float(scene.default_qpos[scene["fridge"].joint_qpos_adr[hinge]]) == pytest.approx(0.5)
  with pytest.raises(ValueError, match="outside the hinge range"):
    objects.fridge(door_angle=2.5)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_loads_into_warp_with_nothing_touching_the_robot(name):
  scene = Scene(SCENES[name](g1_entity(), 2), CPU)
  assert "robot" in scene.entities and len(scene.entities) >= 2
  model, data = _mj_state(scene)
  robot_geoms = set(scene["robot"].geom_ids.tolist())
  for i in range(data.ncon):
    pair = (data.contact[i].geom1, data.contact[i].geom2)
    touches_robot = [g in robot_geoms for g in pair]
    if any(touches_robot):
      other = pair[1] if touches_robot[0] else pair[0]
      assert _name(model, mujoco.mjtObj.mjOBJ_GEOM, other) == "ground", f"{name}: the robot starts touching an object"
  sim = Simulation(model, SimCfg(**SIM_CFG), 2, DEVICE, substeps=DECIMATION)
  assert tuple(sim.qpos.shape) == (2, model.nq)


def test_layouts_put_the_objects_where_the_right_hand_can_get_them():
  robot_y = 0.0
  palm_y = -0.227  # the G1's right palm site in the home pose, relative to the pelvis
  grab = WalkGrabLayout()
  assert grab.bottle_xy[0] - grab.robot_xy[0] == pytest.approx(2.0, abs=0.3), "bottle about 2 m ahead"
  inner_edge = grab.table_xy[1] + objects.SIDE_TABLE_HALF_EXTENTS[1]
  assert inner_edge < robot_y + palm_y - 0.05, "the side table must leave the hanging right hand room to pass"
  assert abs(grab.bottle_xy[1] - grab.table_xy[1]) < objects.SIDE_TABLE_HALF_EXTENTS[1] - objects.BOTTLE_RADIUS
  fridge = OpenFridgeLayout()
  handle = np.array(fridge.fridge_xy) + objects.FRIDGE_HANDLE_OFFSET[:2]
  assert 0.3 <= handle[0] - fridge.robot_xy[0] <= 0.5, "the handle must be an arm's length ahead"
  assert abs(handle[1] - (fridge.robot_xy[1] + palm_y)) < 0.05, "the handle must be in line with the right hand"
  pick = WalkPickTurnLayout()
  assert abs(pick.cube_xy[0] - pick.table_xy[0]) < objects.PICK_TABLE_HALF_EXTENTS[0] - objects.CUBE_SIZE
  assert pick.cube_xy[1] < robot_y, "the cube is on the right-hand side"


@pytest.fixture(scope="module")
def props_sim(props_scene) -> Simulation:
  return Simulation(props_scene.mj_model, SimCfg(**SIM_CFG), 1, DEVICE, substeps=DECIMATION)


def _reset(scene: Scene, sim: Simulation) -> None:
  ids = torch.arange(1, device=sim.qpos.device)
  sim.reset(ids, scene.default_qpos.to(sim.qpos.device)[None], torch.zeros(1, sim.qvel.shape[1], device=ids.device))
  sim.forward()


def _root_pose(scene: Scene, sim: Simulation, name: str) -> tuple[np.ndarray, np.ndarray]:
  adr = scene[name].root_qpos_adr
  qpos = sim.qpos[0, adr : adr + 7].cpu().numpy().copy()  # a copy: on the cpu, numpy() aliases the live state
  return qpos[:3], qpos[3:]


@pytest.mark.parametrize(
  ("name", "resting_height"),
  [
    ("bottle", objects.SIDE_TABLE_HEIGHT + objects.BOTTLE_HEIGHT / 2),
    ("cube", objects.PICK_TABLE_HEIGHT + objects.CUBE_SIZE / 2),
  ],
)
def test_object_rests_on_its_table_for_a_second(props_scene, props_sim, name, resting_height):
  _reset(props_scene, props_sim)
  for _ in range(round(0.25 / CONTROL_DT)):  # settle into the contact's equilibrium penetration
    props_sim.step()
  pos0, _ = _root_pose(props_scene, props_sim, name)
  assert pos0[2] == pytest.approx(resting_height, abs=1e-3), f"{name} is not carried by the table top"
  for _ in range(round(1.0 / CONTROL_DT)):
    props_sim.step()
  pos1, quat1 = _root_pose(props_scene, props_sim, name)
  assert np.linalg.norm(pos1[:2] - pos0[:2]) < 2e-3, f"{name} slid on the table"
  assert abs(pos1[2] - pos0[2]) < 2e-3, f"{name} sank into or bounced off the table"
  tilt = 2 * math.degrees(math.asin(min(1.0, float(np.linalg.norm(quat1[1:3])))))
  assert tilt < 1.0, f"{name} tipped by {tilt:.2f} deg"
  start = props_scene[name].root_dof_adr
  assert float(props_sim.qvel[0, start : start + 6].abs().max()) < 1e-2, f"{name} is still moving"


def test_fridge_door_opens_when_pulled_and_stays_where_it_is_left(props_scene, props_sim):
  _reset(props_scene, props_sim)
  model = props_scene.mj_model
  door = model.body("fridge/door").id
  handle = model.site("fridge/handle_grasp").id
  hinge_adr = model.jnt_qposadr[model.joint("fridge/hinge").id]
  angle = lambda: math.degrees(float(props_sim.qpos[0, hinge_adr]))  # noqa: E731
  # 20 N at the handle along the door's outward normal (its local -x), as a hand pulling it round would.
  for _ in range(round(2.0 / CONTROL_DT)):
    if angle() >= 60.0:
      break
    rot = props_sim.xmat[0, door].cpu().numpy()
    force = -20.0 * rot[:, 0]
    com = props_sim.xpos[0, door].cpu().numpy() + rot @ model.body_ipos[door]
    lever = props_sim.site_xpos[0, handle].cpu().numpy() - com
    props_sim.xfrc_applied[0, door] = torch.tensor(np.concatenate([force, np.cross(lever, force)]))
    props_sim.step()
  assert angle() >= 60.0, f"the door reached only {angle():.1f} deg under a 20 N pull"
  props_sim.xfrc_applied.zero_()
  for _ in range(round(1.0 / CONTROL_DT)):  # the door coasts to a stop on damping and friction
    props_sim.step()
  left_at = angle()
  assert 60.0 <= left_at <= 110.0
  for _ in range(round(2.0 / CONTROL_DT)):
    props_sim.step()
  assert abs(angle() - left_at) < 2.0, f"the released door drifted from {left_at:.1f} to {angle():.1f} deg"
