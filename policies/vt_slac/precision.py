"""How the encoders compute: the ``precision`` choices of ``SLAC`` and whether a device runs bfloat16 natively."""

from __future__ import annotations

import functools

import torch

PRECISIONS = ("auto", "bf16", "fp32")


@functools.lru_cache(maxsize=None)
def computes_bf16_natively(device: torch.device) -> bool:
    """Whether ``device`` has bfloat16 kernels for every op the encoders run. On the CPU that is oneDNN's own test
    (AVX-512 or AMX): on an AVX2-only CPU oneDNN has no bf16 LSTM at all and its bf16 convolutions are reference
    loops far slower than fp32."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    if device.type == "cpu":
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return False
