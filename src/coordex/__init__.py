"""coordex: manager-based RL for humanoid loco-manipulation with dexterous hands on MuJoCo-Warp."""

import os as _os

# MuJoCo picks its GL backend when it is first imported; without a display only a headless one
# (EGL, on GPU and Mesa machines alike) can render videos, so choose it before anything imports mujoco.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
  _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
