"""The seed authors' visuo-tactile encoder as published in their code, which differs from their paper's text.

Their repository (slac/network/encoder.py, the class their SLAC builds) has, where the paper's text describes
what ``fusion.py`` implements:

- image: VTT's conv trunk, 16-32-64-128 channels of 6x6 stride-2 convolutions (padding 1) and 256 channels of
  3x3 stride 2 (no padding), LeakyReLU(0.2), flattened (84x84 gives a 1x1 map: 256 values) and LayerNorm-ed, with
  no linear layer;
- tactile: a 2-layer LSTM (hidden 64) over the end-of-step wrench as a sequence of one sample, its last output
  through Linear(64, 32), then LayerNorm. It never sees the physics-rate ``wrench_history``;
- "attention": one scalar gate per frame, sigmoid(MLP(288 -> 128 -> 1)), multiplying the concatenated 288-vector,
  then LayerNorm;
- a linear "bottleneck" to the SLAC feature, and linear contact and alignment heads on the gated vector.

Two changes to run inside this project's SLAC, neither of which alters the published computation at 84x84: the
heads return logits (their sigmoids move into the loss), and at images too small for the unpadded 3x3 conv
(64x64 leaves a 2x2 map) that conv gets padding 1 so a 1x1 map remains. The image and tactile widths are
``image_feature_dim`` (256) and ``tactile_feature_dim`` (32), the published values by default.
"""

from __future__ import annotations

import torch
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import ConvTrunk, VisuoTactileEncoder, conv_output_size, scale_wrench

LSTM_HIDDEN, LSTM_LAYERS, GATE_HIDDEN = 64, 2, 128  # as published


def published_trunk(config: SlacConfig) -> ConvTrunk:
    size = config.image_size
    for _ in config.conv_channels:
        size = conv_output_size(size, 6, 2, 1)
    last_padding = 0 if size >= 3 else 1  # unpadded as published, unless that leaves no map at all
    return ConvTrunk(config.image_size, config.conv_channels, last_3x3_channels=config.image_feature_dim,
                     padding=1, last_padding=last_padding)


class ScalarGate(nn.Module):
    """The published fusion: one weight in (0, 1) per frame scales the whole concatenated vector."""

    def __init__(self, dim: int):
        super().__init__()
        self.weight = nn.Sequential(nn.Linear(dim, GATE_HIDDEN), nn.ReLU(), nn.Linear(GATE_HIDDEN, 1), nn.Sigmoid())

    def forward(self, combined: torch.Tensor) -> torch.Tensor:
        return self.weight(combined) * combined


class FusionSeedEncoder(VisuoTactileEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        self.conv = published_trunk(config)
        self.image_norm = nn.LayerNorm(self.conv.out_dim)
        self.lstm = nn.LSTM(input_size=6, hidden_size=LSTM_HIDDEN, num_layers=LSTM_LAYERS, batch_first=True)
        self.tactile_head = nn.Linear(LSTM_HIDDEN, config.tactile_feature_dim)
        self.tactile_norm = nn.LayerNorm(config.tactile_feature_dim)
        combined = self.conv.out_dim + config.tactile_feature_dim
        self.gate = ScalarGate(combined)
        self.norm = nn.LayerNorm(combined)
        self.feature_head = nn.Linear(combined, config.feature_dim)  # the published "bottle_neck"
        self.align_head = nn.Linear(combined, 1)
        self.contact_head = nn.Linear(combined, 1)

    def encode_image(self, images):
        return self.image_norm(self.conv(images))

    def encode_tactile(self, wrench, wrench_history):
        # the end-of-step wrench as a length-1 sequence (N, 1, 6); the LSTM starts from zeros every frame
        output, _ = self.lstm(scale_wrench(wrench, self.config.force_normalization).unsqueeze(1))
        return self.tactile_norm(self.tactile_head(output[:, -1]))

    def fuse(self, image_feature, tactile_feature):
        fused = self.norm(self.gate(torch.cat([image_feature, tactile_feature.to(image_feature.dtype)], dim=-1)))
        return self.feature_head(fused), self.align_head(fused), self.contact_head(fused)
