"""Unitree G1 29-DoF: PD actuators derived from the motor data, joint groups and a knees-bent home pose.

Gains follow the common choice for this robot: each joint is a second-order system with the
motor's reflected rotor inertia (armature) as its inertia, tuned to a 10 Hz natural frequency at
damping ratio 2. Joints driven through a 4-bar linkage (waist pitch/roll, ankles) use two 5020
motors, so they get twice the armature and twice the effort.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco

from coordex.assets import assets_dir
from coordex.scene import ActuatorCfg, EntityCfg, InitialStateCfg
from coordex.scene.names import resolve_values


@dataclass(frozen=True)
class MotorCfg:
  """A Unitree joint motor with a two-stage planetary gearbox."""

  rotor_inertia: tuple[float, float, float]
  """Inertia of the rotor and of the two gear stages [kg m^2]."""
  gears: tuple[float, float, float]
  """Gear ratios (1, stage 1, stage 2)."""
  effort_limit: float
  """Peak output torque [N m]."""

  @property
  def armature(self) -> float:
    """Inertia reflected at the output: r0 (g1 g2)^2 + r1 g2^2 + r2."""
    r0, r1, r2 = self.rotor_inertia
    _, g1, g2 = self.gears
    return r0 * (g1 * g2) ** 2 + r1 * g2**2 + r2


MOTOR_5020 = MotorCfg((0.139e-4, 0.017e-4, 0.169e-4), (1.0, 1.0 + 46 / 18, 1.0 + 56 / 16), effort_limit=25.0)
MOTOR_7520_14 = MotorCfg((0.489e-4, 0.098e-4, 0.533e-4), (1.0, 4.5, 1.0 + 48 / 22), effort_limit=88.0)
MOTOR_7520_22 = MotorCfg((0.489e-4, 0.109e-4, 0.738e-4), (1.0, 4.5, 5.0), effort_limit=139.0)
MOTOR_4010 = MotorCfg((0.068e-4, 0.0, 0.0), (1.0, 5.0, 5.0), effort_limit=5.0)

NATURAL_FREQUENCY_HZ = 10.0
DAMPING_RATIO = 2.0
LINKAGE_FACTOR = 2.0  # a 4-bar joint is driven by two motors
ACTION_SCALE_FACTOR = 0.25  # a unit action asks for a quarter of the peak torque's worth of position error

G1_JOINT_NAMES = (
  "left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint",
  "left_knee_joint", "left_ankle_pitch_joint", "left_ankle_roll_joint",
  "right_hip_pitch_joint", "right_hip_roll_joint", "right_hip_yaw_joint",
  "right_knee_joint", "right_ankle_pitch_joint", "right_ankle_roll_joint",
  "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint",
  "left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint",
  "left_elbow_joint", "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint",
  "right_shoulder_pitch_joint", "right_shoulder_roll_joint", "right_shoulder_yaw_joint",
  "right_elbow_joint", "right_wrist_roll_joint", "right_wrist_pitch_joint", "right_wrist_yaw_joint",
)
"""The 29 hinge joints in model order."""

# Joint groups as exact names (valid name patterns too), each in model order.
G1_LEG_JOINTS = G1_JOINT_NAMES[0:12]
G1_WAIST_JOINTS = G1_JOINT_NAMES[12:15]
G1_LEFT_ARM_JOINTS = G1_JOINT_NAMES[15:22]
G1_RIGHT_ARM_JOINTS = G1_JOINT_NAMES[22:29]
G1_ARM_JOINTS = G1_LEFT_ARM_JOINTS + G1_RIGHT_ARM_JOINTS

# (joint patterns, motor, how many motors drive each joint)
_DRIVES: tuple[tuple[tuple[str, ...], MotorCfg, float], ...] = (
  ((".*_hip_pitch_joint", ".*_hip_yaw_joint", "waist_yaw_joint"), MOTOR_7520_14, 1.0),
  ((".*_hip_roll_joint", ".*_knee_joint"), MOTOR_7520_22, 1.0),
  ((".*_shoulder_.*_joint", ".*_elbow_joint", ".*_wrist_roll_joint"), MOTOR_5020, 1.0),
  ((".*_wrist_pitch_joint", ".*_wrist_yaw_joint"), MOTOR_4010, 1.0),
  (("waist_pitch_joint", "waist_roll_joint", ".*_ankle_.*_joint"), MOTOR_5020, LINKAGE_FACTOR),
)

G1_HOME_JOINT_POS = {
  ".*_hip_pitch_joint": -0.312,
  ".*_knee_joint": 0.669,
  ".*_ankle_pitch_joint": -0.363,
  ".*_shoulder_pitch_joint": 0.2,
  "left_shoulder_roll_joint": 0.2,
  "right_shoulder_roll_joint": -0.2,
  ".*_elbow_joint": 0.6,
}
"""Knees bent, upper arms slightly out and back, forearms lowered; joints not listed are at zero."""

G1_HOME_PELVIS_HEIGHT = 0.757
"""Pelvis height at which the home pose's feet rest on z = 0 (from standing_pelvis_height; a test checks it)."""

_FOOT_GEOMS = r"(left|right)_foot\d_collision"


def g1_xml_path() -> Path:
  return assets_dir() / "unitree_g1" / "g1.xml"


def pd_gains(armature: float) -> tuple[float, float]:
  """(kp, kd) that make a joint of this inertia a 10 Hz oscillator with damping ratio 2."""
  omega = 2.0 * math.pi * NATURAL_FREQUENCY_HZ
  return armature * omega**2, 2.0 * DAMPING_RATIO * armature * omega


def g1_actuators() -> tuple[ActuatorCfg, ...]:
  actuators = []
  for patterns, motor, motors_per_joint in _DRIVES:
    armature = motor.armature * motors_per_joint
    kp, kd = pd_gains(armature)
    actuators.append(
      ActuatorCfg(
        joint_names=patterns, stiffness=kp, damping=kd, effort_limit=motor.effort_limit * motors_per_joint,
        armature=armature,
      )
    )
  return tuple(actuators)


G1_ACTION_SCALE = {
  pattern: ACTION_SCALE_FACTOR * actuator.effort_limit / actuator.stiffness
  for actuator in g1_actuators()
  for pattern in actuator.joint_names
}
"""Joint pattern -> radians per unit action."""


def g1_action_scale(joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> dict[str, float]:
  """Radians per unit action for the given joints (exact names): a scale dict that matches only them."""
  per_joint = resolve_values(G1_ACTION_SCALE, G1_JOINT_NAMES, "joint")
  unknown = sorted(set(joint_names) - set(G1_JOINT_NAMES))
  if unknown:
    raise ValueError(f"{unknown} are not G1 joints; joints: {list(G1_JOINT_NAMES)}")
  return {name: per_joint[i] for i, name in enumerate(G1_JOINT_NAMES) if name in joint_names}


def g1_entity(pelvis_height: float = G1_HOME_PELVIS_HEIGHT) -> EntityCfg:
  """The G1 with PD servos on all 29 joints, starting in the knees-bent home pose on the ground."""
  return EntityCfg(
    xml_path=g1_xml_path(),
    init_state=InitialStateCfg(pos=(0.0, 0.0, pelvis_height), joint_pos=dict(G1_HOME_JOINT_POS)),
    actuators=g1_actuators(),
  )


def standing_pelvis_height(joint_pos: dict[str, float] = G1_HOME_JOINT_POS) -> float:
  """Pelvis height that puts the lowest point of the foot collision capsules on z = 0 for this pose."""
  model = mujoco.MjModel.from_xml_path(str(g1_xml_path()))
  data = mujoco.MjData(model)
  hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
  names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hinges]
  for index, value in resolve_values(joint_pos, names, "joint").items():
    data.qpos[model.jnt_qposadr[hinges[index]]] = value
  data.qpos[2] = 0.0  # the free joint comes first: qpos[0:3] is the pelvis position
  mujoco.mj_forward(model, data)
  lowest = math.inf
  for g in range(model.ngeom):
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
    if not re.fullmatch(_FOOT_GEOMS, name):
      continue
    if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
      raise ValueError(f"foot geom {name!r} is not a capsule; standing_pelvis_height only handles capsules")
    axis_z = abs(data.geom_xmat[g].reshape(3, 3)[2, 2])
    radius, half_length = model.geom_size[g, 0], model.geom_size[g, 1]
    lowest = min(lowest, data.geom_xpos[g, 2] - axis_z * half_length - radius)
  if not math.isfinite(lowest):
    raise ValueError(f"no foot collision geoms match {_FOOT_GEOMS!r}")
  return float(-lowest)
