"""Offscreen rendering of one world with MuJoCo's renderer (GL backend chosen in coordex/__init__)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

VIDEO_CRF = 30
"""x264 constant rate factor of written videos: renders of a few flat-shaded bodies stay sharp at it and take
about a third of the space of imageio's default quality."""


GHOST_RGBA = (0.3, 0.9, 0.4, 0.35)
"""Colour of the reference ghost: translucent green."""


class WorldRenderer:
  """Copies one world's qpos from the batched simulation into an MjData and renders it. In a task that
  tracks reference motions (a command named `motion`), the reference state of the same world is drawn
  over it as a translucent ghost (`ghost=False`: not), moved onto the robot's anchor body as the policy's
  targets are (anchor xy and heading the robot's, height and the rest the reference's)."""

  def __init__(self, env, world: int = 0, width: int = 640, height: int = 480, distance: float | None = None,
               ghost: bool = True):
    self.env = env
    self.world = world
    self.model = env.scene.mj_model
    self.data = mujoco.MjData(self.model)
    self.renderer = mujoco.Renderer(self.model, height=height, width=width)
    motion = env.command_manager.terms.get("motion") if ghost else None
    self.motion = motion if hasattr(motion, "library") and hasattr(motion, "rows") else None
    self.ghost_data = mujoco.MjData(self.model) if self.motion is not None else None
    self.ghost_bodies = (set(env.scene[self.motion.cfg.entity].body_ids.cpu().numpy().tolist())
                         if self.motion is not None else set())
    """The tracked robot's bodies: only their geoms make the ghost."""
    self.camera = mujoco.MjvCamera()
    floating = [e for e in env.scene.entities.values() if e.is_floating]
    if floating:
      self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
      self.camera.trackbodyid = floating[0].root_body_id
    else:
      self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
      self.camera.lookat[:] = self.model.stat.center
    # 2.2 m frames the G1; a model without ground (the floating hand) is framed by its own size.
    self.camera.distance = distance or (2.2 if env.scene.cfg.ground else 2.0 * self.model.stat.extent)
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
    if self.ghost_data is not None:
      self._add_ghost()
    return self.renderer.render()

  def _add_ghost(self) -> None:
    """Append the reference robot's geoms to the scene, translucent."""
    lib, row = self.motion.library, int(self.motion.rows[self.world])
    robot = self.env.scene[self.motion.cfg.entity]
    ghost = self.ghost_data
    ghost.qpos[:] = self.data.qpos
    ghost.qpos[robot.joint_qpos_adr.cpu().numpy()] = lib.joint_pos[row].cpu().numpy()
    if robot.is_floating:
      rows = self.motion.rows
      pos, quat = self.motion.onto_robot_anchor(lib.root_pos[rows][:, None], lib.root_quat[rows][:, None])
      a = robot.root_qpos_adr
      ghost.qpos[a : a + 3] = pos[self.world, 0].cpu().numpy()
      ghost.qpos[a + 3 : a + 7] = quat[self.world, 0].cpu().numpy()
    mujoco.mj_kinematics(self.model, ghost)
    scene = self.renderer.scene
    first = scene.ngeom
    mujoco.mjv_addGeoms(self.model, ghost, mujoco.MjvOption(), mujoco.MjvPerturb(), mujoco.mjtCatBit.mjCAT_DYNAMIC,
                        scene)
    for k in range(first, scene.ngeom):
      geom = scene.geoms[k]
      ours = geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and int(self.model.geom_bodyid[geom.objid]) in self.ghost_bodies
      geom.rgba[:] = GHOST_RGBA if ours else (0.0, 0.0, 0.0, 0.0)  # only the robot makes the ghost

  def close(self) -> None:
    self.renderer.close()


def save_png(path: str | Path, pixels: np.ndarray, colors: int = 128) -> None:
  """Writes an RGB image as a palette PNG of `colors` colours (median cut, no dither). Renders of the scenes
  have few colours, so this looks the same at about half the size of a truecolour PNG; docs/images holds
  its images at the default 128."""
  from PIL import Image

  if not 2 <= colors <= 256:
    raise ValueError(f"save_png: colors={colors}; a palette PNG holds 2 to 256 colours")
  image = Image.fromarray(np.ascontiguousarray(pixels[..., :3])).quantize(
    colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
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
