"""Compose one world's MjSpec from a SceneCfg: entities, their PD actuators, attachments, sensors."""

from __future__ import annotations

import sys

import mujoco

from coordex.scene.names import resolve_names
from coordex.scene.scene_cfg import ContactSensorCfg, EntityCfg, SceneCfg

_REDUCE = {"mindist": 1, "maxforce": 2, "netforce": 3}
_FOUND_AND_FORCE = 1 | 2  # mjtConDataField bits: found, force


def build_spec(cfg: SceneCfg) -> mujoco.MjSpec:
  """The whole scene as an MjSpec; element names are prefixed '<entity>/'."""
  if not cfg.entities:
    raise ValueError("scene.entities is empty: a scene needs at least one entity (a robot or object)")
  spec = mujoco.MjSpec()
  spec.modelname = "coordex_scene"
  spec.compiler.autolimits = True
  spec.worldbody.add_light(
    name="sun", pos=(0, 0, 3.0), dir=(0, 0, -1), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False
  )
  if cfg.ground:
    _add_ground(spec, cfg.ground_friction)
  for name, entity in cfg.entities.items():
    if "/" in name:
      raise ValueError(f"entity name {name!r} must not contain '/', which separates prefix and element names")
    child = entity_spec(entity)
    frame = spec.worldbody.add_frame()
    if not _has_free_root(child):
      frame.pos = entity.init_state.pos
      frame.quat = entity.init_state.quat
    spec.attach(child, prefix=f"{name}/", frame=frame)
  for sensor in cfg.contact_sensors:
    _add_contact_sensor(spec, sensor, cfg)
  if cfg.option_fn is not None:
    cfg.option_fn(spec)
  return spec


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
  """Compile, turning MuJoCo's terse errors into ones that say which scene failed."""
  try:
    return spec.compile()
  except ValueError as err:
    raise ValueError(f"the composed scene does not compile in MuJoCo: {err}") from None


def entity_spec(cfg: EntityCfg) -> mujoco.MjSpec:
  """Load an entity, replace its actuators with the configured PD servos and mount attachments."""
  spec = cfg.load_spec()
  if not cfg.keep_file_actuators:
    for actuator in list(spec.actuators):
      spec.delete(actuator)
  _add_pd_actuators(spec, cfg)
  for attachment in cfg.attachments:
    child = entity_spec(attachment.entity)
    if _has_free_root(child):
      raise ValueError("an attached entity must have a fixed root; remove its free joint")
    parent = spec.body(attachment.parent_body)
    if parent is None:
      raise ValueError(
        f"attachment parent body {attachment.parent_body!r} does not exist; bodies: {[b.name for b in spec.bodies]}"
      )
    for geom_name in attachment.remove_geoms:
      spec.delete(_require(spec.geom(geom_name), "geom", geom_name))
    for site_name in attachment.remove_sites:
      spec.delete(_require(spec.site(site_name), "site", site_name))
    frame = parent.add_frame(pos=attachment.pos, quat=attachment.quat)
    _attach_unprefixed(spec, child, frame)
    for body_a, body_b in attachment.exclude_contacts:
      spec.add_exclude(bodyname1=body_a, bodyname2=body_b)
  return spec


def _attach_unprefixed(spec: mujoco.MjSpec, child: mujoco.MjSpec, frame) -> None:
  """Attach with an empty prefix, so an attached hand keeps its own names. MuJoCo warns that such a
  model may not save to XML correctly; coordex never saves it, so that one warning (printed on every
  env build, with nothing a user could do) is dropped here. Any other warning is passed on."""
  previous = mujoco.get_mju_user_warning()

  def handler(message: str) -> None:
    if "empty prefix" in message:
      return
    if previous is not None:
      previous(message)
    else:
      print(f"WARNING: {message}", file=sys.stderr)

  mujoco.set_mju_user_warning(handler)
  try:
    spec.attach(child, frame=frame, prefix="")
  finally:
    mujoco.set_mju_user_warning(previous)


def _add_pd_actuators(spec: mujoco.MjSpec, cfg: EntityCfg) -> None:
  joints = [j for j in spec.joints if j.type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)]
  names = [j.name for j in joints]
  group_of: dict[int, int] = {}
  for group_index, group in enumerate(cfg.actuators):
    ids, _ = resolve_names(group.joint_names, names, "joint")
    for i in ids:
      group_of[i] = group_index  # a later group overrides an earlier one for the same joint
  for i in sorted(group_of):  # model joint order: actuator order is predictable
    joint, group = joints[i], cfg.actuators[group_of[i]]
    actuator = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    actuator.set_to_position(kp=group.stiffness, kv=group.damping)
    if group.effort_limit is not None:
      actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
      actuator.forcerange = (-group.effort_limit, group.effort_limit)
    if group.armature is not None:
      joint.armature = group.armature
    if group.frictionloss is not None:
      joint.frictionloss = group.frictionloss


def _add_ground(spec: mujoco.MjSpec, friction: tuple[float, float, float]) -> None:
  texture = spec.add_texture(
    name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
    rgb1=(0.25, 0.3, 0.35), rgb2=(0.35, 0.4, 0.45), width=512, height=512,
  )
  material = spec.add_material(name="grid", texrepeat=(8, 8), reflectance=0.1)
  material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
  spec.worldbody.add_geom(
    name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(0.0, 0.0, 0.05), material="grid", friction=friction,
  )


def _add_contact_sensor(spec: mujoco.MjSpec, sensor: ContactSensorCfg, cfg: SceneCfg) -> None:
  if sensor.reduce not in _REDUCE:
    raise ValueError(f"contact sensor {sensor.name!r}: reduce={sensor.reduce!r}; choose one of {list(_REDUCE)}")
  entity, _, body = sensor.body.partition("/")
  if not body or entity not in cfg.entities:
    raise ValueError(
      f"contact sensor {sensor.name!r}: body must be '<entity>/<body>' with an entity of {list(cfg.entities)}, "
      f"got {sensor.body!r}"
    )
  _require(spec.body(sensor.body), "body", sensor.body)
  kwargs = dict(
    name=sensor.name, type=mujoco.mjtSensor.mjSENS_CONTACT,
    objtype=mujoco.mjtObj.mjOBJ_XBODY if sensor.subtree else mujoco.mjtObj.mjOBJ_BODY, objname=sensor.body,
    intprm=[_FOUND_AND_FORCE, _REDUCE[sensor.reduce], 1],
  )
  if sensor.other_body is not None:
    _require(spec.body(sensor.other_body), "body", sensor.other_body)
    reftype = mujoco.mjtObj.mjOBJ_XBODY if sensor.other_subtree else mujoco.mjtObj.mjOBJ_BODY
    kwargs.update(reftype=reftype, refname=sensor.other_body)
  spec.add_sensor(**kwargs)


def _has_free_root(spec: mujoco.MjSpec) -> bool:
  root = spec.worldbody.first_body()
  return root is not None and any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in root.joints)


def _require(element, kind: str, name: str):
  if element is None:
    raise ValueError(f"{kind} {name!r} does not exist in the scene")
  return element
