"""The floating WUJI hand in plain MuJoCo with the task's physics settings, for grasp searches in tests."""

from __future__ import annotations

import warnings
from typing import Callable

import mujoco

from coordex_tasks.robots import WUJI_PALM_BODY
from coordex_tasks.robots.wuji_hand import floating_wuji_hand_spec


def floating_hand_model(add_objects: Callable[[mujoco.MjSpec], None]) -> mujoco.MjModel:
  """The hand (prefix "h/") at the origin, then whatever `add_objects` puts into the spec, compiled with
  the grasping physics (dt 1/240 s, elliptic cones, impratio 10, 20 solver iterations)."""
  spec = mujoco.MjSpec()
  spec.option.timestep = 1 / 240
  spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
  spec.option.impratio = 10.0
  spec.option.iterations = 20
  with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the hand file's own solver settings give way to these
    spec.worldbody.add_frame().attach_body(floating_wuji_hand_spec().body(WUJI_PALM_BODY), "h/", "")
    add_objects(spec)
  return spec.compile()
