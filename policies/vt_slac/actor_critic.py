"""SLAC's actor (on features and actions) and twin critics (on latents)."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


def mlp(in_dim: int, out_dim: int, hidden_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, hidden_dim), nn.ReLU(),
                         nn.Linear(hidden_dim, out_dim))


class Actor(nn.Module):
    """Tanh-Gaussian policy on (features of the last S frames, the last S-1 actions), flattened.

    SLAC's actor never sees the latent: it acts from the observation history alone, so acting needs no
    posterior filtering.
    """

    def __init__(self, seq_len: int, feature_dim: int, action_dim: int, hidden_dim: int):
        super().__init__()
        self.net = mlp(seq_len * feature_dim + (seq_len - 1) * action_dim, 2 * action_dim, hidden_dim)

    def forward(self, features: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """features (B, S, D), actions (B, S-1, A) -> mean and log_std of the pre-tanh Gaussian (B, A)."""
        mean, log_std = self.net(torch.cat([features.flatten(1), actions.flatten(1)], dim=-1)).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, features, actions) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised action in (-1, 1) and its log-probability (B, 1)."""
        mean, log_std = self(features, actions)
        noise = torch.randn_like(mean)
        pre_tanh = mean + noise * log_std.exp()
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1, keepdim=True)
        # log |d tanh(u) / du| = 2 (log 2 - u - softplus(-2u)), stable for large |u|
        log_prob = log_prob - (2 * (math.log(2) - pre_tanh - F.softplus(-2 * pre_tanh))).sum(-1, keepdim=True)
        return torch.tanh(pre_tanh), log_prob

    def log_prob(self, features, actions, action: torch.Tensor) -> torch.Tensor:
        """log pi(action | features, actions) (B, 1) of a given action in [-1, 1] (clipped to +-0.999, where tanh's
        inverse is finite), e.g. a demonstrated one."""
        mean, log_std = self(features, actions)
        pre_tanh = torch.atanh(action.clamp(-0.999, 0.999))
        noise = (pre_tanh - mean) / log_std.exp()
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1, keepdim=True)
        return log_prob - (2 * (math.log(2) - pre_tanh - F.softplus(-2 * pre_tanh))).sum(-1, keepdim=True)

    def act(self, features, actions) -> torch.Tensor:
        """The deterministic action tanh(mean)."""
        return torch.tanh(self(features, actions)[0])


class TwinCritic(nn.Module):
    """Two independent Q networks on (z1, z2, a)."""

    def __init__(self, latent_dim: int, action_dim: int, hidden_dim: int):
        super().__init__()
        self.q1 = mlp(latent_dim + action_dim, 1, hidden_dim)
        self.q2 = mlp(latent_dim + action_dim, 1, hidden_dim)

    def forward(self, z: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([z, action], dim=-1)
        return self.q1(x), self.q2(x)
