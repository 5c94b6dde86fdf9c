"""Entity configs of the task objects: a bottle, a cube, two tables and a fridge with a hinged door.

The geometry lives in assets/objects/*.xml; the constants here repeat the dimensions that layouts and
task terms need (heights to place objects, the door's range), and a test checks they match the files.
Fixed objects (tables, fridge) are mounted at init_state.pos with their origin on the floor; free
objects (bottle, cube) start with their centre at init_state.pos.
"""

from __future__ import annotations

import math
from pathlib import Path

from coordex.assets import assets_dir
from coordex.scene import EntityCfg, InitialStateCfg

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)

BOTTLE_RADIUS = 0.0325
"""Bottle radius [m] (6.5 cm diameter)."""
BOTTLE_HEIGHT = 0.22
"""Bottle height [m]; its origin is at half this height."""
BOTTLE_MASS = 0.35
"""Bottle mass [kg]."""

CUBE_SIZE = 0.055
"""Cube edge length [m]."""
CUBE_MASS = 0.15
"""Cube mass [kg]."""

SIDE_TABLE_HEIGHT = 0.65
"""Height of the side table's top surface [m]."""
SIDE_TABLE_HALF_EXTENTS = (0.2, 0.2)
"""Half sizes (x, y) of the side table's top [m]."""

PICK_TABLE_HEIGHT = 0.60
"""Height of the pick table's top surface [m]."""
PICK_TABLE_HALF_EXTENTS = (0.25, 0.4)
"""Half sizes (x, y) of the pick table's top [m]."""

FRIDGE_HALF_EXTENTS = (0.3, 0.3, 0.65)
"""Half sizes (x, y, z) of the fridge cabinet [m]; the door adds 4.5 cm in front (-x)."""
FRIDGE_DOOR_RANGE = (0.0, math.radians(110.0))
"""Hinge range of the fridge door [rad]: 0 closed, positive open."""
FRIDGE_HANDLE_OFFSET = (-0.41, -0.23, 0.90)
"""Handle grasp point relative to the fridge origin with the door closed [m]."""


def objects_dir() -> Path:
  return assets_dir() / "objects"


def _entity(file: str, pos: Vec3, quat: Quat) -> EntityCfg:
  return EntityCfg(xml_path=objects_dir() / file, init_state=InitialStateCfg(pos=pos, quat=quat))


def bottle(pos: Vec3 = (0.0, 0.0, BOTTLE_HEIGHT / 2), quat: Quat = IDENTITY) -> EntityCfg:
  """A free 6.5 cm x 22 cm, 0.35 kg cylinder (body 'body', sites 'center' and 'bottom'), upright by default."""
  return _entity("bottle.xml", pos, quat)


def cube(pos: Vec3 = (0.0, 0.0, CUBE_SIZE / 2), quat: Quat = IDENTITY) -> EntityCfg:
  """A free 5.5 cm, 0.15 kg cube (body 'body', site 'center')."""
  return _entity("cube.xml", pos, quat)


def side_table(pos: Vec3 = (0.0, 0.0, 0.0), quat: Quat = IDENTITY) -> EntityCfg:
  """A fixed 0.40 x 0.40 m table, top at 0.65 m (body 'table', geom 'top', site 'top_center')."""
  return _entity("side_table.xml", pos, quat)


def pick_table(pos: Vec3 = (0.0, 0.0, 0.0), quat: Quat = IDENTITY) -> EntityCfg:
  """A fixed 0.50 x 0.80 m table, top at 0.60 m (body 'table', geom 'top', site 'top_center')."""
  return _entity("pick_table.xml", pos, quat)


def fridge(pos: Vec3 = (0.0, 0.0, 0.0), quat: Quat = IDENTITY, door_angle: float = 0.0) -> EntityCfg:
  """A fixed 1.30 m fridge facing -x whose door swings on joint 'hinge' (bodies 'cabinet' and 'door',
  geom 'handle', site 'handle_grasp'); door_angle [rad] is where the door starts."""
  lo, hi = FRIDGE_DOOR_RANGE
  if not lo <= door_angle <= hi:
    raise ValueError(f"fridge door_angle {door_angle} rad is outside the hinge range [{lo}, {hi:.3f}]")
  entity = _entity("fridge.xml", pos, quat)
  entity.init_state.joint_pos = {"hinge": door_angle}
  return entity
