"""Synthetic batches and a tiny config, for tests and benchmarks of the learning core (no environment needed)."""

from __future__ import annotations

import numpy as np
import torch

from vt_slac import constants as C
from vt_slac.config import SlacConfig
from vt_slac.replay import SequenceReplay


def tiny_config(**overrides) -> SlacConfig:
    """Small sizes that keep every code path (32x32 images, short windows, narrow networks): fast on CPU."""
    values = dict(image_size=32, seq_len=4, feature_dim=32, z1_dim=8, z2_dim=16, latent_hidden_dim=32,
                  decoder_channels=(16, 8, 8), conv_channels=(8, 16, 16), image_feature_dim=32, lstm_hidden_dim=8,
                  tactile_feature_dim=8, vtt_patch_size=8, vtt_width=32, vtt_depth=2, vtt_heads=4,
                  ac_hidden_dim=32, model_batch_size=4, ac_batch_size=8, ac_windows_per_sequence=2)
    values.update(overrides)
    return SlacConfig(**values)


def random_batch(config: SlacConfig, batch_size: int, action_dim: int, wrench_history_len: int,
                 frames: int | None = None, generator: torch.Generator | None = None,
                 force_scale: float = 20.0) -> dict[str, torch.Tensor]:
    """A batch in the ``vt_slac.constants`` format with random content (frames default seq_len + 1)."""
    t = config.seq_len + 1 if frames is None else frames
    size = config.image_size
    g = generator
    history = torch.randn(batch_size, t, wrench_history_len, 6, generator=g) * force_scale
    return {
        C.IMAGES: torch.randint(0, 256, (batch_size, t, 3, size, size), dtype=torch.uint8, generator=g),
        C.WRENCH: history[:, :, -1].clone(),
        C.WRENCH_HISTORY: history,
        C.ACTIONS: torch.rand(batch_size, t - 1, action_dim, generator=g) * 2 - 1,
        C.REWARDS: torch.randn(batch_size, t - 1, 1, generator=g),
        C.DONES: (torch.rand(batch_size, t - 1, 1, generator=g) < 0.05).float(),
    }


def random_replay(config: SlacConfig, action_dim: int, wrench_history_len: int, episodes: int, steps: int,
                  seed: int = 0, force_scale: float = 20.0, start_padding: int | None = None) -> SequenceReplay:
    """A SequenceReplay holding ``episodes`` episodes of ``steps`` random transitions (random pixels, wrench,
    actions and rewards), padded as the config's replay is (``replay_start_padding``, unless ``start_padding``
    says otherwise), sized to fit them exactly."""
    size = config.image_size
    padding = config.replay_start_padding if start_padding is None else start_padding
    replay = SequenceReplay(episodes * (steps + 1 + padding), (3, size, size), action_dim, wrench_history_len,
                            config.seq_len, seed=seed, start_padding=padding)
    rng = np.random.default_rng(seed)

    def obs() -> dict:
        return {C.OBS_PIXELS: rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
                C.OBS_WRENCH: (rng.normal(size=6) * force_scale).astype(np.float32),
                C.OBS_WRENCH_HISTORY: (rng.normal(size=(wrench_history_len, 6)) * force_scale).astype(np.float32)}

    for _ in range(episodes):
        replay.add_first(obs())
        for t in range(steps):
            replay.add(rng.uniform(-1, 1, action_dim).astype(np.float32), float(rng.normal()), False, obs(),
                       t == steps - 1)
    return replay
