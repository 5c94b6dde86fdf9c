"""The G1 29-DoF with a dexterous right hand on its wrist: WUJI (20 DoF) or Unitree Dex3-1 (7 DoF).

Composed in code: the G1's own MJCF loses its right rubber hand (visual mesh, collision capsule and
palm site) and the hand entity is attached at right_wrist_yaw_link through an AttachmentCfg. The 29
body PD servos come first in the actuator list, the hand's servos after them.
"""

from __future__ import annotations

import mujoco

from coordex.scene import AttachmentCfg, EntityCfg, InitialStateCfg
from coordex.sim import SimCfg
from coordex_tasks.robots.dex3 import (
  DEX3_MOUNT_POS,
  DEX3_OPEN_JOINT_POS,
  dex3_entity,
  dex3_file_wrist_inertial,
)
from coordex_tasks.robots.g1 import G1_HOME_JOINT_POS, G1_HOME_PELVIS_HEIGHT, g1_actuators, g1_xml_path
from coordex_tasks.robots.wuji_hand import WUJI_OPEN_JOINT_POS, WUJI_PALM_BODY, wuji_hand_entity

WUJI_MOUNT_POS = (0.0505, -0.003, 0.0)
"""Hand palm origin in right_wrist_yaw_link (no adapter plate modelled)."""
WUJI_MOUNT_QUAT = (0.5, 0.5, 0.5, 0.5)
"""Palm x -> wrist y, palm y -> wrist z, palm z -> wrist x: fingers continue the forearm."""

WRIST_BODY = "right_wrist_yaw_link"
_RUBBER_HAND_MESH = "right_rubber_hand"

G1_WUJI_HOME_JOINT_POS = {**G1_HOME_JOINT_POS, **WUJI_OPEN_JOINT_POS}
"""The G1's knees-bent home pose with the WUJI hand flat and open."""
G1_DEX3_HOME_JOINT_POS = {**G1_HOME_JOINT_POS, **DEX3_OPEN_JOINT_POS}
"""The G1's knees-bent home pose with the Dex3-1 hand open."""


def g1_without_right_hand_spec() -> mujoco.MjSpec:
  """The G1 MJCF minus the right rubber hand's visual mesh (an unnamed geom, so found by its mesh).

  The hand's collision capsule and palm site have names; the AttachmentCfg removes those.
  """
  spec = mujoco.MjSpec.from_file(str(g1_xml_path()))
  wrist = spec.body(WRIST_BODY)
  visuals = [g for g in wrist.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == _RUBBER_HAND_MESH]
  if len(visuals) != 1:
    raise ValueError(f"expected one {_RUBBER_HAND_MESH!r} mesh geom on {WRIST_BODY}, found {len(visuals)}")
  spec.delete(visuals[0])
  spec.delete(spec.mesh(_RUBBER_HAND_MESH))
  return spec


def _g1_for_dex3_spec() -> mujoco.MjSpec:
  # Unitree's Dex3 model lumps the palm into the wrist-yaw link; use that link's inertial from the
  # same file (yaw link + palm), replacing the rev-1.0 one (yaw link + rubber hand).
  spec = g1_without_right_hand_spec()
  pos, quat, mass, inertia = dex3_file_wrist_inertial()
  wrist = spec.body(WRIST_BODY)
  wrist.ipos, wrist.iquat, wrist.mass, wrist.inertia = pos, quat, mass, inertia
  return spec


def _mount(hand: EntityCfg, pos, quat, exclude_palm_with_wrist: str) -> AttachmentCfg:
  return AttachmentCfg(
    entity=hand, parent_body=WRIST_BODY, pos=pos, quat=quat, remove_geoms=("right_hand_collision",),
    remove_sites=("right_palm",), exclude_contacts=(("right_wrist_pitch_link", exclude_palm_with_wrist),),
  )


def g1_wuji_entity(pelvis_height: float = G1_HOME_PELVIS_HEIGHT) -> EntityCfg:
  """G1 + WUJI right hand: nq 56, nv 55, nu 49 (29 body PD servos, then 20 finger servos).

  The palm overlaps the wrist-pitch link's collision capsule at the mount, so that pair is excluded.
  The wrist-yaw inertial still includes the rubber hand's mass, standing in for the unmodelled
  docking adapter.
  """
  return EntityCfg(
    spec_fn=g1_without_right_hand_spec,
    init_state=InitialStateCfg(pos=(0.0, 0.0, pelvis_height), joint_pos=dict(G1_WUJI_HOME_JOINT_POS)),
    actuators=g1_actuators(),
    attachments=(_mount(wuji_hand_entity(), WUJI_MOUNT_POS, WUJI_MOUNT_QUAT, WUJI_PALM_BODY),),
  )


def g1_dex3_entity(pelvis_height: float = G1_HOME_PELVIS_HEIGHT) -> EntityCfg:
  """G1 + Dex3-1 right hand: nq 43, nv 42, nu 36 (29 body PD servos, then 7 hand PD servos)."""
  return EntityCfg(
    spec_fn=_g1_for_dex3_spec,
    init_state=InitialStateCfg(pos=(0.0, 0.0, pelvis_height), joint_pos=dict(G1_DEX3_HOME_JOINT_POS)),
    actuators=g1_actuators(),
    attachments=(_mount(dex3_entity(), DEX3_MOUNT_POS, (1.0, 0.0, 0.0, 0.0), "right_hand_palm_link"),),
  )


def grasp_sim_cfg(**overrides) -> SimCfg:
  """Physics settings for multi-finger grasping with the WUJI hand (keyword arguments override).

  Elliptic friction cones with impratio 10: the friction constraints are made ten times stiffer
  than the normal ones, so a held object creeps less. Lifting a 0.4 kg bottle by 10 cm with the
  floating hand (plain MuJoCo, dt 2 ms) left it 2.3 cm behind the wrist with pyramidal cones at
  impratio 1, 1.5 cm at impratio 10 and 1.0 cm with elliptic cones at impratio 10.
  Buffers are sized explicitly because MuJoCo-Warp's estimate comes from the home pose: a grasp or
  a fall overflows it (the WUJI grasp needs 84 constraint rows with mesh collision, 52 with
  primitives; a fallen G1 exceeds the default), and an overflowing world loses contacts.
  Cost, MuJoCo-Warp on a 2-core CPU, 8 worlds, per physics step:
  floating WUJI hand holding a bottle, dt 2 ms: pyramidal/impratio 1 2.09 ms, elliptic/impratio 10 3.74 ms;
  G1 + WUJI standing on the ground, dt 5 ms: pyramidal/impratio 1 3.81 ms, elliptic/impratio 10 5.34 ms
  with 10 solver iterations (some steps hit the iteration limit), 5.41 ms with 20 (none did), so 20.
  """
  settings = dict(  # 1/240 s is the paper's physics step (60 Hz control at decimation 4)
    timestep=1 / 240, cone="elliptic", impratio=10.0, iterations=20, ls_iterations=20, nconmax=64, njmax=256,
  )
  settings.update(overrides)
  return SimCfg(**settings)
