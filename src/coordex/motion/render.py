"""Render a clip headless: every frame's recorded state written into a MuJoCo model of its scene."""

from __future__ import annotations

from typing import Iterator

import mujoco
import numpy as np

from coordex.motion.clip import MotionClip, MotionFormatError


def clip_frames(clip: MotionClip, scene, every: int = 2, width: int = 640, height: int = 480,
                distance: float = 2.4, azimuth: float = 135.0) -> Iterator[np.ndarray]:
  """RGB frames of every `every`-th clip frame in `scene` (a coordex Scene that holds the clip's entities),
  seen by a camera tracking the robot from `azimuth` degrees (MuJoCo's convention), 15 degrees above."""
  model = scene.mj_model
  data = mujoco.MjData(model)
  writers = []
  for name, motion in clip.entities().items():
    if name not in scene.entities:
      raise MotionFormatError(f"the clip's entity {name!r} is not in the scene; scene entities: {list(scene.entities)}")
    ent = scene[name]
    if tuple(ent.joint_names) != tuple(motion.joint_names):
      raise MotionFormatError(f"the clip's {name!r} joints differ from the scene's ({len(motion.joint_names)} "
                              f"against {len(ent.joint_names)})")
    writers.append((ent, motion))
  renderer = mujoco.Renderer(model, height=height, width=width)
  camera = mujoco.MjvCamera()
  camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
  camera.trackbodyid = scene["robot"].root_body_id
  camera.distance, camera.azimuth, camera.elevation = distance, azimuth, -15.0
  try:
    for t in range(0, clip.num_frames, every):
      data.qpos[:] = scene.default_qpos.cpu().numpy()
      for ent, motion in writers:
        data.qpos[ent.joint_qpos_adr.cpu().numpy()] = motion.joint_pos[t]
        if motion.root is not None:
          a = ent.root_qpos_adr
          data.qpos[a : a + 3] = motion.root.pos[t]
          data.qpos[a + 3 : a + 7] = motion.root.quat[t]
      mujoco.mj_forward(model, data)
      renderer.update_scene(data, camera=camera)
      yield renderer.render().copy()
  finally:
    renderer.close()
