"""The paper's encoder: ConvNet image stream + LSTM tactile stream, fused by feature attention.

- image: 6x6 stride-2 convolutions with LeakyReLU(0.2) shrink the 84x84 image to a compact map (5x5 with the
  default 16-32-64-128 channels), a linear layer to 256 and LayerNorm;
- tactile: an LSTM (hidden 32) runs over the K physics-rate wrench samples of the control step and its last
  hidden state is LayerNorm-ed. Its time axis is the K samples *within* one control step, and its state does not
  carry across control steps: the SLAC latent model (z2's recurrence) already integrates information across
  steps, and keeping the encoder per-frame makes a frame's feature independent of where a sampled window starts,
  so every frame is encoded once, in parallel, in the replay windows and while acting;
- fusion: the concatenated image and tactile features (256 + 32) go through a small MLP that scores every
  feature; a softmax over the features turns the scores into attention weights that reweight the concatenated
  features (scaled by their count so uniform weights are the identity), then LayerNorm;
- a linear head to the SLAC feature, linear heads (logits) for image/tactile alignment and contact.
"""

from __future__ import annotations

import torch
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import ConvTrunk, VisuoTactileEncoder, scale_wrench


class FeatureAttention(nn.Module):
    """Softmax attention over the features of one vector: emphasise the informative image/tactile parts."""

    def __init__(self, dim: int, hidden_dim: int):
        super().__init__()
        self.score = nn.Sequential(nn.Linear(dim, hidden_dim), nn.Tanh(), nn.Linear(hidden_dim, dim))
        self.norm = nn.LayerNorm(dim)

    def forward(self, combined: torch.Tensor) -> torch.Tensor:
        weights = torch.softmax(self.score(combined), dim=-1)
        return self.norm(combined * weights * combined.shape[-1])


class FusionEncoder(VisuoTactileEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        self.conv = ConvTrunk(config.image_size, config.conv_channels)
        self.image_head = nn.Sequential(nn.Linear(self.conv.out_dim, config.image_feature_dim),
                                        nn.LayerNorm(config.image_feature_dim))
        self.lstm = nn.LSTM(input_size=6, hidden_size=config.lstm_hidden_dim, batch_first=True)
        self.tactile_norm = nn.LayerNorm(config.lstm_hidden_dim)
        combined = config.image_feature_dim + config.lstm_hidden_dim
        self.attention = FeatureAttention(combined, combined)
        self.feature_head = nn.Linear(combined, config.feature_dim)
        self.align_head = nn.Linear(combined, 1)
        self.contact_head = nn.Linear(combined, 1)

    def encode_image(self, images):
        return self.image_head(self.conv(images))

    def encode_tactile(self, wrench, wrench_history):
        # (N, K, 6) -> final hidden state (1, N, H); fresh zero state for every control step (see module doc)
        _, (hidden, _) = self.lstm(scale_wrench(wrench_history, self.config.force_normalization))
        return self.tactile_norm(hidden[-1])

    def fuse(self, image_feature, tactile_feature):
        fused = self.attention(torch.cat([image_feature, tactile_feature.to(image_feature.dtype)], dim=-1))
        return self.feature_head(fused), self.align_head(fused), self.contact_head(fused)
