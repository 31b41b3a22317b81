"""vt_robosuite.envs: the visuo-tactile robosuite tasks, their gymnasium ids and scripted experts.

Importing this package is cheap (no robosuite/MuJoCo); ``vt_robosuite.envs.tasks`` imports the robosuite task classes
(which registers them with robosuite: ``robosuite.make("VTDoorOpen", ...)``).
"""

import os

# Mesa's software renderer (llvmpipe, what EGL uses without a GPU) rasterizes with helper threads by default. A
# process that forks after rendering (gymnasium's AsyncVectorEnv with the default "fork" start method, once the
# parent has stepped an env) then deadlocks in the child: the threads are not copied. For 84x84 images threading
# gains nothing, so rasterize in the calling thread unless the user chose otherwise. Read when the GL driver loads,
# so it must be set before MuJoCo initializes EGL.
os.environ.setdefault("LP_NUM_THREADS", "0")
