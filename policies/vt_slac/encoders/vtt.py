"""VTT baseline: Chen et al.'s Visuo-Tactile Transformer.

- image: a conv patch embedding cuts it into 14x14 patches (36 tokens at 84x84), width 384;
- tactile: the 6-D wrench projected to 2 tokens;
- a learnable alignment token and a learnable contact token; learned position embeddings;
- 6 pre-norm transformer blocks (width 384, 8 heads, MLP ratio 4) with
  ``torch.nn.functional.scaled_dot_product_attention`` (on CPU, by default, the same formula written out:
  ``explicit_attention``), a final LayerNorm;
- every image/tactile token compressed 384 -> 96 -> 32, the flattened tokens through an MLP -> 640 -> 288 (the
  feature); the alignment and contact heads read their own tokens.

Image and tactile tokens attend to each other in every block, so the encoder is not separable: the alignment
negatives run the transformer again on the mismatched pairs (the last block only for their alignment token).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import LEAKY_SLOPE, VisuoTactileEncoder, scale_wrench

TACTILE_TOKENS = 2
TOKEN_COMPRESSION = (96, 32)
FEATURE_HIDDEN = 640


def explicit_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """softmax(q k^T / sqrt(d)) v written out: what ``scaled_dot_product_attention`` computes (no mask, no dropout).

    On CPU at VTT's sizes (40 tokens, head dim 48) torch's SDPA kernels are the slow part: the flash kernel's
    bf16 backward, and the math backend's fp32 upcast and fully-masked-row checks, which this has no use for
    (no mask). These two batched matmuls and a softmax took about a third of the math backend's time for forward
    + backward and half the flash kernel's for forward only (benchmarks/slac_kernels.py; docs/policies.md).
    """
    scores = (q * q.shape[-1] ** -0.5) @ k.transpose(-2, -1)
    return torch.softmax(scores, dim=-1) @ v


class SelfAttention(nn.Module):
    def __init__(self, width: int, heads: int, explicit_on_cpu: bool = False):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.explicit_on_cpu = explicit_on_cpu

    def forward(self, x: torch.Tensor, query: int | None = None) -> torch.Tensor:
        """(n, tokens, width) -> the same; with ``query``, only that token's output (n, 1, width)."""
        n, tokens, width = x.shape
        head_dim = width // self.heads
        if query is None:
            q, k, v = self.qkv(x).view(n, tokens, 3, self.heads, head_dim).permute(2, 0, 3, 1, 4)
        else:  # the same weights: q for one token, k and v for all of them
            split = lambda t: t.view(n, -1, self.heads, head_dim).transpose(1, 2)  # noqa: E731
            w_q, w_kv = self.qkv.weight.split((width, 2 * width))
            b_q, b_kv = self.qkv.bias.split((width, 2 * width))
            q = split(F.linear(x[:, query: query + 1], w_q, b_q))
            k, v = (split(t) for t in F.linear(x, w_kv, b_kv).chunk(2, dim=-1))
        if self.explicit_on_cpu and x.device.type == "cpu":
            out = explicit_attention(q, k, v)
        else:
            out = F.scaled_dot_product_attention(q, k, v)  # (n, heads, queries, head_dim)
        return self.proj(out.transpose(1, 2).reshape(n, -1, width))


class Block(nn.Module):
    """Pre-norm transformer block."""

    def __init__(self, width: int, heads: int, mlp_ratio: float, explicit_attention_on_cpu: bool = False):
        super().__init__()
        hidden = int(width * mlp_ratio)
        self.norm1 = nn.LayerNorm(width)
        self.attn = SelfAttention(width, heads, explicit_attention_on_cpu)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, hidden), nn.GELU(), nn.Linear(hidden, width))

    def forward(self, x: torch.Tensor, query: int | None = None) -> torch.Tensor:
        """With ``query``, only that token's output (n, 1, width): what a last block owes a single head."""
        residual = x if query is None else x[:, query: query + 1]
        x = residual + self.attn(self.norm1(x), query)
        return x + self.mlp(self.norm2(x))


class VTTEncoder(VisuoTactileEncoder):
    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__(config, wrench_history_len)
        width, patch = config.vtt_width, config.vtt_patch_size
        self.num_patches = (config.image_size // patch) ** 2
        self.num_tokens = self.num_patches + TACTILE_TOKENS  # the tokens that make the feature
        self.patch_embed = nn.Conv2d(3, width, kernel_size=patch, stride=patch)
        self.tactile_embed = nn.Linear(6, TACTILE_TOKENS * width)
        self.align_token = nn.Parameter(torch.zeros(1, 1, width))
        self.contact_token = nn.Parameter(torch.zeros(1, 1, width))
        self.pos_embed = nn.Parameter(torch.zeros(1, self.num_tokens + 2, width))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.trunc_normal_(self.align_token, std=0.02)
        nn.init.trunc_normal_(self.contact_token, std=0.02)
        self.blocks = nn.Sequential(*[Block(width, config.vtt_heads, config.vtt_mlp_ratio,
                                            config.vtt_explicit_attention_on_cpu)
                                      for _ in range(config.vtt_depth)])
        self.norm = nn.LayerNorm(width)
        mid, small = TOKEN_COMPRESSION
        self.compress = nn.Sequential(nn.Linear(width, mid), nn.LeakyReLU(LEAKY_SLOPE), nn.Linear(mid, small))
        self.feature_mlp = nn.Sequential(nn.Linear(self.num_tokens * small, FEATURE_HIDDEN), nn.LeakyReLU(LEAKY_SLOPE),
                                         nn.Linear(FEATURE_HIDDEN, config.feature_dim))
        self.align_head = nn.Linear(width, 1)
        self.contact_head = nn.Linear(width, 1)

    def _patches(self, images):
        """(n, 3, H, W) -> the image patch embeddings (n, P, width)."""
        if self.config.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        return self.patch_embed(images).flatten(2).transpose(1, 2)

    def _tokens(self, patches, wrench):
        """The input tokens: image patches, tactile, alignment, contact (n, num_tokens + 2, width)."""
        n = patches.shape[0]
        tactile = self.tactile_embed(scale_wrench(wrench, self.config.force_normalization))
        tactile = tactile.view(n, TACTILE_TOKENS, -1).to(patches.dtype)
        special = torch.cat([self.align_token, self.contact_token], dim=1).expand(n, -1, -1).to(patches.dtype)
        return torch.cat([patches, tactile, special], dim=1) + self.pos_embed.to(patches.dtype)

    def _heads(self, tokens):
        tokens = self.norm(tokens)
        feature = self.feature_mlp(self.compress(tokens[:, : self.num_tokens]).flatten(1))
        return feature, self.align_head(tokens[:, -2]), self.contact_head(tokens[:, -1])

    def _forward_flat(self, images, wrench, wrench_history):
        return self._heads(self.blocks(self._tokens(self._patches(images), wrench)))

    def forward_with_negatives(self, images, wrench, wrench_history, negative_source):
        batch, steps = images.shape[:2]
        num_neg, num_pos = negative_source.shape[0], batch * steps
        # a negative's images are those of one of the first num_neg sequences: their patches are computed once
        patches = self._patches(images.flatten(0, 1))
        # one pass over positives and negatives together: bigger matmuls, one call per layer
        tokens = self._tokens(torch.cat([patches, patches[: num_neg * steps]]),
                              torch.cat([wrench.flatten(0, 1), wrench[negative_source].flatten(0, 1)]))
        tokens = self.blocks[:-1](tokens)
        last = self.blocks[-1]
        feature, align, contact = self._heads(last(tokens[:num_pos]))
        # a negative needs only its alignment logit: the last block computes just the alignment token's output
        # (exactly what the full block gives that token; ~6 % of a VTT update's FLOPs saved)
        align_token = self.num_tokens
        align_neg = self.align_head(self.norm(last(tokens[num_pos:], query=align_token)[:, 0]))
        unflat = lambda t, n: t.unflatten(0, (n, steps))  # noqa: E731
        return (unflat(feature, batch), unflat(align, batch), unflat(contact, batch), unflat(align_neg, num_neg))
