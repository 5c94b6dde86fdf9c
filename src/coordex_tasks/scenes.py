"""Scenes of the three CoorDex tasks: the robot and the objects it works with, laid out as in the paper.

The robot starts at its layout's position facing +x, on its own standing height (init_state.pos z).
Each layout is a frozen dataclass so that tasks can read where objects were put (e.g. to randomize
around it) and tests can check reachability against the same numbers.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from coordex.scene import EntityCfg, SceneCfg
from coordex_tasks.objects import (
  BOTTLE_HEIGHT,
  CUBE_SIZE,
  PICK_TABLE_HEIGHT,
  SIDE_TABLE_HEIGHT,
  bottle,
  cube,
  fridge,
  pick_table,
  side_table,
)


@dataclass(frozen=True)
class WalkGrabLayout:
  """WalkGrab: a bottle on a side table to the right of the walking line, about 2 m ahead."""

  robot_xy: tuple[float, float] = (0.0, 0.0)
  """Robot start on the floor [m]; it walks along +x."""
  table_xy: tuple[float, float] = (2.0, -0.5)
  """Side table centre [m]: its inner edge is 0.30 m right of the walking line, clear of the legs and arm swing."""
  bottle_xy: tuple[float, float] = (2.0, -0.37)
  """Bottle axis [m]: 3.75 cm in from the table's inner edge, 14 cm right of where the right palm hangs at home."""


@dataclass(frozen=True)
class OpenFridgeLayout:
  """OpenFridge: the robot stands facing the closed fridge with the handle in front of its right hand."""

  robot_xy: tuple[float, float] = (0.0, 0.0)
  """Robot start on the floor [m], facing +x."""
  fridge_xy: tuple[float, float] = (0.75, 0.05)
  """Fridge origin [m]: puts the handle 0.34 m ahead of the pelvis and 0.18 m to its right."""
  door_angle: float = 0.0
  """Initial door angle [rad] (0: closed)."""


@dataclass(frozen=True)
class WalkPickTurnLayout:
  """WalkPickTurn: a cube on a table about 1.6 m ahead, slightly right of the walking line."""

  robot_xy: tuple[float, float] = (0.0, 0.0)
  """Robot start on the floor [m], facing +x; it turns 180 deg after the pick."""
  table_xy: tuple[float, float] = (1.75, 0.0)
  """Pick table centre [m]: its near edge is 1.5 m ahead, leaving a short walk to stop at."""
  cube_xy: tuple[float, float] = (1.62, -0.15)
  """Cube centre [m]: 12 cm in from the near edge, in front of the right shoulder."""


def _placed_robot(robot: EntityCfg, xy: tuple[float, float]) -> EntityCfg:
  """A copy of the robot config standing at xy on its own pelvis height, facing +x."""
  init = dataclasses.replace(robot.init_state, pos=(xy[0], xy[1], robot.init_state.pos[2]), quat=(1.0, 0.0, 0.0, 0.0))
  return dataclasses.replace(robot, init_state=init)


def walkgrab_scene(robot: EntityCfg, num_envs: int, layout: WalkGrabLayout = WalkGrabLayout()) -> SceneCfg:
  """Entities 'robot', 'side_table' and 'bottle' (standing upright on the table)."""
  return SceneCfg(
    num_envs=num_envs,
    entities={
      "robot": _placed_robot(robot, layout.robot_xy),
      "side_table": side_table(pos=(*layout.table_xy, 0.0)),
      "bottle": bottle(pos=(*layout.bottle_xy, SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2)),
    },
  )


def openfridge_scene(robot: EntityCfg, num_envs: int, layout: OpenFridgeLayout = OpenFridgeLayout()) -> SceneCfg:
  """Entities 'robot' and 'fridge' (door on joint 'fridge/hinge', handle site 'fridge/handle_grasp')."""
  return SceneCfg(
    num_envs=num_envs,
    entities={
      "robot": _placed_robot(robot, layout.robot_xy),
      "fridge": fridge(pos=(*layout.fridge_xy, 0.0), door_angle=layout.door_angle),
    },
  )


def walkpickturn_scene(
  robot: EntityCfg, num_envs: int, layout: WalkPickTurnLayout = WalkPickTurnLayout()
) -> SceneCfg:
  """Entities 'robot', 'table' and 'cube' (resting on the table)."""
  return SceneCfg(
    num_envs=num_envs,
    entities={
      "robot": _placed_robot(robot, layout.robot_xy),
      "table": pick_table(pos=(*layout.table_xy, 0.0)),
      "cube": cube(pos=(*layout.cube_xy, PICK_TABLE_HEIGHT + CUBE_SIZE / 2)),
    },
  )


SCENES = {"walkgrab": walkgrab_scene, "openfridge": openfridge_scene, "walkpickturn": walkpickturn_scene}
"""Scene name -> factory (robot, num_envs)."""
