"""The WalkPickTurn operator's top pinch on the floating WUJI hand (plain MuJoCo, the task's physics
settings): from the operator's grasp pose the pinch lifts the cube off the table; landing 2.5 cm to the
side of that pose, it does not. (On the robot the palms land within 0.4 cm; the drops there come from the
cube sliding under the closing fingers, docs/demonstrations.md.)"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from coordex_tasks.demos.walkpickturn import PALM_DOWN_QUAT, PINCH, PRESHAPE, WalkPickTurnOperatorCfg, _finger_pose
from coordex_tasks.objects import CUBE_SIZE, PICK_TABLE_HEIGHT
from coordex_tasks.objects.entities import objects_dir
from coordex_tasks.robots import WUJI_JOINT_NAMES, WUJI_PALM_SITE
from floating_hand import floating_hand_model

REST = np.array([0.0, 0.0, PICK_TABLE_HEIGHT + CUBE_SIZE / 2])


def _model() -> mujoco.MjModel:
  def add(spec: mujoco.MjSpec) -> None:
    cube = mujoco.MjSpec.from_file(str(objects_dir() / "cube.xml"))
    spec.worldbody.add_frame(pos=REST.tolist()).attach_body(cube.worldbody.first_body(), "c/", "")
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.25, 0.4, PICK_TABLE_HEIGHT / 2],
                            pos=[0.1, 0.0, PICK_TABLE_HEIGHT / 2])

  return floating_hand_model(add)


def _lift_with(closed: np.ndarray, side: float = 0.0) -> float:
  """Come down on the cube pre-shaped (`side` metres left of the grasp pose), close, lift the wrist
  15 cm: how far the cube rose [m]."""
  m = _model()
  d = mujoco.MjData(m)
  joint = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
  q_adr, v_adr = m.jnt_qposadr[joint("h/wrist_root")], m.jnt_dofadr[joint("h/wrist_root")]
  cube_adr = m.jnt_qposadr[m.body_jntadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "c/body")]]
  actuators = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"h/{j}") for j in WUJI_JOINT_NAMES]
  site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"h/{WUJI_PALM_SITE}")
  rot = np.zeros(9)
  mujoco.mju_quat2Mat(rot, PALM_DOWN_QUAT)
  grasp = REST + np.array(WalkPickTurnOperatorCfg.grasp_offset) + np.array([0.0, side, 0.0]) \
    - rot.reshape(3, 3) @ m.site_pos[site]
  above = grasp + np.array([0.0, 0.0, 0.08])
  preshape = _finger_pose(PRESHAPE)
  for i, j in enumerate(WUJI_JOINT_NAMES):
    d.qpos[m.jnt_qposadr[joint(f"h/{j}")]] = preshape[i]

  def wrist(pos, vel):
    d.qpos[q_adr : q_adr + 3], d.qpos[q_adr + 3 : q_adr + 7] = pos, PALM_DOWN_QUAT
    d.qvel[v_adr : v_adr + 3], d.qvel[v_adr + 3 : v_adr + 6] = vel, 0.0

  hz = 240
  for k in range(int(1.6 * hz)):  # down over 0.6 s, close over 0.4 s, settle
    t = k / hz
    s = min(1.0, t / 0.6)
    wrist(above + s * (grasp - above), (grasp - above) / 0.6 if t < 0.6 else np.zeros(3))
    d.ctrl[actuators] = preshape + min(1.0, max(0.0, (t - 0.7) / 0.4)) * (closed - preshape)
    mujoco.mj_step(m, d)
  for k in range(int(1.2 * hz)):  # 15 cm up over 0.6 s, then hold
    rising = k < 0.6 * hz
    wrist(grasp + np.array([0.0, 0.0, 0.15 * min(1.0, k / (0.6 * hz))]), np.array([0.0, 0.0, 0.25 if rising else 0.0]))
    mujoco.mj_step(m, d)
  return float(d.qpos[cube_adr + 2] - REST[2])


def test_the_top_pinch_lifts_the_cube_from_the_grasp_pose_but_not_from_beside_it():
  assert math.isclose(np.linalg.norm(PALM_DOWN_QUAT), 1.0)
  pinch = _finger_pose(PINCH)
  assert _lift_with(pinch) > 0.10
  assert _lift_with(pinch, side=0.025) < 0.02
