"""The actor's input while acting: the last S frames and S-1 actions of one episode."""

from __future__ import annotations

import numpy as np
import torch

from vt_slac import constants as C


class ObservationHistory:
    """The actor's input while acting: the last S frames and the last S-1 actions.

    At an episode start the history is zero-padded: S-1 all-zero frames and actions, then the reset frame, as
    the actor meets windows from the first steps of episodes the same way in training.
    """

    def __init__(self, seq_len: int, action_dim: int):
        self.seq_len, self.action_dim = seq_len, action_dim
        self.images: np.ndarray | None = None  # (S, 3, H, W) uint8

    def reset(self, obs: dict) -> None:
        pixels = np.asarray(obs[C.OBS_PIXELS])
        history = np.asarray(obs[C.OBS_WRENCH_HISTORY], dtype=np.float32)
        if pixels.ndim != 3 or pixels.shape[2] != 3 or pixels.dtype != np.uint8:
            raise ValueError(f"obs['pixels'] has shape {pixels.shape} dtype {pixels.dtype}, expected (H, W, 3) uint8")
        s = self.seq_len
        self.images = np.zeros((s, 3, *pixels.shape[:2]), dtype=np.uint8)
        self.wrench = np.zeros((s, 6), dtype=np.float32)
        self.wrench_history = np.zeros((s, *history.shape), dtype=np.float32)
        self.actions = np.zeros((s - 1, self.action_dim), dtype=np.float32)
        self._put(obs)

    def _put(self, obs: dict) -> None:
        self.images[-1] = np.asarray(obs[C.OBS_PIXELS]).transpose(2, 0, 1)
        self.wrench[-1] = obs[C.OBS_WRENCH]
        self.wrench_history[-1] = obs[C.OBS_WRENCH_HISTORY]

    def append(self, action, obs: dict) -> None:
        if self.images is None:
            raise RuntimeError("ObservationHistory.append before reset(obs)")
        for array in (self.images, self.wrench, self.wrench_history, self.actions):
            array[:-1] = array[1:].copy()
        self.actions[-1] = action
        self._put(obs)

    def arrays(self) -> dict[str, np.ndarray]:
        """(S, ...) frames and (S-1, A) actions (the history's own buffers, not copies)."""
        if self.images is None:
            raise RuntimeError("ObservationHistory used before reset(obs)")
        return {C.IMAGES: self.images, C.WRENCH: self.wrench, C.WRENCH_HISTORY: self.wrench_history,
                C.ACTIONS: self.actions}

    def tensors(self, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        """(1, S, ...) frames and (1, S-1, A) actions."""
        return {k: torch.from_numpy(v).unsqueeze(0).to(device) for k, v in self.arrays().items()}
