"""How the encoders compute: the ``precision`` choices of ``SLAC`` and whether a device runs bfloat16 natively."""

from __future__ import annotations

import functools

import torch

PRECISIONS = ("auto", "bf16", "fp32")


@functools.lru_cache(maxsize=None)
def computes_bf16_natively(device: torch.device) -> bool:
    """Whether ``device`` has bfloat16 kernels for every op the encoders run. On the CPU: the AVX-512 BF16 or AMX
    instructions. oneDNN's own test (``torch.ops.mkldnn._is_mkldnn_bf16_supported``) also says yes on plain
    AVX-512, where it emulates bf16 and a whole update runs about half as fast as in fp32 (``results/slac_update.jsonl``,
    ``--against precision=fp32`` on an "AVX-512, no BF16" machine); on an AVX2-only CPU oneDNN has no bf16 LSTM at
    all and its bf16 convolutions are reference loops."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    if device.type == "cpu":
        has_instructions = torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
        return bool(has_instructions and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return False
