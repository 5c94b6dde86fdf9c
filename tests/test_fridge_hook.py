"""The OpenFridge operator's hook on the floating WUJI hand (plain MuJoCo, the task's physics settings):
slid in behind the bar and following the door's arc with its orientation fixed in the world, the hook
opens the door to the commanded angle; the same wrist path with the fingers left open opens nothing."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from coordex_tasks.demos.openfridge import HOOK_CLOSED, HOOK_OFFSET, HOOK_PRESHAPE, HOOK_QUAT, hook_pose
from coordex_tasks.objects.entities import objects_dir
from coordex_tasks.robots import WUJI_JOINT_NAMES
from floating_hand import floating_hand_model


def _model() -> mujoco.MjModel:
  def add(spec: mujoco.MjSpec) -> None:
    fridge = mujoco.MjSpec.from_file(str(objects_dir() / "fridge.xml"))
    spec.worldbody.add_frame().attach_body(fridge.worldbody.first_body(), "f/", "")

  return floating_hand_model(add)


def _pull(pre: np.ndarray, closed: np.ndarray, target_deg: float = 70.0) -> float:
  """Slide in from 7 cm right of the hook, close, then follow the handle's arc to target_deg: the door's angle [deg]."""
  m = _model()
  d = mujoco.MjData(m)
  joint = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
  q_adr, v_adr = m.jnt_qposadr[joint("h/wrist_root")], m.jnt_dofadr[joint("h/wrist_root")]
  hinge_adr = m.jnt_qposadr[joint("f/hinge")]
  actuators = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"h/{j}") for j in WUJI_JOINT_NAMES]
  site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "f/handle_grasp")
  mujoco.mj_forward(m, d)
  handle0 = d.site_xpos[site].copy()
  hinge = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "f/door")].copy()
  for i, j in enumerate(WUJI_JOINT_NAMES):
    d.qpos[m.jnt_qposadr[joint(f"h/{j}")]] = pre[i]
  hz, slide, rate = 240, np.array([0.0, -0.07, 0.0]), 0.5
  previous = None
  for k in range(int((1.6 + math.radians(target_deg) / rate + 0.5) * hz)):
    t = k / hz
    angle = min(math.radians(target_deg), max(0.0, t - 1.6) * rate)
    c, s = math.cos(-angle), math.sin(-angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    palm = hinge + rot @ (handle0 - hinge) + HOOK_OFFSET + slide * max(0.0, 1.0 - t / 0.8)
    d.qpos[q_adr : q_adr + 3], d.qpos[q_adr + 3 : q_adr + 7] = palm, HOOK_QUAT
    d.qvel[v_adr : v_adr + 3] = 0.0 if previous is None else (palm - previous) * hz
    d.qvel[v_adr + 3 : v_adr + 6] = 0.0
    previous = palm
    d.ctrl[actuators] = pre + min(1.0, max(0.0, (t - 0.9) / 0.4)) * (closed - pre)
    mujoco.mj_step(m, d)
  return math.degrees(d.qpos[hinge_adr])


def test_the_hook_opens_the_door_along_its_arc_and_open_fingers_do_not():
  assert math.isclose(np.linalg.norm(HOOK_QUAT), 1.0, rel_tol=1e-9)
  assert _pull(hook_pose(HOOK_PRESHAPE), hook_pose(HOOK_CLOSED)) > 65.0
  open_hand = np.zeros(len(WUJI_JOINT_NAMES))
  assert _pull(open_hand, open_hand) < 10.0
