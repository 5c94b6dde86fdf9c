"""Render each task scene in its initial state to docs/images/<scene>.png (640x480, offscreen).

Usage: python tools/render_scenes.py [scene ...]  (default: all scenes)

The robot comes from ROBOT alone: the tasks' G1 with the WUJI right hand.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import coordex  # noqa: F401  (chooses the headless GL backend before mujoco loads)
import mujoco
import torch

from coordex.scene import Scene
from coordex.utils.render import save_png
from coordex_tasks.robots import g1_wuji_entity
from coordex_tasks.scenes import SCENES

ROBOT = g1_wuji_entity
"""Factory of the robot placed in every scene."""
WIDTH, HEIGHT = 640, 480
OUT_DIR = Path(__file__).resolve().parents[1] / "docs" / "images"


@dataclass(frozen=True)
class View:
  """A free camera orbiting a point."""

  lookat: tuple[float, float, float]
  """Point the camera looks at [m]."""
  distance: float
  """Distance from that point [m]."""
  azimuth: float
  """Heading of the viewing direction [deg] (0: looking along +x, 90: along +y)."""
  elevation: float
  """Pitch of the viewing direction [deg] (negative: looking down)."""


VIEWS = {
  # From the front right, so the robot, its right arm and the bottle on the table beside its path all show.
  "walkgrab": View(lookat=(1.0, -0.3, 0.55), distance=3.6, azimuth=130.0, elevation=-18.0),
  # From behind the robot's right shoulder: the door, its handle and the right hand in front of it.
  "openfridge": View(lookat=(0.4, 0.0, 0.75), distance=2.6, azimuth=35.0, elevation=-18.0),
  # From the right and above: the walk to the table and the cube to the right of the line.
  "walkpickturn": View(lookat=(0.9, -0.1, 0.5), distance=3.2, azimuth=120.0, elevation=-22.0),
}


def _add_sky(spec: mujoco.MjSpec) -> None:
  # Only for the pictures: without a skybox the horizon is black.
  spec.add_texture(
    name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
    rgb1=(0.55, 0.7, 0.85), rgb2=(0.95, 0.97, 1.0), width=512, height=3072,
  )


def render(name: str) -> Path:
  cfg = SCENES[name](ROBOT(), 1)
  cfg.option_fn = _add_sky
  scene = Scene(cfg, torch.device("cpu"))
  model = scene.mj_model
  data = mujoco.MjData(model)
  data.qpos[:] = scene.default_qpos.numpy()
  mujoco.mj_forward(model, data)
  view = VIEWS[name]
  camera = mujoco.MjvCamera()
  camera.type = mujoco.mjtCamera.mjCAMERA_FREE
  camera.lookat[:] = view.lookat
  camera.distance, camera.azimuth, camera.elevation = view.distance, view.azimuth, view.elevation
  model.vis.global_.offwidth = max(model.vis.global_.offwidth, WIDTH)
  model.vis.global_.offheight = max(model.vis.global_.offheight, HEIGHT)
  with mujoco.Renderer(model, height=HEIGHT, width=WIDTH) as renderer:
    renderer.update_scene(data, camera=camera)
    pixels = renderer.render()
  OUT_DIR.mkdir(parents=True, exist_ok=True)
  path = OUT_DIR / f"{name}.png"
  save_png(path, pixels)
  return path


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("scenes", nargs="*", help=f"scenes to render, of {list(SCENES)} (default: all)")
  names = parser.parse_args().scenes or list(SCENES)
  unknown = sorted(set(names) - set(SCENES))
  if unknown:
    parser.error(f"unknown scenes {unknown}; scenes: {list(SCENES)}")
  for name in names:
    print(render(name))


if __name__ == "__main__":
  main()
