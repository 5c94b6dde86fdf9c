"""coordex: manager-based RL for humanoid loco-manipulation with dexterous hands on MuJoCo-Warp."""

import ctypes.util as _ctypes_util
import os as _os

# MuJoCo picks its GL backend when it is first imported. Without a display only a headless one can
# render videos, so EGL is chosen before anything imports mujoco, but only where libEGL exists:
# asking for EGL on a machine without it makes `import mujoco` itself fail.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY") and _ctypes_util.find_library("EGL"):
  _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
