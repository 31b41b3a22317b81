"""Pre/post-processors of `vt_slac` (found by LeRobot's factory as `make_vt_slac_pre_post_processors`).

LeRobot's standard pipeline: rename (empty by default; `--rename_map` fills it) -> add a batch dimension -> move to
the policy's device -> normalize, and unnormalize -> back to the CPU for actions. Normalization is the identity
(`VTSlacConfig.normalization_mapping`): SLAC scales its own inputs (uint8 pixels / 255, wrench /
`force_normalization`) and acts in [-1, 1] directly. The standard steps are kept anyway so that lerobot-train's and
lerobot-eval's overrides (`device_processor`, `normalizer_processor`, `rename_observations_processor`) apply.
"""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from lerobot_policy_vt_slac.configuration_vt_slac import VTSlacConfig


def make_vt_slac_pre_post_processors(
    config: VTSlacConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    return make_default_pre_post_processors(config, dataset_stats)
