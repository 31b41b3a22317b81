"""lerobot_policy_vt_slac: SLAC with visuo-tactile encoders as a LeRobot policy plugin (`--policy.type=vt_slac`).

LeRobot's `register_third_party_plugins()` imports this package (its distribution name starts with
`lerobot_policy_`) before lerobot-train / lerobot-eval parse their flags, which registers the policy type. The env
type `--env.type=vt_robosuite` is a plugin of its own, `lerobot_env_vt_robosuite`, discovered the same way.
"""

from lerobot_policy_vt_slac.configuration_vt_slac import OBS_WRENCH, OBS_WRENCH_HISTORY, VTSlacConfig
from lerobot_policy_vt_slac.modeling_vt_slac import VTSlacPolicy
from lerobot_policy_vt_slac.processor_vt_slac import make_vt_slac_pre_post_processors

__all__ = ["OBS_WRENCH", "OBS_WRENCH_HISTORY", "VTSlacConfig", "VTSlacPolicy", "make_vt_slac_pre_post_processors"]
