"""Offscreen rendering of one world with MuJoCo's renderer (GL backend chosen in coordex/__init__)."""

from __future__ import annotations

import mujoco
import numpy as np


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
