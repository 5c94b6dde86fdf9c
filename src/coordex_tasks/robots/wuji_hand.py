"""WUJI 20-DoF right hand: primitive collision, fingertip and palm sites, the MJCF's finger servos.

The vendored MJCF collides through 21 mesh geoms (convex hulls). Here they are replaced by one
capsule per finger link 2-4 (link 4 includes the fingertip) and a box for the palm, fitted to the
upstream STL files by tools/fit_hand_collision.py (PCA axis, 92nd-percentile radius); the numbers
below are that script's output. On MuJoCo-Warp's CPU device (2 cores), 8 worlds of the floating
hand holding a 6.5 cm cylinder step in 2.09 ms with these primitives against 2.80 ms with the
convex meshes (pyramidal cones, dt 2 ms): the hulls make 21 contacts per world instead of 13 and
go through the general convex collider. The primitives also give smooth fingertip normals.

Palm frame: +z toward the fingers, +y toward the thumb, +x out of the palm (the side the fingers
curl to). Finger 1 is the thumb; fingers 2-5 are index, middle, ring and little.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco

from coordex.assets import assets_dir
from coordex.scene import EntityCfg, InitialStateCfg
from coordex_tasks.robots.floating_hand import floating_spec

WUJI_FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")
"""Finger k + 1 of the MJCF is WUJI_FINGER_NAMES[k]."""

WUJI_JOINT_NAMES = tuple(f"right_finger{f}_joint{j}" for f in range(1, 6) for j in range(1, 5))
"""The 20 finger hinges in model order (finger1..5, joint1..4 each)."""

WUJI_PALM_BODY = "right_palm_link"
WUJI_PALM_SITE = "right_palm"
WUJI_FINGERTIP_BODIES = tuple(f"right_finger{f}_link4" for f in range(1, 6))
"""Distal link of each finger (it carries the fingertip), thumb first."""
WUJI_FINGERTIP_SITES = tuple(f"right_{name}_tip" for name in WUJI_FINGER_NAMES)
"""Site at the centre of each fingertip's rounded end, thumb first."""

WUJI_OPEN_JOINT_POS = {"right_finger.*": 0.0, "right_finger1_joint1": 0.0475}
"""Hand flat and open; the thumb's CMC flexion stops at 0.0475 rad, its open end."""

# Output of tools/fit_hand_collision.py on the upstream meshes (metres, body frames).
PALM_BOX = ((-0.0017, -0.0018, 0.0427), (0.0148, 0.0378, 0.0510))
"""(centre, half sizes) of the palm box in right_palm_link."""
FINGER_CAPSULES = {
  "right_finger1_link2": ((-0.0010, -0.0003, 0.0024, -0.0010, 0.0004, 0.0312), 0.0076),
  "right_finger1_link3": ((-0.0012, -0.0002, 0.0024, -0.0008, 0.0001, 0.0257), 0.0076),
  "right_finger1_link4": ((-0.0009, -0.0004, 0.0025, -0.0012, 0.0000, 0.0255), 0.0077),
  "right_finger2_link2": ((-0.0000, 0.0064, 0.0025, 0.0000, 0.0053, 0.0408), 0.0080),
  "right_finger2_link3": ((-0.0007, 0.0002, 0.0037, -0.0014, -0.0004, 0.0270), 0.0077),
  "right_finger2_link4": ((-0.0005, 0.0003, 0.0037, -0.0016, -0.0005, 0.0213), 0.0078),
  "right_finger3_link2": ((-0.0000, 0.0064, 0.0025, 0.0000, 0.0053, 0.0408), 0.0080),
  "right_finger3_link3": ((-0.0007, 0.0002, 0.0037, -0.0014, -0.0004, 0.0270), 0.0077),
  "right_finger3_link4": ((-0.0005, 0.0003, 0.0037, -0.0016, -0.0005, 0.0213), 0.0078),
  "right_finger4_link2": ((-0.0000, 0.0064, 0.0025, 0.0000, 0.0053, 0.0408), 0.0080),
  "right_finger4_link3": ((-0.0007, 0.0002, 0.0037, -0.0014, -0.0004, 0.0270), 0.0077),
  "right_finger4_link4": ((-0.0006, 0.0003, 0.0037, -0.0016, -0.0006, 0.0212), 0.0078),
  "right_finger5_link2": ((-0.0000, 0.0063, 0.0025, 0.0000, 0.0053, 0.0408), 0.0079),
  "right_finger5_link3": ((-0.0007, 0.0002, 0.0037, -0.0014, -0.0004, 0.0270), 0.0077),
  "right_finger5_link4": ((-0.0005, 0.0003, 0.0037, -0.0016, -0.0004, 0.0213), 0.0078),
}
"""Body -> (fromto, radius) of its capsule; fromto runs from the proximal to the distal end."""

WUJI_SIDE_GRASP_QUAT = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)
"""Palm orientation of a side grasp of an upright cylinder: palm normal (+x palm) along world +x,
thumb up (+y palm = world +z), fingers along world -y."""
WUJI_PALM_SURFACE = 0.0131
"""Palm-frame x of the palm box face (PALM_BOX centre + half size) [m]."""
WUJI_GRASP_ALONG = 0.075
"""How far along the fingers from the palm link's origin the side-grasped bottle's axis lies [m]."""
WUJI_POWER_GRASP = {
  "right_finger[2-5]_joint1": 1.2, "right_finger[2-5]_joint2": 0.0,
  "right_finger[2-5]_joint3": 1.3, "right_finger[2-5]_joint4": 1.2,
  "right_finger1_joint1": 1.2, "right_finger1_joint2": 0.6, "right_finger1_joint3": 1.0, "right_finger1_joint4": 1.0,
}
"""Finger targets of a power grasp on a 6.5 cm cylinder: the fingers curl about it and the thumb comes
over its near side. They lie past the surface, so each servo presses with up to its force limit."""

COLLISION_GROUP = 3  # as the G1's collision class: hidden in viewers by default, visuals stay in group 1
COLLISION_RGBA = (0.2, 0.6, 0.2, 0.3)

def wuji_hand_xml_path() -> Path:
  return assets_dir() / "wuji_hand" / "mjcf" / "right.xml"


def wuji_hand_spec() -> mujoco.MjSpec:
  """The WUJI right hand, fixed root, with primitive collision, sites and its own position servos."""
  spec = mujoco.MjSpec.from_file(str(wuji_hand_xml_path()))
  # The MJCF's RK4 / 1e-10 tolerance settings are dropped on attaching anyway (the scene's SimCfg
  # decides); resetting them here keeps MuJoCo from warning about the conflict.
  default = mujoco.MjSpec().option
  for name in ("integrator", "timestep", "iterations", "tolerance", "jacobian"):
    setattr(spec.option, name, getattr(default, name))
  # Every mesh geom outside the visual group 1 goes: the 21 collision hulls and the link-1 duplicates
  # that collide with nothing.
  for geom in list(spec.geoms):
    if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.group != 1:
      spec.delete(geom)
  centre, half = PALM_BOX
  palm = spec.body(WUJI_PALM_BODY)
  palm.add_geom(
    name="right_palm_collision", type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half, group=COLLISION_GROUP,
    rgba=COLLISION_RGBA,
  )
  # The palm site sits on the palm surface, at the middle of the box face the fingers curl towards.
  palm.add_site(name=WUJI_PALM_SITE, pos=(centre[0] + half[0], centre[1], centre[2]), size=(0.005, 0, 0))
  for body_name, (fromto, radius) in FINGER_CAPSULES.items():
    spec.body(body_name).add_geom(
      name=body_name.replace("_link", "_collision_link"), type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=fromto,
      size=(radius, 0, 0), group=COLLISION_GROUP, rgba=COLLISION_RGBA,
    )
  for body_name, site_name in zip(WUJI_FINGERTIP_BODIES, WUJI_FINGERTIP_SITES):
    tip = FINGER_CAPSULES[body_name][0][3:]
    spec.body(body_name).add_site(name=site_name, pos=tip, size=(0.004, 0, 0))
  # Each finger's link 2 overlaps the palm at rest (link 1 between them has no collision geometry).
  for finger in range(1, 6):
    spec.add_exclude(bodyname1=WUJI_PALM_BODY, bodyname2=f"right_finger{finger}_link2")
  # Actuators take their joint's name, as the G1's PD servos do.
  for actuator in spec.actuators:
    actuator.name = actuator.target
  return spec


def wuji_hand_entity() -> EntityCfg:
  """The hand to mount on a wrist (AttachmentCfg), keeping the MJCF's position servos (kp 0.18-0.69)."""
  return EntityCfg(
    spec_fn=wuji_hand_spec, init_state=InitialStateCfg(joint_pos=dict(WUJI_OPEN_JOINT_POS)),
    keep_file_actuators=True,
  )


def floating_wuji_hand_spec() -> mujoco.MjSpec:
  """The hand on a free joint whose large armature makes the wrist follow written root states."""
  return floating_spec(wuji_hand_spec, WUJI_PALM_BODY)


def floating_wuji_hand_entity(
  pos: tuple[float, float, float] = (0.0, 0.0, 0.3), quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
) -> EntityCfg:
  """The hand alone, its wrist driven kinematically by write_wrist_state (hand-tracking training; see
  coordex_tasks.robots.floating_hand for why a free root)."""
  return EntityCfg(
    spec_fn=floating_wuji_hand_spec,
    init_state=InitialStateCfg(pos=pos, quat=quat, joint_pos=dict(WUJI_OPEN_JOINT_POS)),
    keep_file_actuators=True,
  )
