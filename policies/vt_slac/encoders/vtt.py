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
negatives run the transformer again on the mismatched pairs. Until two tokens meet, though, a negative's tokens
are positives' tokens: the first block's LayerNorm and q/k/v projections are gathered, not recomputed, and the
last block runs for the alignment token alone.

``SlacConfig.vtt_matmul_rewrites`` computes the same sums with fewer or faster kernels (see ``linear``,
``SelfAttention._q_and_kv_weights`` and ``VTTEncoder._patches``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from vt_slac.config import SlacConfig
from vt_slac.encoders.base import LEAKY_SLOPE, VisuoTactileEncoder, compute_dtype, scale_wrench

TACTILE_TOKENS = 2
TOKEN_COMPRESSION = (96, 32)
FEATURE_HIDDEN = 640


def explicit_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, scale: float | None = None) -> torch.Tensor:
    """softmax(q k^T * scale) v written out: what ``scaled_dot_product_attention`` computes (no mask, no dropout);
    ``scale`` defaults to 1/sqrt(head_dim), as SDPA's.

    On CPU at VTT's sizes (40 tokens, head dim 48) torch's SDPA kernels are the slow part: the flash kernel's
    bf16 backward, and the math backend's fp32 upcast and fully-masked-row checks, which this has no use for
    (no mask). These two batched matmuls and a softmax took about a third of the math backend's time for forward
    + backward and half the flash kernel's for forward only (benchmarks/slac_kernels.py; docs/policies.md).
    """
    scale = q.shape[-1] ** -0.5 if scale is None else scale
    scores = (q if scale == 1.0 else q * scale) @ k.transpose(-2, -1)
    return torch.softmax(scores, dim=-1) @ v


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, bias_after: bool) -> torch.Tensor:
    """``F.linear``; with ``bias_after`` on CPU, the matmul first and the bias added in place: in bf16 torch's
    addmm (the bias folded into the matmul) ran slower than mm plus an add on this project's CPU
    (benchmarks/slac_kernels.py, ``vtt_linear_fwd_ms``; docs/policies.md)."""
    if not (bias_after and x.device.type == "cpu"):
        return F.linear(x, weight, bias)
    out = torch.matmul(x, weight.t())  # the matmul's backward needs its inputs, not its output: add_ is safe
    return out.add_(bias.to(out.dtype))


class Linear(nn.Linear):
    """``nn.Linear`` (same parameters) whose forward is ``linear``."""

    def __init__(self, in_features: int, out_features: int, bias_after: bool = False):
        super().__init__(in_features, out_features)
        self.bias_after = bias_after

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return linear(x, self.weight, self.bias, self.bias_after)


class SelfAttention(nn.Module):
    """Multi-head self-attention in two steps: ``project`` (tokens -> q, k, v side by side) and ``attend``, so
    that a caller can reuse projections of tokens it has seen before (VTT's alignment negatives)."""

    def __init__(self, width: int, heads: int, explicit_on_cpu: bool = False, matmul_rewrites: bool = False):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = Linear(width, width, bias_after=matmul_rewrites)
        self.explicit_on_cpu = explicit_on_cpu
        self.matmul_rewrites = matmul_rewrites

    def _q_and_kv_weights(self):
        """(weight, bias) of q (width rows) and of k and v (2 width rows); with ``matmul_rewrites`` q's come
        pre-scaled by 1/sqrt(head_dim): the scale then costs a pass over 384 x 384 weights, not over every query."""
        width = self.qkv.in_features
        w_q, w_kv = self.qkv.weight.split((width, 2 * width))
        b_q, b_kv = self.qkv.bias.split((width, 2 * width))
        if self.matmul_rewrites:
            scale = (width // self.heads) ** -0.5
            w_q, b_q = w_q * scale, b_q * scale
        return (w_q, b_q), (w_kv, b_kv)

    def project(self, x: torch.Tensor) -> torch.Tensor:
        """(n, tokens, width) -> q, k, v side by side (n, tokens, 3 width)."""
        if not self.matmul_rewrites:
            return self.qkv(x)
        (w_q, b_q), (w_kv, b_kv) = self._q_and_kv_weights()
        return linear(x, torch.cat([w_q, w_kv]), torch.cat([b_q, b_kv]), bias_after=True)

    def attend(self, qkv: torch.Tensor) -> torch.Tensor:
        """The projections of ``project`` -> the attention output (n, tokens, width)."""
        n, tokens, width = qkv.shape[0], qkv.shape[1], qkv.shape[2] // 3
        q, k, v = qkv.view(n, tokens, 3, self.heads, width // self.heads).permute(2, 0, 3, 1, 4)
        return self._output(q, k, v)

    def attend_one(self, x: torch.Tensor, query: int) -> torch.Tensor:
        """(n, tokens, width) -> the output of token ``query`` alone (n, 1, width): q for that token, k and v for
        all of them (the same weights)."""
        n, width = x.shape[0], x.shape[2]
        split = lambda t: t.view(n, -1, self.heads, width // self.heads).transpose(1, 2)  # noqa: E731
        (w_q, b_q), (w_kv, b_kv) = self._q_and_kv_weights()
        q = split(linear(x[:, query: query + 1], w_q, b_q, self.matmul_rewrites))
        k, v = (split(t) for t in linear(x, w_kv, b_kv, self.matmul_rewrites).chunk(2, dim=-1))
        return self._output(q, k, v)

    def _output(self, q, k, v):
        n, queries = q.shape[0], q.shape[2]
        scale = 1.0 if self.matmul_rewrites else None  # pre-scaled queries
        if self.explicit_on_cpu and q.device.type == "cpu":
            out = explicit_attention(q, k, v, scale)
        else:
            out = F.scaled_dot_product_attention(q, k, v, scale=scale)  # (n, heads, queries, head_dim)
        return self.proj(out.transpose(1, 2).reshape(n, queries, -1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.attend(self.project(x))


class Block(nn.Module):
    """Pre-norm transformer block."""

    def __init__(self, width: int, heads: int, mlp_ratio: float, explicit_attention_on_cpu: bool = False,
                 matmul_rewrites: bool = False):
        super().__init__()
        hidden = int(width * mlp_ratio)
        self.norm1 = nn.LayerNorm(width)
        self.attn = SelfAttention(width, heads, explicit_attention_on_cpu, matmul_rewrites)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(Linear(width, hidden, matmul_rewrites), nn.GELU(),
                                 Linear(hidden, width, matmul_rewrites))

    def forward(self, x: torch.Tensor, qkv: torch.Tensor | None = None) -> torch.Tensor:
        """``qkv``: ``self.attn.project(self.norm1(x))`` where the caller has it already."""
        x = x + self.attn.attend(self.attn.project(self.norm1(x)) if qkv is None else qkv)
        return x + self.mlp(self.norm2(x))

    def forward_one(self, x: torch.Tensor, query: int) -> torch.Tensor:
        """Only token ``query``'s output (n, 1, width): what a last block owes a single head."""
        x = x[:, query: query + 1] + self.attn.attend_one(self.norm1(x), query)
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
                                            config.vtt_explicit_attention_on_cpu, config.vtt_matmul_rewrites)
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
        if self.config.vtt_matmul_rewrites:
            # the patches do not overlap (stride = kernel): the conv is one matmul of the cut-out patches, each
            # flattened as the conv weight is (channel, row, column), by the weight viewed (width, 3 p p)
            n, channels, height, width = images.shape
            p = self.config.vtt_patch_size
            images = images.to(compute_dtype(images))  # cast before cutting: the cut copies half the bytes
            cut = images.view(n, channels, height // p, p, width // p, p).permute(0, 2, 4, 1, 3, 5)
            weight = self.patch_embed.weight
            out = linear(cut.reshape(n * self.num_patches, -1), weight.flatten(1), self.patch_embed.bias,
                         bias_after=True)
            return out.view(n, self.num_patches, -1)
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

    def _as_negatives(self, t, negative_source, steps):
        """Per-token rows of the positives (num_pos, tokens, C) -> those rows for the negatives.

        A negative's every token equals a positive's: its image patches and its alignment and contact tokens are
        those of the same frame of sequence i (the first num_neg sequences), its tactile tokens those of the
        same frame of sequence ``negative_source[i]``. This holds for the input tokens and, token by token, for
        anything computed from them before two tokens meet: the first block's LayerNorm and q/k/v projections.
        """
        own = t[: negative_source.shape[0] * steps]
        start, end = self.num_patches, self.num_tokens  # the tactile tokens
        tactile = t[:, start:end].unflatten(0, (-1, steps))[negative_source].flatten(0, 1)
        return torch.cat([own[:, :start], tactile, own[:, end:]], dim=1)

    def forward_with_negatives(self, images, wrench, wrench_history, negative_source):
        batch, steps = images.shape[:2]
        num_neg, num_pos = negative_source.shape[0], batch * steps
        as_negatives = lambda t: self._as_negatives(t, negative_source, steps)  # noqa: E731
        tokens = self._tokens(self._patches(images.flatten(0, 1)), wrench.flatten(0, 1))  # the positives'
        # then one pass over positives and negatives together: bigger matmuls, one call per layer
        first, *middle, last = self.blocks if len(self.blocks) > 1 else (None, *self.blocks)  # depth 1: no first
        x = torch.cat([tokens, as_negatives(tokens)])
        if first is not None:  # the negatives' first q/k/v projections are the positives', gathered
            qkv = first.attn.project(first.norm1(tokens))
            x = first(x, qkv=torch.cat([qkv, as_negatives(qkv)]))
        for block in middle:
            x = block(x)
        feature, align, contact = self._heads(last(x[:num_pos]))
        # a negative needs only its alignment logit: the last block computes just the alignment token's output
        # (exactly what the full block gives that token; 1700 -> 1620 GFLOP per update when it came in)
        align_neg = self.align_head(self.norm(last.forward_one(x[num_pos:], query=self.num_tokens)[:, 0]))
        unflat = lambda t, n: t.unflatten(0, (n, steps))  # noqa: E731
        return (unflat(feature, batch), unflat(align, batch), unflat(contact, batch), unflat(align_neg, num_neg))
