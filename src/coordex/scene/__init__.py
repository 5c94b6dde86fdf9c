"""Scene composition: entity configs -> one MjSpec -> compiled model with name-resolved indices."""

from coordex.scene.scene import Entity, Scene, SensorSlice
from coordex.scene.scene_cfg import (
  ActuatorCfg,
  AttachmentCfg,
  ContactSensorCfg,
  EntityCfg,
  InitialStateCfg,
  SceneCfg,
)

__all__ = [
  "ActuatorCfg",
  "AttachmentCfg",
  "ContactSensorCfg",
  "Entity",
  "EntityCfg",
  "InitialStateCfg",
  "Scene",
  "SceneCfg",
  "SensorSlice",
]
