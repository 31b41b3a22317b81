"""The learning core's input checks: a batch's shapes, dtypes and finiteness where it comes in, and the losses'
finiteness before an optimizer step."""

from __future__ import annotations

import math

import torch

from vt_slac import constants as C


def validate_batch(batch: dict, image_size: int, action_dim: int, wrench_history_len: int,
                   min_frames: int) -> None:
    """Shapes, dtypes and finiteness of a batch; errors name the tensor and the expected shape."""
    missing = [k for k in C.BATCH_KEYS if k not in batch]
    if missing:
        raise KeyError(f"batch is missing {missing}; a SLAC batch has keys {list(C.BATCH_KEYS)}")
    for key in C.BATCH_KEYS:
        if not isinstance(batch[key], torch.Tensor):
            raise TypeError(f"batch[{key!r}] is a {type(batch[key]).__name__}, expected a torch.Tensor")
    images = batch[C.IMAGES]
    if images.ndim != 5 or images.shape[2:] != (3, image_size, image_size):
        raise ValueError(f"batch['images'] has shape {tuple(images.shape)}, expected (B, T, 3, {image_size}, "
                         f"{image_size})")
    if images.dtype != torch.uint8:
        raise TypeError(f"batch['images'] has dtype {images.dtype}, expected torch.uint8 (raw pixels 0..255)")
    b, t = images.shape[:2]
    if t < min_frames:
        raise ValueError(f"batch['images'] has {t} frames, expected at least seq_len + 1 = {min_frames}")
    expected = {
        C.WRENCH: (b, t, 6), C.WRENCH_HISTORY: (b, t, wrench_history_len, 6), C.ACTIONS: (b, t - 1, action_dim),
        C.REWARDS: (b, t - 1, 1), C.DONES: (b, t - 1, 1),
    }
    for key, shape in expected.items():
        value = batch[key]
        if tuple(value.shape) != shape:
            raise ValueError(f"batch[{key!r}] has shape {tuple(value.shape)}, expected {shape}")
        if key != C.DONES and value.dtype != torch.float32:
            raise TypeError(f"batch[{key!r}] has dtype {value.dtype}, expected torch.float32")
        if key != C.DONES and not torch.isfinite(value).all():
            raise ValueError(f"batch[{key!r}] {shape} contains NaN or inf")


def check_finite(losses: dict[str, torch.Tensor], step: int) -> None:
    """Stop before an optimizer step would write NaN/inf into the weights."""
    values = torch.stack([v.detach().float() for v in losses.values()])
    if not torch.isfinite(values).all():
        bad = [name for name, v in zip(losses, values.tolist()) if not math.isfinite(v)]
        raise FloatingPointError(f"SLAC update {step}: loss {', '.join(bad)} is not finite "
                                 f"({ {k: float(v) for k, v in zip(losses, values.tolist())} }); no weight was "
                                 f"changed by this step")
