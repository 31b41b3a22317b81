"""The input ablation of the comparison: how much of an encoder's edge is its architecture and how much its input.

Only fusion reads the physics-rate wrench history (K samples per control step); the baselines read the end-of-step
wrench. These two swap that, architecture unchanged:

- ``fusion_k1``: fusion whose LSTM runs over the end-of-step wrench alone (K = 1; ``wrench`` is the history's last
  row), what the baselines see;
- ``concat_history``: concat whose tactile MLP reads the whole history (K x 6, flattened) instead of the end-of-step
  wrench, what fusion sees.
"""

from __future__ import annotations

from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import scale_wrench
from vt_slac.encoders.concat import ConcatEncoder, tactile_mlp
from vt_slac.encoders.fusion import FusionEncoder


class FusionEndOfStepEncoder(FusionEncoder):
    def encode_tactile(self, wrench, wrench_history):
        return super().encode_tactile(wrench, wrench.unsqueeze(-2))  # (N, 6) -> a history of one sample (N, 1, 6)


class ConcatHistoryEncoder(ConcatEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        width = config.tactile_feature_dim
        self.tactile = nn.Sequential(tactile_mlp(width, in_dim=6 * wrench_history_len), nn.LayerNorm(width))

    def encode_tactile(self, wrench, wrench_history):
        return self.tactile(scale_wrench(wrench_history, self.config.force_normalization).flatten(-2))
