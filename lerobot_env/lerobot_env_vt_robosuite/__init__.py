"""lerobot_env_vt_robosuite: the vt_robosuite tasks as LeRobot's env type `--env.type=vt_robosuite`.

LeRobot's `register_third_party_plugins()` imports this package (its distribution name starts with `lerobot_env_`)
before lerobot-train / lerobot-eval parse their flags; importing it registers the env type. Nothing of the vt_slac
policy plugin is imported: any LeRobot policy (ACT, Diffusion, ...) trains and evaluates on the tasks with only
this installed. The env type itself is `vt_robosuite.lerobot_env` (the `vt-slac record` app builds its datasets
from the same feature table).
"""

from vt_robosuite.lerobot_env import (
    CAMERA,
    IMAGE_KEY,
    STATE_NAMES,
    VTRobosuiteEnv,
    dataset_features,
    policy_features_for,
)

__all__ = ["CAMERA", "IMAGE_KEY", "STATE_NAMES", "VTRobosuiteEnv", "dataset_features", "policy_features_for"]
