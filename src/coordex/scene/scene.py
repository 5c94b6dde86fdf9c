"""A compiled scene and, per entity, the index tables that terms use to slice the state tensors."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from coordex.scene.builder import build_spec, compile_spec
from coordex.scene.names import UnknownName, resolve_names, resolve_values
from coordex.scene.scene_cfg import EntityCfg, SceneCfg

_HINGE_OR_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True)
class SensorSlice:
  """Where one sensor's values sit in sensordata: columns [adr, adr + dim)."""

  adr: int
  dim: int


@dataclass(frozen=True)
class JointColumns:
  """A joint selection as device index tensors."""

  index: torch.Tensor
  """Positions among the entity's joints (columns of default_joint_pos, joint_limits)."""
  qpos: torch.Tensor
  """Columns of sim.qpos."""
  dof: torch.Tensor
  """Columns of sim.qvel / sim.qacc."""


class Entity:
  """Index tables of one entity in the compiled model (global ids; local names without prefix).

  Joint arrays cover the entity's hinge and slide joints in model order; a free root joint, if any,
  is described separately by root_qpos_adr (7 values: pos, quat wxyz) and root_dof_adr (6: lin, ang).
  nominal_joint_pos (num_joints,) is the configured home pose; default_joint_pos (num_envs,
  num_joints) starts equal to it and is what actions and observations are relative to.
  """

  def __init__(self, name: str, cfg: EntityCfg, mjm: mujoco.MjModel, device: torch.device, num_envs: int):
    self.name = name
    self.cfg = cfg
    self._lookups: dict[tuple, object] = {}
    prefix = f"{name}/"

    def owned(obj: mujoco.mjtObj, count: int) -> tuple[list[int], list[str]]:
      ids, names = [], []
      for i in range(count):
        full = mujoco.mj_id2name(mjm, obj, i) or ""
        if full.startswith(prefix):
          ids.append(i)
          names.append(full[len(prefix):])
      return ids, names

    body_ids, self.body_names = owned(mujoco.mjtObj.mjOBJ_BODY, mjm.nbody)
    site_ids, self.site_names = owned(mujoco.mjtObj.mjOBJ_SITE, mjm.nsite)
    geom_ids, self.geom_names = owned(mujoco.mjtObj.mjOBJ_GEOM, mjm.ngeom)
    jnt_ids, jnt_names = owned(mujoco.mjtObj.mjOBJ_JOINT, mjm.njnt)
    act_ids, self.actuator_names = owned(mujoco.mjtObj.mjOBJ_ACTUATOR, mjm.nu)
    if not body_ids:
      raise ValueError(f"entity {name!r} has no named bodies in the compiled scene (give its bodies names)")

    free = [j for j in jnt_ids if mjm.jnt_type[j] == int(mujoco.mjtJoint.mjJNT_FREE)]
    joints = [(j, n) for j, n in zip(jnt_ids, jnt_names) if mjm.jnt_type[j] in _HINGE_OR_SLIDE]
    self.joint_names = [n for _, n in joints]
    self.is_floating = bool(free)
    self.root_body_id = body_ids[0]
    self.root_qpos_adr = int(mjm.jnt_qposadr[free[0]]) if free else None
    self.root_dof_adr = int(mjm.jnt_dofadr[free[0]]) if free else None

    as_index = lambda values: torch.tensor(values, dtype=torch.long, device=device)  # noqa: E731
    self.body_ids = as_index(body_ids)
    self.site_ids = as_index(site_ids)
    self.site_body_ids = as_index([int(mjm.site_bodyid[i]) for i in site_ids])
    self.geom_ids = as_index(geom_ids)
    self.joint_ids = as_index([j for j, _ in joints])
    self.joint_qpos_adr = as_index([int(mjm.jnt_qposadr[j]) for j, _ in joints])
    self.joint_dof_adr = as_index([int(mjm.jnt_dofadr[j]) for j, _ in joints])
    self.actuator_ids = as_index(act_ids)
    # For each actuator, the position of its joint among this entity's joints.
    joint_pos_of = {j: k for k, (j, _) in enumerate(joints)}
    self.actuator_joint_index = as_index([joint_pos_of.get(int(mjm.actuator_trnid[a, 0]), -1) for a in act_ids])
    self.joint_limits = torch.tensor(
      np.array([mjm.jnt_range[j] for j, _ in joints]).reshape(-1, 2), dtype=torch.float32, device=device
    )
    self.nominal_joint_pos, self.default_root_pose = self._default_state(mjm, cfg, device)
    # Per world, so that calibration-offset randomization can move one world's zero pose.
    self.default_joint_pos = self.nominal_joint_pos.repeat(num_envs, 1)

  def _default_state(self, mjm: mujoco.MjModel, cfg: EntityCfg, device: torch.device):
    joint_pos = mjm.qpos0[self.joint_qpos_adr.cpu().numpy()].astype(np.float64)
    for i, value in resolve_values(_home_joint_pos(cfg), self.joint_names, "joint").items():
      joint_pos[i] = value
    root = np.array([*cfg.init_state.pos, *cfg.init_state.quat], dtype=np.float64)
    return (
      torch.tensor(joint_pos, dtype=torch.float32, device=device),
      torch.tensor(root, dtype=torch.float32, device=device),
    )

  # Name lookups return positions among this entity's joints / bodies / sites / geoms / actuators.
  # Terms call them every step, so results are cached per pattern tuple.
  def find_joints(self, patterns: str | tuple[str, ...]) -> tuple[list[int], list[str]]:
    return self._find("joint", patterns, self.joint_names)

  def find_bodies(self, patterns: str | tuple[str, ...]) -> tuple[list[int], list[str]]:
    return self._find("body", patterns, self.body_names)

  def find_sites(self, patterns: str | tuple[str, ...]) -> tuple[list[int], list[str]]:
    return self._find("site", patterns, self.site_names)

  def find_geoms(self, patterns: str | tuple[str, ...]) -> tuple[list[int], list[str]]:
    return self._find("geom", patterns, self.geom_names)

  def find_actuators(self, patterns: str | tuple[str, ...]) -> tuple[list[int], list[str]]:
    return self._find("actuator", patterns, self.actuator_names)

  def joint_columns(self, patterns: str | tuple[str, ...] | None) -> JointColumns:
    """Device index tensors of a joint selection (None: all joints), cached: terms call this every step."""
    key = ("columns", patterns if patterns is None or isinstance(patterns, str) else tuple(patterns))
    if key not in self._lookups:
      if patterns is None:
        index = torch.arange(len(self.joint_names), device=self.joint_qpos_adr.device)
      else:
        index = torch.tensor(self.find_joints(patterns)[0], dtype=torch.long, device=self.joint_qpos_adr.device)
      self._lookups[key] = JointColumns(index, self.joint_qpos_adr[index], self.joint_dof_adr[index])
    return self._lookups[key]

  def body_index(self, patterns: str | tuple[str, ...]) -> torch.Tensor:
    """Model body ids of the matching bodies as a cached device tensor (no host copy per call)."""
    return self._model_ids("body", patterns, self.body_ids, self.find_bodies)

  def site_index(self, patterns: str | tuple[str, ...]) -> torch.Tensor:
    """Model site ids of the matching sites as a cached device tensor (no host copy per call)."""
    return self._model_ids("site", patterns, self.site_ids, self.find_sites)

  def site_body_index(self, patterns: str | tuple[str, ...]) -> torch.Tensor:
    """Model body ids of the bodies that hold the matching sites, in the sites' order (cached)."""
    return self._model_ids("site body", patterns, self.site_body_ids, self.find_sites)

  def joint_actuators(self, joints: list[int], purpose: str = "") -> torch.Tensor:
    """Model actuator ids driving the joints `joints` (positions among joint_names), in that order.
    Joints without an actuator raise ValueError naming them (and `purpose`, e.g. ' to hold them')."""
    act_of_joint = {int(j): a for a, j in enumerate(self.actuator_joint_index.tolist())}
    missing = [self.joint_names[j] for j in joints if int(j) not in act_of_joint]
    if missing:
      raise ValueError(f"joints {missing} of {self.name!r} have no actuator{purpose}; declare an ActuatorCfg for them")
    return self.actuator_ids[[act_of_joint[int(j)] for j in joints]]

  def geom_index(self, patterns: str | tuple[str, ...]) -> torch.Tensor:
    """Model geom ids of the matching geoms as a cached device tensor (no host copy per call)."""
    return self._model_ids("geom", patterns, self.geom_ids, self.find_geoms)

  def _model_ids(self, kind: str, patterns, table: torch.Tensor, find) -> torch.Tensor:
    key = (f"{kind} ids", patterns if isinstance(patterns, str) else tuple(patterns))
    if key not in self._lookups:
      local, _ = find(patterns)
      self._lookups[key] = table[torch.tensor(local, dtype=torch.long, device=table.device)]
    return self._lookups[key]

  def _find(self, kind: str, patterns: str | tuple[str, ...], names: list[str]) -> tuple[list[int], list[str]]:
    key = (kind, patterns if isinstance(patterns, str) else tuple(patterns))
    if key not in self._lookups:
      self._lookups[key] = resolve_names(patterns, names, f"{kind} of {self.name!r}")
    return self._lookups[key]


def _home_joint_pos(cfg: EntityCfg) -> dict[str, float]:
  """The entity's home joint patterns, after those of its attachments (a hand's open pose, say)."""
  merged: dict[str, float] = {}
  for attachment in cfg.attachments:
    merged.update(_home_joint_pos(attachment.entity))
  merged.update(cfg.init_state.joint_pos)
  return merged


class Scene:
  """The compiled MuJoCo model of one world, its entities and its sensors."""

  def __init__(self, cfg: SceneCfg, device: torch.device):
    self.cfg = cfg
    self.spec = build_spec(cfg)
    self.mj_model = compile_spec(self.spec)
    self.entities = {
      name: Entity(name, ecfg, self.mj_model, device, cfg.num_envs) for name, ecfg in cfg.entities.items()
    }
    self._sensors = {
      mujoco.mj_id2name(self.mj_model, mujoco.mjtObj.mjOBJ_SENSOR, i): SensorSlice(
        int(self.mj_model.sensor_adr[i]), int(self.mj_model.sensor_dim[i])
      )
      for i in range(self.mj_model.nsensor)
    }
    self.default_qpos = self._default_qpos(device)
    self.device = device
    self._nominal: dict[str, torch.Tensor] = {}
    ground = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    self.ground_geom_id: int | None = ground if ground >= 0 else None

  def __getitem__(self, name: str) -> Entity:
    if name not in self.entities:
      raise UnknownName(f"scene has no entity {name!r}; entities: {list(self.entities)}")
    return self.entities[name]

  def sensor(self, name: str) -> SensorSlice:
    if name not in self._sensors:
      raise UnknownName(f"scene has no sensor {name!r}; sensors: {list(self._sensors)}")
    return self._sensors[name]

  def nominal(self, field: str) -> torch.Tensor:
    """A compiled model field (body_mass, actuator_gainprm, ...) as a cached float32 device tensor:
    the values that randomization events scale, read without a host copy per call."""
    if field not in self._nominal:
      if not hasattr(self.mj_model, field):
        raise AttributeError(f"MjModel has no field {field!r}")
      self._nominal[field] = torch.as_tensor(getattr(self.mj_model, field), dtype=torch.float32, device=self.device)
    return self._nominal[field]

  def _default_qpos(self, device: torch.device) -> torch.Tensor:
    qpos = torch.tensor(self.mj_model.qpos0, dtype=torch.float32, device=device)
    for entity in self.entities.values():
      qpos[entity.joint_qpos_adr] = entity.nominal_joint_pos
      if entity.is_floating:
        qpos[entity.root_qpos_adr : entity.root_qpos_adr + 7] = entity.default_root_pose
    return qpos
