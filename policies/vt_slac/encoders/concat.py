"""Concat baseline (Chen et al.): ConvNet image features and MLP tactile features, concatenated.

- image: 16-32-64-128 channels of 6x6 stride-2 convolutions, then 256 channels of 3x3 stride 2, LeakyReLU(0.2),
  a linear layer to 256 and LayerNorm;
- tactile (the end-of-step wrench): tanh(Linear(6, 32)), Linear(32, 32), LayerNorm, LeakyReLU, then LayerNorm;
- concatenation, LayerNorm, a linear layer to the SLAC feature; alignment and contact heads (small MLPs, as in
  VTT's code: an additive linear head cannot detect a mismatch) on the concatenation.
"""

from __future__ import annotations

import torch
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import LEAKY_SLOPE, ConvTrunk, VisuoTactileEncoder, scale_wrench


def image_stream(config: SlacConfig) -> tuple[ConvTrunk, nn.Module]:
    conv = ConvTrunk(config.image_size, config.conv_channels, last_3x3_channels=256)
    return conv, nn.Sequential(nn.Linear(conv.out_dim, config.image_feature_dim), nn.LayerNorm(config.image_feature_dim))


def mlp_head(in_dim: int, hidden_dim: int = 64) -> nn.Module:
    """A logit from a small MLP: a linear head on a concatenation could only add an image term and a tactile
    term, which cannot tell matched from mismatched pairs."""
    return nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.LeakyReLU(LEAKY_SLOPE), nn.Linear(hidden_dim, 1))


def tactile_mlp(out_dim: int, in_dim: int = 6) -> nn.Module:
    return nn.Sequential(nn.Linear(in_dim, out_dim), nn.Tanh(), nn.Linear(out_dim, out_dim), nn.LayerNorm(out_dim),
                         nn.LeakyReLU(LEAKY_SLOPE))


class ConcatEncoder(VisuoTactileEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        self.conv, self.image_head = image_stream(config)
        self.tactile = nn.Sequential(tactile_mlp(config.tactile_feature_dim), nn.LayerNorm(config.tactile_feature_dim))
        combined = config.image_feature_dim + config.tactile_feature_dim
        self.norm = nn.LayerNorm(combined)
        self.feature_head = nn.Linear(combined, config.feature_dim)
        self.align_head = mlp_head(combined)
        self.contact_head = mlp_head(combined)

    def encode_image(self, images):
        return self.image_head(self.conv(images))

    def encode_tactile(self, wrench, wrench_history):
        return self.tactile(scale_wrench(wrench, self.config.force_normalization))

    def fuse(self, image_feature, tactile_feature):
        combined = self.norm(torch.cat([image_feature, tactile_feature.to(image_feature.dtype)], dim=-1))
        return self.feature_head(combined), self.align_head(combined), self.contact_head(combined)
