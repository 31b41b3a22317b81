"""vt_robosuite: visuo-tactile manipulation tasks on robosuite/MuJoCo.

Importing the package registers the gymnasium ids (``vt_robosuite/Push-v0`` ...). It is cheap: robosuite and
MuJoCo are imported only when an environment is made.
"""

import os
import sys

# Offscreen rendering through EGL works headless (Mesa on the CPU, or a GPU driver); robosuite would otherwise
# pick GLFW and fail without a display. Respect the user's choice when they made one.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from vt_robosuite.envs.registration import TASK_IDS, make

__all__ = ["TASK_IDS", "make"]
