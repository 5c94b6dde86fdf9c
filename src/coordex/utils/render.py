"""Offscreen rendering of one world with MuJoCo's renderer (GL backend chosen in coordex/__init__)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

VIDEO_CRF = 30
"""x264 constant rate factor of written videos: renders of a few flat-shaded bodies stay sharp at it and take
about a third of the space of imageio's default quality."""


class WorldRenderer:
  """Copies one world's qpos from the batched simulation into an MjData and renders it."""

  def __init__(self, env, world: int = 0, width: int = 640, height: int = 480, distance: float = 2.2):
    self.env = env
    self.world = world
    self.model = env.scene.mj_model
    self.data = mujoco.MjData(self.model)
    self.renderer = mujoco.Renderer(self.model, height=height, width=width)
    self.camera = mujoco.MjvCamera()
    floating = [e for e in env.scene.entities.values() if e.is_floating]
    if floating:
      self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
      self.camera.trackbodyid = floating[0].root_body_id
    else:
      self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
      self.camera.lookat[:] = self.model.stat.center
    self.camera.distance = distance
    self.camera.azimuth = 135.0
    self.camera.elevation = -12.0

  def sync(self) -> None:
    self.data.qpos[:] = self.env.sim.qpos[self.world].cpu().numpy()
    self.data.qvel[:] = self.env.sim.qvel[self.world].cpu().numpy()
    if self.model.nmocap:
      self.data.mocap_pos[:] = self.env.sim.mocap_pos[self.world].cpu().numpy()
      self.data.mocap_quat[:] = self.env.sim.mocap_quat[self.world].cpu().numpy()
    mujoco.mj_forward(self.model, self.data)

  def render(self) -> np.ndarray:
    self.sync()
    self.renderer.update_scene(self.data, camera=self.camera)
    return self.renderer.render()

  def close(self) -> None:
    self.renderer.close()


def save_png(path: str | Path, pixels: np.ndarray) -> None:
  """Writes an RGB image as a 256-colour palette PNG (median cut, no dither). Renders of the scenes have few
  colours, so this looks the same at about half the size of a truecolour PNG."""
  from PIL import Image

  image = Image.fromarray(np.ascontiguousarray(pixels[..., :3])).quantize(
    colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
  image.save(path, optimize=True)


def save_video(path: str | Path, frames: list[np.ndarray], fps: float) -> None:
  """Writes frames as an H.264 mp4 (yuv420p, crf VIDEO_CRF), playable in browsers, at the frames' own size
  (yuv420p needs even sides: imageio scales an odd one up by a pixel); any other suffix
  (.gif, .webm) goes to imageio's writer for it with its defaults."""
  import imageio.v2 as imageio

  if Path(path).suffix.lower() != ".mp4":
    imageio.mimsave(path, frames, fps=fps)
    return
  imageio.mimwrite(path, frames, fps=fps, codec="libx264", quality=None, pixelformat="yuv420p", macro_block_size=2,
                   ffmpeg_params=["-crf", str(VIDEO_CRF), "-preset", "slow"])
