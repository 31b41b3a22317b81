"""lerobot_policy_vt_slac: SLAC with visuo-tactile encoders as a LeRobot policy plugin (`--policy.type=vt_slac`).

LeRobot's `register_third_party_plugins()` imports this package (its distribution name starts with
`lerobot_policy_`) before lerobot-train / lerobot-eval parse their flags. Importing it registers the policy type
and, when the `vt_robosuite` tasks are installed, the env type `--env.type=vt_robosuite` as well.
"""

import importlib.util

from lerobot_policy_vt_slac.configuration_vt_slac import OBS_WRENCH, OBS_WRENCH_HISTORY, VTSlacConfig
from lerobot_policy_vt_slac.modeling_vt_slac import VTSlacPolicy
from lerobot_policy_vt_slac.processor_vt_slac import make_vt_slac_pre_post_processors

if importlib.util.find_spec("vt_robosuite") is not None:
    # Registers `--env.type=vt_robosuite`. Not optional once installed: a broken install should fail loudly here.
    import vt_robosuite.lerobot_env  # noqa: F401

__all__ = ["OBS_WRENCH", "OBS_WRENCH_HISTORY", "VTSlacConfig", "VTSlacPolicy", "make_vt_slac_pre_post_processors"]
