"""SLAC's sequential latent variable model (Lee et al. 2019): two latent layers z1 (32) and z2 (256).

Prior (generative):   z1_0 ~ N(0, I),                  z2_0 ~ p(z2 | z1_0)
                      z1_t ~ p(z1 | z2_{t-1}, a_{t-1}), z2_t ~ p(z2 | z1_t, z2_{t-1}, a_{t-1})
Posterior (filter):   z1_0 ~ q(z1 | x_0),               z2_0 ~ p(z2 | z1_0)
                      z1_t ~ q(z1 | x_t, z2_{t-1}, a_{t-1}), z2_t ~ p(z2 | z1_t, z2_{t-1}, a_{t-1})
(the posterior of z2 is its prior network, as in the paper). x_t is the encoder feature of frame t.
Decoder p(image_t | z_t): Gaussian, fixed std; reward p(r_t | z_t, a_t, z_{t+1}): Gaussian.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import LEAKY_SLOPE, conv_layout

STD_EPS = 1e-5


def mlp(in_dim: int, out_dim: int, hidden_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.LeakyReLU(LEAKY_SLOPE), nn.Linear(hidden_dim, hidden_dim),
                         nn.LeakyReLU(LEAKY_SLOPE), nn.Linear(hidden_dim, 2 * out_dim))


def to_gaussian(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    mean, pre_std = out.chunk(2, dim=-1)
    return mean, F.softplus(pre_std) + STD_EPS


class GaussianMLP(nn.Module):
    """Diagonal Gaussian whose mean and std (softplus) come from a 2-hidden-layer MLP."""

    def __init__(self, in_dim: int, out_dim: int, hidden_dim: int):
        super().__init__()
        self.net = mlp(in_dim, out_dim, hidden_dim)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return to_gaussian(self.net(torch.cat(inputs, dim=-1)))


def gaussian_kl(mean_q, std_q, mean_p, std_p) -> torch.Tensor:
    """KL(N(mean_q, std_q) || N(mean_p, std_p)) per element."""
    var_ratio = (std_q / std_p).pow(2)
    return 0.5 * (var_ratio + ((mean_q - mean_p) / std_p).pow(2) - 1.0 - var_ratio.log())


def gaussian_nll(x, mean, std) -> torch.Tensor:
    """-log N(x; mean, std) per element; ``std`` a tensor or a fixed float."""
    log_std = std.log() if isinstance(std, torch.Tensor) else math.log(std)
    return 0.5 * ((x - mean) / std).pow(2) + log_std + 0.5 * math.log(2 * math.pi)


def fixed_std_gaussian_nll_sum(x: torch.Tensor, mean: torch.Tensor, std: float) -> torch.Tensor:
    """``gaussian_nll(x, mean, std).sum()`` for a fixed float std, as one fused squared-error kernel.

    The image decoder's NLL covers every pixel of the model batch; the elementwise form makes six full-size passes
    forward and as many backward (benchmarks/slac_kernels.py times both).
    """
    constant = x.numel() * (math.log(std) + 0.5 * math.log(2 * math.pi))
    return F.mse_loss(mean, x, reduction="sum") * (0.5 / std**2) + constant


def decoder_sizes(image_size: int, upsamplings: int) -> list[int]:
    """Map sizes from the first decoder map to the image, each about twice the previous one."""
    sizes = [image_size]
    for _ in range(upsamplings):
        sizes.append((sizes[-1] + 1) // 2)
    return sizes[::-1]


class ImageDecoder(nn.Module):
    """z (..., z1 + z2) -> image mean (..., 3, H, W): a linear layer to a small map, then 3x3 stride-2
    transposed convolutions with LeakyReLU(0.2) doubling the size up to the image."""

    def __init__(self, latent_dim: int, image_size: int, channels: tuple[int, ...]):
        super().__init__()
        sizes = decoder_sizes(image_size, len(channels))
        self.first_shape = (channels[0], sizes[0], sizes[0])
        self.linear = nn.Linear(latent_dim, channels[0] * sizes[0] * sizes[0])
        layers: list[nn.Module] = []
        outs = list(channels[1:]) + [3]
        for i, (c_in, c_out) in enumerate(zip(channels, outs)):
            output_padding = sizes[i + 1] - (2 * sizes[i] - 1)  # 0 or 1: hit the exact size (84 <- 42 <- 21 <- 11)
            layers.append(nn.ConvTranspose2d(c_in, c_out, 3, stride=2, padding=1, output_padding=output_padding))
            if i < len(channels) - 1:  # no activation on the RGB mean
                layers.append(nn.LeakyReLU(LEAKY_SLOPE))
        self.net = nn.Sequential(*layers)
        self.nhwc_on_cpu = True  # see encoders.base.conv_layout

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        lead = z.shape[:-1]
        x = F.leaky_relu(self.linear(z.reshape(-1, z.shape[-1])), LEAKY_SLOPE).view(-1, *self.first_shape)
        out = self.net(conv_layout(x, self.nhwc_on_cpu))
        return out.reshape(*lead, *out.shape[1:])


class LatentModel(nn.Module):
    def __init__(self, config: SlacConfig, action_dim: int):
        super().__init__()
        z1, z2, hidden, feat = config.z1_dim, config.z2_dim, config.latent_hidden_dim, config.feature_dim
        self.z1_dim, self.z2_dim = z1, z2
        self.z1_prior = GaussianMLP(z2 + action_dim, z1, hidden)
        self.z2_prior_init = GaussianMLP(z1, z2, hidden)
        self.z2_prior = GaussianMLP(z1 + z2 + action_dim, z2, hidden)
        self.z1_posterior_init = GaussianMLP(feat, z1, hidden)
        self.z1_posterior = GaussianMLP(feat + z2 + action_dim, z1, hidden)
        self.decoder = ImageDecoder(z1 + z2, config.image_size, config.decoder_channels)
        self.reward = GaussianMLP(2 * (z1 + z2) + action_dim, 1, hidden)
        self.feature_dim = feat

    def posterior(self, features: torch.Tensor, actions: torch.Tensor):
        """Filter the latents through a window.

        features (B, T, D), actions (B, T-1, A) -> z1_mean, z1_std, z1, z2, each (B, T, .); z1 and z2 are
        reparameterised samples. The loop over T is inherently sequential; the features' share of the z1
        posterior's first layer is one matmul for all steps before the loop.
        """
        steps = features.shape[1]
        first = self.z1_posterior.net[0]
        w_feat, w_rest = first.weight[:, : self.feature_dim], first.weight[:, self.feature_dim:]
        feat_proj = F.linear(features[:, 1:], w_feat, first.bias)  # (B, T-1, hidden)
        tail = self.z1_posterior.net[1:]

        z1_mean, z1_std = self.z1_posterior_init(features[:, 0])
        z1 = z1_mean + z1_std * torch.randn_like(z1_std)
        z2_mean, z2_std = self.z2_prior_init(z1)
        z2 = z2_mean + z2_std * torch.randn_like(z2_std)
        means, stds, z1s, z2s = [z1_mean], [z1_std], [z1], [z2]
        for t in range(1, steps):
            action = actions[:, t - 1]
            hidden = feat_proj[:, t - 1] + F.linear(torch.cat([z2, action], dim=-1), w_rest)
            z1_mean, z1_std = to_gaussian(tail(hidden))
            z1 = z1_mean + z1_std * torch.randn_like(z1_std)
            z2_mean, z2_std = self.z2_prior(z1, z2, action)
            z2 = z2_mean + z2_std * torch.randn_like(z2_std)
            means.append(z1_mean), stds.append(z1_std), z1s.append(z1), z2s.append(z2)
        return torch.stack(means, 1), torch.stack(stds, 1), torch.stack(z1s, 1), torch.stack(z2s, 1)

    def z1_prior_of(self, z2: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Prior of z1_0 .. z1_{T-1} given the posterior z2 (B, T, z2) and actions (B, T-1, A): N(0, I) at t=0,
        p(z1_t | z2_{t-1}, a_{t-1}) after, all steps in one batched call."""
        mean, std = self.z1_prior(z2[:, :-1], actions)
        first_mean = torch.zeros_like(mean[:, :1])
        return torch.cat([first_mean, mean], 1), torch.cat([torch.ones_like(first_mean), std], 1)
