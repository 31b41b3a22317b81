"""Encoders: the interface's shapes, the PoE algebra, the KL, and heads that learn a separable signal."""

import math

import pytest
import torch
import torch.nn.functional as F

from vt_slac import ENCODERS, SlacConfig, make_encoder
from vt_slac.encoders import contact_labels, product_of_experts
from vt_slac.latent_model import gaussian_kl
from vt_slac.synthetic import tiny_config

K = 5


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _inputs(batch, steps, size, generator=None):
    return (torch.rand(batch, steps, 3, size, size, generator=generator),
            torch.randn(batch, steps, 6, generator=generator) * 20,
            torch.randn(batch, steps, K, 6, generator=generator) * 20)


@pytest.mark.parametrize("name", ENCODERS)
@pytest.mark.parametrize("size, overrides", [(84, {}), (56, {}), (64, {"vtt_patch_size": 16})])
def test_shapes_at_default_and_smaller_sizes(name, size, overrides):
    config = SlacConfig(encoder=name, image_size=size, **overrides)
    encoder = make_encoder(name, config, K)
    images, wrench, history = _inputs(2, 3, size)
    with torch.no_grad():
        feature, align, contact = encoder(images, wrench, history)
        negatives = encoder.forward_with_negatives(images, wrench, history, torch.tensor([1]))
    assert feature.shape == (2, 3, config.feature_dim)
    assert align.shape == contact.shape == (2, 3, 1)
    assert negatives[0].shape == (2, 3, config.feature_dim) and negatives[3].shape == (1, 3, 1)
    assert all(torch.isfinite(t).all() for t in (feature, align, contact))


def test_vtt_tokens_at_84():
    encoder = make_encoder("vtt", SlacConfig(encoder="vtt"), K)
    assert encoder.num_patches == 36 and encoder.num_tokens == 38


@pytest.mark.parametrize("name", ENCODERS)
def test_negatives_agree_with_forward_on_the_positive_pairs(name):
    config = tiny_config(encoder=name)
    encoder = make_encoder(name, config, K)
    encoder.sample_features = False  # PoE uses its mean, so both passes are deterministic
    images, wrench, history = _inputs(3, 2, config.image_size, torch.Generator().manual_seed(0))
    source = torch.tensor([1, 2])
    with torch.no_grad():
        feature, align, contact, align_neg = encoder.forward_with_negatives(images, wrench, history, source)
        ref = encoder(images, wrench, history)
        mismatched = encoder(images[:2], wrench[source], history[source])[1]
    torch.testing.assert_close(feature, ref[0], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(align, ref[1], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(contact, ref[2], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(align_neg, mismatched, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("depth", [1, 2])
def test_vtt_negatives_have_the_gradients_of_separate_passes(depth):
    # forward_with_negatives gathers the negatives' first-block tokens and q/k/v projections from the positives'
    # and runs the last block for the alignment token alone: the same losses and gradients as two plain passes
    config = tiny_config(encoder="vtt", vtt_depth=depth)
    encoder = make_encoder("vtt", config, K)
    images, wrench, history = _inputs(3, 2, config.image_size, torch.Generator().manual_seed(0))
    source = torch.tensor([2, 0])
    gen = torch.Generator().manual_seed(1)
    weights = [torch.randn(3, 2, config.feature_dim, generator=gen), *(torch.randn(n, 2, 1, generator=gen)
                                                                      for n in (3, 3, 2))]

    def grads(outputs):
        encoder.zero_grad()
        sum((w * out).sum() for w, out in zip(weights, outputs)).backward()
        return {name: p.grad.clone() for name, p in encoder.named_parameters()}

    gathered = grads(encoder.forward_with_negatives(images, wrench, history, source))
    separate = grads((*encoder(images, wrench, history), encoder(images[:2], wrench[source], history[source])[1]))
    assert gathered.keys() == separate.keys()
    for name, grad in gathered.items():
        torch.testing.assert_close(grad, separate[name], rtol=1e-4, atol=1e-6, msg=name)


def test_unknown_encoder_lists_valid_ones():
    with pytest.raises(ValueError, match="fusion, vtt, poe, concat"):
        SlacConfig(encoder="resnet")
    with pytest.raises(ValueError, match="valid encoders: fusion"):
        make_encoder("resnet", SlacConfig(), K)


@pytest.mark.parametrize("field, value, message", [
    ("seq_len", 1, "seq_len"), ("image_size", 8, "image_size"), ("gamma", 1.5, "gamma"), ("tau", 0.0, "tau"),
    ("lr_model", -1.0, "lr_model"), ("decoder_std", float("nan"), "decoder_std"),
    ("model_batch_size", 1, "model_batch_size"), ("ac_batch_size", 250, "ac_batch_size"),
])
def test_config_rejects_bad_values(field, value, message):
    with pytest.raises(ValueError, match=message):
        SlacConfig(**{field: value})


def test_config_vtt_needs_a_patch_multiple():
    with pytest.raises(ValueError, match="multiple of vtt_patch_size"):
        SlacConfig(encoder="vtt", image_size=64)


def test_config_round_trips_through_a_dict():
    config = SlacConfig(encoder="poe", decoder_channels=(32, 16))
    assert SlacConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown SlacConfig fields"):
        SlacConfig.from_dict({"encoderr": "poe"})


def test_kl_of_identical_gaussians_is_zero_and_matches_torch():
    mean, std = torch.randn(5, 7), torch.rand(5, 7) + 0.1
    assert torch.equal(gaussian_kl(mean, std, mean, std), torch.zeros(5, 7))
    other_mean, other_std = torch.randn(5, 7), torch.rand(5, 7) + 0.1
    expected = torch.distributions.kl_divergence(torch.distributions.Normal(mean, std),
                                                 torch.distributions.Normal(other_mean, other_std))
    torch.testing.assert_close(gaussian_kl(mean, std, other_mean, other_std), expected)


def test_product_of_one_expert_and_the_prior_is_closed_form():
    mu, var = torch.randn(4, 6), torch.rand(4, 6) + 0.05
    mean, variance = product_of_experts(torch.stack([mu, torch.zeros_like(mu)]),
                                        torch.stack([var, torch.ones_like(var)]))
    # N(mu, var) * N(0, 1)  ∝  N(mu / (1 + var), var / (1 + var))
    torch.testing.assert_close(mean, mu / (1 + var))
    torch.testing.assert_close(variance, var / (1 + var))


def test_contact_label_is_force_norm_over_threshold():
    wrench = torch.tensor([[9.0, 9.0, 9.0, 100.0, 0, 0], [8.0, 8.0, 8.0, 0, 0, 0]])  # |F| = 15.6 and 13.9
    assert contact_labels(wrench, 15.0).squeeze(-1).tolist() == [1.0, 0.0]


@pytest.mark.parametrize("name", ENCODERS)
def test_alignment_and_contact_heads_learn_a_separable_signal(name):
    """Images whose brightness encodes the force; contact when the force is large. 600 Adam steps
    must separate matched from shuffled pairs and contact from free motion."""
    torch.manual_seed(0)
    size = 32 if name == "fusion_seed" else 16  # the published trunk's padding-1 convs leave no map of 16 px
    config = tiny_config(encoder=name, image_size=size, conv_channels=(8, 8, 8), vtt_patch_size=8)
    encoder = make_encoder(name, config, K)
    optimizer = torch.optim.Adam(encoder.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(1)

    def batch(n=32):
        level = torch.rand(n, 1, generator=g)  # the hidden state: 0 = free, 1 = pressing hard
        images = level.view(n, 1, 1, 1, 1).expand(n, 1, 3, size, size).clone()
        force = 40.0 * level + torch.randn(n, 1, generator=g)
        wrench = torch.zeros(n, 1, 6)
        wrench[..., 2] = force
        history = wrench.unsqueeze(2).expand(n, 1, K, 6).clone()
        return images, wrench, history, contact_labels(wrench, config.contact_threshold)

    for _ in range(600):  # 300 left fusion at 0.77 alignment accuracy on an AVX2 CPU (0.98-0.99 at 600, seeds 0-2)
        images, wrench, history, labels = batch()
        source = (torch.arange(32) + 16) % 32  # half a batch away: mismatched levels
        _, align, contact, align_neg = encoder.forward_with_negatives(images, wrench, history, source)
        loss = (F.binary_cross_entropy_with_logits(align, torch.ones_like(align))
                + F.binary_cross_entropy_with_logits(align_neg, torch.zeros_like(align_neg))
                + F.binary_cross_entropy_with_logits(contact, labels))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    encoder.eval()
    images, wrench, history, labels = batch(256)
    with torch.no_grad():
        level = images[:, 0, 0, 0, 0]
        source = torch.argsort(torch.rand(256, generator=g))
        far = (level - level[source]).abs() > 0.3  # clearly mismatched pairs
        _, align, contact, align_neg = encoder.forward_with_negatives(images, wrench, history, source)
    contact_acc = ((contact > 0).float() == labels).float().mean().item()
    align_acc = 0.5 * ((align > 0).float().mean() + (align_neg[far] < 0).float().mean()).item()
    assert contact_acc > 0.9, f"{name}: contact accuracy {contact_acc:.2f}"
    if name != "fusion_seed":  # as published, its alignment head is linear: it cannot compare the two streams
        assert align_acc > 0.8, f"{name}: alignment accuracy {align_acc:.2f}"
    assert math.isfinite(loss.item())


def test_fusion_seed_is_the_published_model():
    """At 84x84 the published trunk ends in a 1x1 map (256 image values); the tactile path reads only the
    end-of-step wrench; the fusion is one scalar gate per frame; every parameter gets a gradient."""
    config = SlacConfig(encoder="fusion_seed")
    encoder = make_encoder("fusion_seed", config, K)
    assert encoder.conv.out_dim == 256 and encoder.image_norm.normalized_shape == (256,)
    assert (encoder.lstm.num_layers, encoder.lstm.hidden_size) == (2, 64)
    assert encoder.gate.weight[-2].out_features == 1
    images, wrench, history = _inputs(2, 3, 84, torch.Generator().manual_seed(0))
    feature, align, contact = encoder(images, wrench, history)
    with torch.no_grad():
        other_history = encoder(images, wrench, torch.randn_like(history) * 20)
    for ours, theirs in zip((feature, align, contact), other_history):
        torch.testing.assert_close(ours.detach(), theirs)  # wrench_history is not an input of the published model
    (feature.square().mean() + align.mean() + contact.mean()).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in encoder.parameters())
    # LayerNorm is blind to a positive scale, so the published gate changes the fused vector only through
    # LayerNorm's epsilon: the "attention" is nearly the identity
    gated = encoder.norm(encoder.gate(torch.cat([encoder.encode_image(images[0]),
                                                 encoder.encode_tactile(wrench[0], history[0])], dim=-1)))
    ungated = encoder.norm(torch.cat([encoder.encode_image(images[0]), encoder.encode_tactile(wrench[0], history[0])],
                                     dim=-1))
    torch.testing.assert_close(gated, ungated, rtol=1e-3, atol=1e-3)
    assert make_encoder("fusion_seed", SlacConfig(encoder="fusion_seed", image_size=64), K).conv.out_dim == 256


def test_the_input_ablation_swaps_what_the_tactile_stream_reads():
    """fusion_k1 reads only the end-of-step wrench (a history of one sample), concat_history the whole history:
    changing the earlier samples of the history moves concat_history's features and leaves fusion_k1's alone."""
    g = torch.Generator().manual_seed(0)
    images, wrench, history = _inputs(2, 3, 32, g)
    history[..., -1, :] = wrench  # the env's end-of-step wrench is the history's last row
    earlier = history.clone()
    earlier[..., :-1, :] += 30.0 * torch.randn(earlier[..., :-1, :].shape, generator=g)
    for name, moves in (("fusion_k1", False), ("concat_history", True), ("fusion", True), ("concat", False)):
        torch.manual_seed(0)
        config = tiny_config(encoder=name)
        encoder = make_encoder(name, config, K).eval()
        with torch.no_grad():
            before, after = encoder(images, wrench, history)[0], encoder(images, wrench, earlier)[0]
        assert (not torch.allclose(before, after)) == moves, name
    k1 = make_encoder("fusion_k1", tiny_config(encoder="fusion_k1"), K)
    assert k1.lstm.input_size == 6  # fusion's own LSTM, run over one sample
    wide = make_encoder("concat_history", tiny_config(encoder="concat_history"), K)
    assert wide.tactile[0][0].in_features == 6 * K
