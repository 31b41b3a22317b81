"""VTT baseline: Chen et al.'s Visuo-Tactile Transformer.

- image: a conv patch embedding cuts it into 14x14 patches (36 tokens at 84x84), width 384;
- tactile: the 6-D wrench projected to 2 tokens;
- a learnable alignment token and a learnable contact token; learned position embeddings;
- 6 pre-norm transformer blocks (width 384, 8 heads, MLP ratio 4), a final LayerNorm;
- every image/tactile token compressed 384 -> 96 -> 32, the flattened tokens through an MLP -> 640 -> 288 (the
  feature); the alignment and contact heads read their own tokens.

Image and tactile tokens attend to each other in every block, so the encoder is not separable: an alignment
negative (a frame's image tokens with another sequence's tactile tokens) runs through the whole transformer, in
one pass with the positives.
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
    """softmax(q k^T / sqrt(head_dim)) v written out: what ``scaled_dot_product_attention`` computes with no mask
    and no dropout."""
    scores = (q * q.shape[-1] ** -0.5) @ k.transpose(-2, -1)
    return torch.softmax(scores, dim=-1) @ v


def attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Multi-head attention (n, heads, tokens, head_dim), by device: on CPU ``explicit_attention``, because at
    VTT's 40 tokens torch's CPU kernels for ``scaled_dot_product_attention`` are the slower way (the flash kernel's
    bf16 backward; the math backend upcasts to fp32; ``attention_*`` in benchmarks/slac_kernels.py); elsewhere
    ``scaled_dot_product_attention``."""
    if q.device.type == "cpu":
        return explicit_attention(q, k, v)
    return F.scaled_dot_product_attention(q, k, v)


class SelfAttention(nn.Module):
    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, tokens, width = x.shape
        q, k, v = self.qkv(x).view(n, tokens, 3, self.heads, width // self.heads).permute(2, 0, 3, 1, 4)
        return self.proj(attention(q, k, v).transpose(1, 2).reshape(n, tokens, width))


class Block(nn.Module):
    """Pre-norm transformer block."""

    def __init__(self, width: int, heads: int, mlp_ratio: float):
        super().__init__()
        hidden = int(width * mlp_ratio)
        self.norm1 = nn.LayerNorm(width)
        self.attn = SelfAttention(width, heads)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, hidden), nn.GELU(), nn.Linear(hidden, width))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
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
        self.blocks = nn.Sequential(*[Block(width, config.vtt_heads, config.vtt_mlp_ratio)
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
        tokens = self._tokens(self._patches(images.flatten(0, 1)), wrench.flatten(0, 1))
        # the input tokens of a frame are its image's and its wrench's, side by side: negative i is then sequence
        # i's tokens with the tactile tokens of the same frame of sequence negative_source[i]
        per_sequence = tokens.unflatten(0, (batch, steps))
        tactile = slice(self.num_patches, self.num_tokens)
        negatives = torch.cat([per_sequence[:num_neg, :, : tactile.start], per_sequence[negative_source, :, tactile],
                               per_sequence[:num_neg, :, tactile.stop:]], dim=2).flatten(0, 1)
        out = self.blocks(torch.cat([tokens, negatives]))  # one pass over positives and negatives together
        feature, align, contact = self._heads(out[:num_pos])
        align_neg = self.align_head(self.norm(out[num_pos:, -2]))  # a negative's loss reads its alignment logit only
        unflat = lambda t, n: t.unflatten(0, (n, steps))  # noqa: E731
        return unflat(feature, batch), unflat(align, batch), unflat(contact, batch), unflat(align_neg, num_neg)
