"""What every visuo-tactile encoder shares: the interface, the conv trunk, wrench scaling, the contact label."""

from __future__ import annotations

import torch
from torch import nn

from vt_slac.config import SlacConfig

LEAKY_SLOPE = 0.2


def conv_output_size(size: int, kernel: int, stride: int, padding: int) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def conv_layout(x: torch.Tensor, nhwc_on_cpu: bool = True) -> torch.Tensor:
    """The input of a conv stack in the layout it runs fastest in: channels-last (NHWC) on CPU, where oneDNN's
    convolutions and their backward are faster on it (``--against layout=nchw`` of benchmarks/slac_update.py);
    as it is on other devices (not measured there). Only the activations change layout: the weights, so their
    gradients and optimizer state, stay contiguous NCHW (safetensors, which LeRobot saves them with, needs that).
    ``nhwc_on_cpu=False``: NCHW everywhere, the reference the tests and the benchmark compare with."""
    if nhwc_on_cpu and x.device.type == "cpu":
        return x.contiguous(memory_format=torch.channels_last)
    return x


def run_convs_in_nchw(module: nn.Module) -> None:
    """Every conv stack in ``module`` (``ConvTrunk``, the image decoder) runs NCHW on every device from now on."""
    for m in module.modules():
        if hasattr(m, "nhwc_on_cpu"):
            m.nhwc_on_cpu = False


class ConvTrunk(nn.Module):
    """6x6 stride-2 convolutions with LeakyReLU(0.2), optionally a last 3x3 stride-2 one; flattened.

    ``padding`` (of the 6x6 convs) and ``last_padding`` (of the 3x3) default to ours, 2 and 1; the seed authors'
    published trunk uses 1 and 0.
    """

    def __init__(self, image_size: int, channels: tuple[int, ...], last_3x3_channels: int | None = None,
                 padding: int = 2, last_padding: int = 1):
        super().__init__()
        layers: list[nn.Module] = []
        in_channels, size = 3, image_size
        for out_channels in channels:
            layers += [nn.Conv2d(in_channels, out_channels, 6, stride=2, padding=padding), nn.LeakyReLU(LEAKY_SLOPE)]
            in_channels, size = out_channels, conv_output_size(size, 6, 2, padding)
        if last_3x3_channels is not None:
            layers += [nn.Conv2d(in_channels, last_3x3_channels, 3, stride=2, padding=last_padding),
                       nn.LeakyReLU(LEAKY_SLOPE)]
            in_channels, size = last_3x3_channels, conv_output_size(size, 3, 2, last_padding)
        if size < 1:
            raise ValueError(f"image_size={image_size} is too small for {len(layers) // 2} stride-2 convolutions")
        self.net = nn.Sequential(*layers)
        self.out_dim = in_channels * size * size
        self.nhwc_on_cpu = True  # see conv_layout

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) float -> (N, out_dim)."""
        # reshape, not view: a channels-last map is not contiguous in NCHW order
        return self.net(conv_layout(images, self.nhwc_on_cpu)).reshape(images.shape[0], -1)


def scale_wrench(wrench: torch.Tensor, force_normalization: float) -> torch.Tensor:
    """Forces and torques divided by the same constant, as the original (50 N)."""
    return wrench / force_normalization


def contact_labels(wrench: torch.Tensor, threshold: float) -> torch.Tensor:
    """(..., 6) wrench in N -> (..., 1) float 1.0 where |F| > threshold."""
    return (torch.linalg.vector_norm(wrench[..., :3], dim=-1, keepdim=True) > threshold).to(wrench.dtype)


class VisuoTactileEncoder(nn.Module):
    """Interface: ``forward(images, wrench, wrench_history) -> (feature, align_logit, contact_logit)``.

    images (B, S, 3, H, W) float in [0, 1], wrench (B, S, 6), wrench_history (B, S, K, 6) ->
    feature (B, S, feature_dim), align_logit (B, S, 1), contact_logit (B, S, 1). Heads return logits.

    Encoders whose image and tactile streams only meet in a fusion stage ("separable": fusion, concat, poe)
    implement ``encode_image``, ``encode_tactile`` and ``fuse``; the alignment negatives then reuse the image
    features instead of running the image stream again. VTT overrides ``forward_with_negatives``.
    """

    def __init__(self, config: SlacConfig, wrench_history_len: int):
        super().__init__()
        self.config = config
        self.wrench_history_len = wrench_history_len
        self.feature_dim = config.feature_dim

    # separable encoders ---------------------------------------------------------------------------------
    def encode_image(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, Dv)."""
        raise NotImplementedError

    def encode_tactile(self, wrench: torch.Tensor, wrench_history: torch.Tensor) -> torch.Tensor:
        """(N, 6), (N, K, 6) -> (N, Dt)."""
        raise NotImplementedError

    def fuse(self, image_feature: torch.Tensor, tactile_feature: torch.Tensor):
        """(N, Dv), (N, Dt) -> feature (N, D), align_logit (N, 1), contact_logit (N, 1)."""
        raise NotImplementedError

    # the interface --------------------------------------------------------------------------------------
    def forward(self, images: torch.Tensor, wrench: torch.Tensor, wrench_history: torch.Tensor):
        batch, steps = images.shape[:2]
        flat = self._forward_flat(images.flatten(0, 1), wrench.flatten(0, 1), wrench_history.flatten(0, 1))
        return tuple(out.unflatten(0, (batch, steps)) for out in flat)

    def _forward_flat(self, images, wrench, wrench_history):
        return self.fuse(self.encode_image(images), self.encode_tactile(wrench, wrench_history))

    def forward_with_negatives(self, images, wrench, wrench_history, negative_source: torch.Tensor):
        """The forward pass plus alignment logits of mismatched pairs.

        ``negative_source`` (N,) long: the negative pair ``i`` combines the images of sequence ``i`` with the
        tactile stream (all S frames) of sequence ``negative_source[i]`` (another sequence), so it covers the
        first N sequences. Returns feature, align_logit, contact_logit as ``forward`` and the negatives'
        alignment logits (N, S, 1).
        """
        batch, steps = images.shape[:2]
        num_neg = negative_source.shape[0]
        image_feature = self.encode_image(images.flatten(0, 1))
        tactile_feature = self.encode_tactile(wrench.flatten(0, 1), wrench_history.flatten(0, 1))
        feature, align, contact = self.fuse(image_feature, tactile_feature)
        image_neg = image_feature.unflatten(0, (batch, steps))[:num_neg].flatten(0, 1)
        tactile_neg = tactile_feature.unflatten(0, (batch, steps))[negative_source].flatten(0, 1)
        _, align_neg, _ = self.fuse(image_neg, tactile_neg)
        unflat = lambda t, n: t.unflatten(0, (n, steps))  # noqa: E731
        return unflat(feature, batch), unflat(align, batch), unflat(contact, batch), unflat(align_neg, num_neg)
