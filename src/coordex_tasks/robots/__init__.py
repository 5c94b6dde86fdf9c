"""Robot descriptions shared by tasks."""

from coordex_tasks.robots.g1 import (
  G1_ACTION_SCALE,
  G1_ARM_JOINTS,
  G1_HOME_JOINT_POS,
  G1_HOME_PELVIS_HEIGHT,
  G1_JOINT_NAMES,
  G1_LEFT_ARM_JOINTS,
  G1_LEG_JOINTS,
  G1_RIGHT_ARM_JOINTS,
  G1_WAIST_JOINTS,
  g1_action_scale,
  g1_entity,
)

__all__ = [
  "G1_ACTION_SCALE",
  "G1_ARM_JOINTS",
  "G1_HOME_JOINT_POS",
  "G1_HOME_PELVIS_HEIGHT",
  "G1_JOINT_NAMES",
  "G1_LEFT_ARM_JOINTS",
  "G1_LEG_JOINTS",
  "G1_RIGHT_ARM_JOINTS",
  "G1_WAIST_JOINTS",
  "g1_action_scale",
  "g1_entity",
]
