"""PoE baseline (Chen et al.): image and tactile Gaussian experts multiplied with a standard-normal prior.

Each expert gives a mean and a softplus variance of a ``feature_dim`` (288) latent; the product of the image
expert, the tactile expert and the N(0, I) prior expert is Gaussian with precision the sum of precisions; a
reparameterised sample, LayerNorm, is the feature; MLP heads on the sample.

It samples in training and in evaluation alike, as the reference PoE does: the actor learns from sampled features
and collects its data on them, so evaluation acts on the same kind of feature. ``sample_features = False`` gives
the mean instead (the tests compare deterministic passes with it).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import VisuoTactileEncoder, scale_wrench
from vt_slac.encoders.concat import image_stream, mlp_head, tactile_mlp

VARIANCE_EPS = 1e-6


def product_of_experts(means: torch.Tensor, variances: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Product of Gaussian experts stacked on dim 0 -> (mean, variance): precisions add, means weight by them."""
    precisions = 1.0 / variances
    variance = 1.0 / precisions.sum(dim=0)
    return (means * precisions).sum(dim=0) * variance, variance


class PoEEncoder(VisuoTactileEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        self.sample_features = True  # see the module docstring
        dim = config.feature_dim
        self.conv, self.image_head = image_stream(config)
        self.image_expert = nn.Linear(config.image_feature_dim, 2 * dim)
        self.tactile = tactile_mlp(config.tactile_feature_dim)
        self.tactile_expert = nn.Linear(config.tactile_feature_dim, 2 * dim)
        self.norm = nn.LayerNorm(dim)
        self.align_head = mlp_head(dim)
        self.contact_head = mlp_head(dim)

    def encode_image(self, images):
        return self.image_expert(self.image_head(self.conv(images)))

    def encode_tactile(self, wrench, wrench_history):
        return self.tactile_expert(self.tactile(scale_wrench(wrench, self.config.force_normalization)))

    def fuse(self, image_feature, tactile_feature):
        # the product runs in float32: precisions of near-zero variances overflow bfloat16's 8-bit mantissa sums
        image_mean, image_var = image_feature.float().chunk(2, dim=-1)
        tactile_mean, tactile_var = tactile_feature.float().chunk(2, dim=-1)
        means = torch.stack([image_mean, tactile_mean, torch.zeros_like(image_mean)])
        variances = torch.stack([F.softplus(image_var) + VARIANCE_EPS, F.softplus(tactile_var) + VARIANCE_EPS,
                                 torch.ones_like(image_var)])
        mean, variance = product_of_experts(means, variances)
        sample = mean + variance.sqrt() * torch.randn_like(mean) if self.sample_features else mean
        sample = self.norm(sample)
        return sample, self.align_head(sample), self.contact_head(sample)
