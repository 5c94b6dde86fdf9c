"""Unitree Dex3-1 right hand (7 DoF), cut out of Unitree's G1-with-hands MJCF, with PD position servos.

Upstream the hand's bodies hang directly off right_wrist_yaw_link and its palm is a geom of that
link; here they are re-rooted under a palm body `right_hand_palm_link` whose origin is the palm
mesh's frame, so the hand can be attached to any wrist. The file's torque motors are replaced by PD
servos: kp puts the motor's peak torque at a 0.2 rad tracking error, and kd makes each joint
critically damped with its armature (0.01 kg m^2, which dwarfs the links' own inertia).
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from coordex.assets import assets_dir
from coordex.scene import ActuatorCfg, EntityCfg, InitialStateCfg
from coordex_tasks.robots.floating_hand import floating_spec

DEX3_JOINT_NAMES = (
  "right_hand_thumb_0_joint", "right_hand_thumb_1_joint", "right_hand_thumb_2_joint",
  "right_hand_index_0_joint", "right_hand_index_1_joint", "right_hand_middle_0_joint", "right_hand_middle_1_joint",
)
"""The 7 hinges in model order."""

DEX3_PALM_BODY = "right_hand_palm_link"
DEX3_FINGERTIP_BODIES = ("right_hand_thumb_2_link", "right_hand_index_1_link", "right_hand_middle_1_link")
DEX3_FINGERTIP_SITES = ("right_thumb_tip", "right_index_tip", "right_middle_tip")
_TIP_AXES = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.0, 0.0))  # each distal link extends along this axis

DEX3_MOUNT_POS = (0.0415, -0.003, 0.0)
"""Palm frame in right_wrist_yaw_link (the palm mesh's placement in Unitree's file)."""

DEX3_PALM_SITE = "right_palm"
DEX3_PALM_SITE_POS = (0.09, 0.022, 0.0)
"""On the palm face the fingers close toward (+y of the palm frame), at its distal end: next to where the
power grasp holds the 6.5 cm bottle, whose axis then runs along the palm's z through (0.14, 0.07)."""

DEX3_SIDE_GRASP_QUAT = (math.sqrt(0.5), 0.0, 0.0, -math.sqrt(0.5))
"""Palm orientation of a side grasp of an upright cylinder: palm normal (+y palm) along world +x, fingers
(+x palm) along world -y, palm z up (the index above the thumb, the middle below). Mounted on the G1's
wrist this is the same wrist orientation as the WUJI hand's side grasp."""
DEX3_PALM_SURFACE = DEX3_PALM_SITE_POS[1]
"""Palm-frame y of the palm face [m]."""
DEX3_GRASP_ALONG = 0.14
"""How far along the fingers (palm-frame x) the side-grasped bottle's axis lies [m]: between the thumb
and the two fingers (DEX3_POWER_GRASP)."""

DEX3_OPEN_JOINT_POS = {"right_hand_.*_joint": 0.0}
"""Every joint at zero: fingers straight, thumb in the palm plane."""

DEX3_EFFORT_LIMITS = {"right_hand_thumb_0_joint": 2.45, "right_hand_(thumb_[12]|index_.|middle_.)_joint": 0.7}
"""Motor torque limits [N m] (the file's motor ctrlrange)."""
SATURATION_ERROR = 0.2
"""Tracking error [rad] at which a servo reaches its torque limit."""
FILE_ARMATURE = 0.01
"""Joint armature of the file's hand_motor class [kg m^2]."""

_TIP_DEPTH = 0.005  # the tip site is the centroid of the distal 5 mm of the link's mesh


def dex3_xml_path() -> Path:
  return assets_dir() / "unitree_dex3" / "g1_29dof_with_hand.xml"


def dex3_file_wrist_inertial() -> tuple[tuple, tuple, float, tuple]:
  """(ipos, iquat, mass, diaginertia) of right_wrist_yaw_link in Unitree's file: yaw link plus palm."""
  wrist = mujoco.MjSpec.from_file(str(dex3_xml_path())).body("right_wrist_yaw_link")
  return tuple(wrist.ipos), tuple(wrist.iquat), float(wrist.mass), tuple(wrist.inertia)


def dex3_spec() -> mujoco.MjSpec:
  """The Dex3-1 right hand rooted at a palm body; mesh collision as upstream; no actuators."""
  source = mujoco.MjSpec.from_file(str(dex3_xml_path()))
  wrist = source.body("right_wrist_yaw_link")
  palm_geoms = [g for g in wrist.geoms if g.meshname == DEX3_PALM_BODY]
  fingers = list(wrist.bodies)
  # attach_body copies every asset of the source spec: drop the meshes the hand does not use, so
  # only the vendored right-hand mesh files are loaded.
  used = {DEX3_PALM_BODY} | {g.meshname for b in fingers for g in _subtree_geoms(b)}
  for mesh in list(source.meshes):
    if mesh.name not in used:
      source.delete(mesh)

  spec = mujoco.MjSpec()
  spec.modelname = "dex3_right"
  palm = spec.worldbody.add_body(name=DEX3_PALM_BODY)
  mount = np.asarray(DEX3_MOUNT_POS)
  for geom in palm_geoms:
    if any(abs(q) > 1e-9 for q in geom.quat[1:]):
      raise ValueError("the Dex3 palm mesh is expected unrotated in the wrist link")
    palm.add_geom(
      type=mujoco.mjtGeom.mjGEOM_MESH, meshname=geom.meshname, pos=np.asarray(geom.pos) - mount,
      contype=geom.contype, conaffinity=geom.conaffinity, group=geom.group, density=geom.density, rgba=geom.rgba,
    )
  # One frame undoes the mount offset, so the fingers keep their upstream placement on the wrist.
  frame = palm.add_frame(pos=-mount)
  for finger in fingers:
    frame.attach_body(finger, "", "")
  _add_fingertip_sites(spec)
  palm.add_site(name=DEX3_PALM_SITE, pos=DEX3_PALM_SITE_POS, size=(0.005, 0, 0))
  return spec


def _subtree_geoms(body: mujoco.MjsBody):
  yield from body.geoms
  for child in body.bodies:
    yield from _subtree_geoms(child)


def _add_fingertip_sites(spec: mujoco.MjSpec) -> None:
  model = spec.copy().compile()
  for body_name, site_name, axis in zip(DEX3_FINGERTIP_BODIES, DEX3_FINGERTIP_SITES, _TIP_AXES):
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
    points = []
    for g in np.flatnonzero(model.geom_bodyid == body_id):
      mesh = model.geom_dataid[g]
      if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_contype[g] == 0:
        continue
      start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
      rotation = np.zeros(9)
      mujoco.mju_quat2Mat(rotation, model.geom_quat[g])
      points.append(model.mesh_vert[start : start + count] @ rotation.reshape(3, 3).T + model.geom_pos[g])
    points = np.concatenate(points)
    along = points @ np.asarray(axis)
    tip = points[along > along.max() - _TIP_DEPTH].mean(axis=0)
    spec.body(body_name).add_site(name=site_name, pos=tip, size=(0.004, 0, 0))


def dex3_actuators() -> tuple[ActuatorCfg, ...]:
  actuators = []
  for pattern, effort in DEX3_EFFORT_LIMITS.items():
    kp = effort / SATURATION_ERROR
    kd = 2.0 * math.sqrt(kp * FILE_ARMATURE)
    actuators.append(ActuatorCfg(joint_names=(pattern,), stiffness=kp, damping=kd, effort_limit=effort))
  return tuple(actuators)


DEX3_POWER_GRASP = {
  "right_hand_thumb_0_joint": 0.0, "right_hand_thumb_1_joint": -0.35, "right_hand_thumb_2_joint": -1.9,
  "right_hand_(index|middle)_0_joint": 0.6, "right_hand_(index|middle)_1_joint": 1.0,
}
"""Finger targets of a grasp on the 6.5 cm bottle, its axis along the palm's z through (0.14, 0.07): the
fingertips touch it, by forward kinematics, at thumb_1 -0.2, thumb_2 -1.7, index/middle 0.4 and 0.7; the
targets lie about 0.2 rad past that, so the servos press (the hand has three fingers and a small palm, so
the bottle is held between the thumb and the two fingers rather than against the palm)."""


def dex3_entity() -> EntityCfg:
  """The Dex3-1 hand to mount on a wrist, with PD servos (thumb_0 kp 12.25, the others kp 3.5)."""
  return EntityCfg(
    spec_fn=dex3_spec, init_state=InitialStateCfg(joint_pos=dict(DEX3_OPEN_JOINT_POS)), actuators=dex3_actuators()
  )


def floating_dex3_spec() -> mujoco.MjSpec:
  return floating_spec(dex3_spec, DEX3_PALM_BODY)


def floating_dex3_entity(
  pos: tuple[float, float, float] = (0.0, 0.0, 0.3), quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
) -> EntityCfg:
  """The Dex3-1 hand alone, its wrist driven kinematically (coordex_tasks.robots.floating_hand)."""
  return EntityCfg(spec_fn=floating_dex3_spec, init_state=InitialStateCfg(pos=pos, quat=quat, joint_pos=dict(DEX3_OPEN_JOINT_POS)),
                   actuators=dex3_actuators())
