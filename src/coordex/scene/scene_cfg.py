"""Declarative description of what is in a scene: entities, their actuators, attachments, sensors."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco


@dataclass
class ActuatorCfg:
  """PD position actuators on every joint whose name fully matches one of `joint_names` (regex)."""

  joint_names: tuple[str, ...]
  """Regex patterns, matched against the entity's own joint names."""
  stiffness: float
  """Proportional gain kp [N m / rad]."""
  damping: float
  """Derivative gain kd [N m s / rad]."""
  effort_limit: float | None = None
  """Actuator force limit [N m]; None: unlimited."""
  armature: float | None = None
  """Reflected rotor inertia added to the joint [kg m^2]; None: keep the file's value."""
  frictionloss: float | None = None
  """Dry joint friction [N m]; None: keep the file's value."""


@dataclass
class InitialStateCfg:
  """Where an entity starts before reset events perturb it."""

  pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
  """Root position: the free joint's position, or the mount position of a fixed-base entity."""
  quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
  """Root orientation (w, x, y, z)."""
  joint_pos: dict[str, float] = field(default_factory=dict)
  """Regex pattern -> joint position; joints not matched keep the model's qpos0."""


@dataclass
class ContactSensorCfg:
  """A MuJoCo contact sensor: found flag and net contact force of a body against others."""

  name: str
  """Sensor name (unique in the scene)."""
  body: str
  """Full body name, '<entity>/<body>' (e.g. 'robot/left_ankle_roll_link')."""
  subtree: bool = False
  """Match the whole subtree of `body`, not only its own geoms."""
  other_body: str | None = None
  """Full name of the only counterpart body counted (None: anything); 'world' is the ground and static geoms."""
  other_subtree: bool = True
  """Count other_body's whole subtree; False counts only its own geoms (other_body='world': the ground only)."""
  reduce: str = "netforce"
  """How several contacts are combined: netforce, maxforce or mindist."""


@dataclass
class AttachmentCfg:
  """Another entity attached rigidly to a body of this one (e.g. a hand on a wrist)."""

  entity: EntityCfg
  """What is attached; its root must have no free joint. Its init_state.joint_pos joins the parent's
  home pose (the parent's own patterns win); its init_state pos/quat are unused (see pos, quat here)."""
  parent_body: str
  """Body on the parent entity that carries the mount frame."""
  pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
  """Mount frame position in the parent body frame."""
  quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
  """Mount frame orientation (w, x, y, z) in the parent body frame."""
  remove_geoms: tuple[str, ...] = ()
  """Geoms of the parent deleted before attaching (the part the attachment replaces)."""
  remove_sites: tuple[str, ...] = ()
  """Sites of the parent deleted before attaching."""
  exclude_contacts: tuple[tuple[str, str], ...] = ()
  """(parent body, child body) pairs whose contacts are ignored (parts overlapping at the mount)."""


@dataclass
class EntityCfg:
  """A robot or object loaded from MJCF (or built in code) and placed in the scene."""

  xml_path: str | Path | None = None
  """MJCF file of the entity; its mesh paths are resolved relative to it."""
  spec_fn: Callable[[], mujoco.MjSpec] | None = None
  """Alternative to xml_path: a function returning a fresh MjSpec."""
  init_state: InitialStateCfg = field(default_factory=InitialStateCfg)
  """Default pose that resets return to."""
  actuators: tuple[ActuatorCfg, ...] = ()
  """PD position actuator groups; joints without one are passive."""
  attachments: tuple[AttachmentCfg, ...] = ()
  """Entities mounted on this one's bodies."""
  keep_file_actuators: bool = False
  """Keep actuators declared in the MJCF (e.g. a hand's own position servos)."""

  def load_spec(self) -> mujoco.MjSpec:
    """A fresh MjSpec of this entity, with a clear error when its source is missing."""
    if (self.xml_path is None) == (self.spec_fn is None):
      raise ValueError("an EntityCfg needs exactly one of xml_path or spec_fn")
    if self.spec_fn is not None:
      return self.spec_fn()
    path = Path(self.xml_path)
    if not path.is_file():
      raise FileNotFoundError(
        f"entity description {path} does not exist; the robot and object files live under assets/ "
        "in the repository (reinstall with `pip install -e .` from a full checkout)"
      )
    return mujoco.MjSpec.from_file(str(path))


@dataclass
class SceneCfg:
  """Entities, ground and sensors, replicated once per world."""

  num_envs: int = 1
  """Number of parallel worlds."""
  entities: dict[str, EntityCfg] = field(default_factory=dict)
  """Entity name -> config; names prefix every element of the entity ('robot/left_knee_joint')."""
  ground: bool = True
  """Add a flat ground plane (geom 'ground') and a light."""
  ground_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
  """Sliding, torsional and rolling friction of the ground."""
  contact_sensors: tuple[ContactSensorCfg, ...] = ()
  """Contact sensors; their data appears under scene.sensor(name)."""
  option_fn: Callable[[mujoco.MjSpec], None] | None = None
  """Optional last edit of the composed spec (extra geoms, defaults) before compiling."""

  def __post_init__(self) -> None:
    if self.num_envs < 1:
      raise ValueError(f"scene.num_envs must be at least 1 world, got {self.num_envs}")
