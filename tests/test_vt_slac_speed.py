"""Every speed switch of SlacConfig matches the plain fp32 path within a stated tolerance.

- channels_last (NHWC convs): same math, fp32 rounding only: rtol 1e-4, atol 1e-5.
- bf16_autocast / bf16_decoder (encoder / decoder matmuls and convs in bfloat16, 8-bit mantissa): features within
  5 % relative L2 error of fp32, model losses within 2 %.
- ac_windows_per_sequence (encode each frame once, cut the windows afterwards): identical to feeding the windows
  one by one: rtol 1e-4.
- share_model_frames (the actor-critic step reuses the model batch's features): identical to re-encoding the
  same frames with the encoder as it was *before* the model step (the one difference from sampling a fresh
  batch after the model step, besides the windows being drawn from the model batch's sequences): rtol 1e-4.
- compile: torch.compile'd encoder and decoder equal eager: rtol 1e-4.
- fused_adam (torch's fused Adam kernel): the same weights as the per-tensor Adam after two updates: rtol 1e-4.
- vtt_explicit_attention_on_cpu (softmax(q k^T / sqrt(d)) v written out instead of scaled_dot_product_attention):
  the same attention as SDPA (fp32 rtol 1e-4; bf16 within 1 % relative L2, as SDPA's own bf16 kernels), and the
  same model losses and encoder gradients, fp32: rtol 1e-4.
- vtt_matmul_rewrites (the patch embedding as a matmul over the cut-out patches, the attention scale folded into
  the query weights, biases added after the matmul on CPU): the same model losses and encoder gradients, fp32:
  rtol 1e-4 (in bf16 it is covered by the bf16_autocast test, which runs with it on).
- decoder_bias_after_conv (the decoder's transposed convs add their bias after oneDNN's conv): the same decoder
  output and parameter gradients, fp32: rtol 1e-5.
- reuse_freed_memory (glibc keeps freed blocks in the heap): building a SLAC turns it on, after which a 64 MiB
  tensor comes from the heap instead of a new mmap, and memory freed by one update is reused by the next.
- the image NLL as one squared-error kernel (always on, not a switch): the elementwise Gaussian NLL's sum and
  gradient: rtol 1e-5.
"""

import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from vt_slac import ENCODERS, SLAC
from vt_slac import constants as C
from vt_slac.algorithm import windows
from vt_slac.encoders.vtt import explicit_attention
from vt_slac.synthetic import random_batch, random_replay, tiny_config

A, K = 2, 5


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _pair(fast: dict, plain: dict, **common):
    """Two SLACs with identical weights whose configs differ only in the speed switches given."""
    torch.manual_seed(0)
    a = SLAC(tiny_config(**common, **fast), A, K)
    b = SLAC(tiny_config(**common, **plain), A, K)
    b.load_state_dict(a.state_dict())
    return a, b


def _features(slac, batch):
    slac.eval()  # PoE: the mean, not a sample
    with torch.no_grad():
        return slac.encode(batch[C.IMAGES], batch[C.WRENCH], batch[C.WRENCH_HISTORY])


def _rel_l2(x, ref):
    return float((x - ref).norm() / ref.norm())


@pytest.mark.parametrize("encoder", ENCODERS)
def test_channels_last_matches_plain(encoder):
    fast, plain = _pair({"channels_last": True}, {"channels_last": False}, encoder=encoder, bf16_autocast=False)
    batch = random_batch(fast.config, 3, A, K, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(_features(fast, batch), _features(plain, batch), rtol=1e-4, atol=1e-5)
    z = torch.randn(2, 3, fast.config.z1_dim + fast.config.z2_dim)
    with torch.no_grad():
        torch.testing.assert_close(fast.latent.decoder(z), plain.latent.decoder(z), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("encoder", ENCODERS)
def test_bf16_autocast_is_close_to_fp32(encoder):
    fast, plain = _pair({"bf16_autocast": True, "bf16_decoder": True}, {"bf16_autocast": False}, encoder=encoder)
    batch = random_batch(fast.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    assert _rel_l2(_features(fast, batch), _features(plain, batch)) < 0.05
    fast.train(), plain.train()
    torch.manual_seed(1)
    fast_metrics = fast.update_model(batch)
    torch.manual_seed(1)
    plain_metrics = plain.update_model(batch)
    for key in ("model/kl", "model/image_nll", "model/reward_nll", "model/alignment", "model/contact"):
        assert fast_metrics[key] == pytest.approx(plain_metrics[key], rel=0.02, abs=1e-3), key


@pytest.mark.parametrize("encoder", ["fusion", "concat", "vtt"])
def test_windows_cut_after_encoding_match_windows_fed_one_by_one(encoder):
    s, w = 4, 3
    shared, separate = _pair({}, {}, encoder=encoder, bf16_autocast=False, seq_len=s)
    batch = random_batch(shared.config, 2, A, K, frames=s + w, generator=torch.Generator().manual_seed(0))
    explicit = {key: windows(value, s + 1 if key in C.FRAME_KEYS else s) for key, value in batch.items()}
    assert explicit[C.IMAGES].shape[:2] == (2 * w, s + 1)
    torch.manual_seed(3)
    a = shared.update_actor_critic(batch)
    torch.manual_seed(3)
    b = separate.update_actor_critic(explicit)
    assert a == pytest.approx(b, rel=1e-4, abs=1e-6)
    for (name, p), q in zip(shared.named_parameters(), separate.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)


def test_shared_model_frames_equal_pre_step_encoder_features():
    fast, ref = _pair({"share_model_frames": True}, {"share_model_frames": True}, encoder="fusion",
                      bf16_autocast=False)
    cfg = fast.config
    assert cfg.shares_model_frames
    replay = random_replay(cfg, A, K, episodes=3, steps=25)
    torch.manual_seed(5)
    fast_metrics = fast.update(replay, generator=torch.Generator().manual_seed(9))

    chunk = replay.sample(cfg.model_batch_size, torch.Generator().manual_seed(9),
                          seq_len=cfg.seq_len + cfg.ac_windows_per_sequence - 1)
    torch.manual_seed(5)
    before = copy.deepcopy(ref.encoder)  # the encoder as it was before the model step
    ref_metrics = ref.update_model(chunk)
    with torch.no_grad():
        features = before(chunk[C.IMAGES].float() / 255, chunk[C.WRENCH], chunk[C.WRENCH_HISTORY])[0]
    ref_metrics.update(ref.update_actor_critic(chunk, features=features))
    assert fast_metrics == pytest.approx(ref_metrics, rel=1e-4, abs=1e-6)
    for (name, p), q in zip(fast.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)


def test_decoder_bias_after_conv_matches_plain():
    from vt_slac.latent_model import ConvTranspose2dBiasAfter

    fast, plain = _pair({"decoder_bias_after_conv": True}, {"decoder_bias_after_conv": False}, bf16_autocast=False)
    fast_decoder, plain_decoder = fast.latent.decoder, plain.latent.decoder
    moved = [m for m in fast_decoder.modules() if isinstance(m, ConvTranspose2dBiasAfter)]
    assert len(moved) == len(fast.config.decoder_channels) - 1  # all but the RGB layer
    assert not any(isinstance(m, ConvTranspose2dBiasAfter) for m in plain_decoder.modules())
    with torch.no_grad():  # biases far from their near-zero init, so that a misplaced one shows
        for m in moved:
            m.bias.normal_()
    plain_decoder.load_state_dict(fast_decoder.state_dict())
    z = torch.randn(2, 3, fast.config.z1_dim + fast.config.z2_dim)
    cotangent = torch.randn(2, 3, 3, fast.config.image_size, fast.config.image_size)
    outputs = []
    for decoder in (fast_decoder, plain_decoder):
        out = decoder(z)
        out.backward(cotangent)
        outputs.append(out.detach())
    torch.testing.assert_close(outputs[0], outputs[1], rtol=1e-5, atol=1e-6)
    for (name, p), q in zip(fast_decoder.named_parameters(), plain_decoder.parameters()):
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-5, msg=name)


def test_fused_adam_matches_per_tensor_adam():
    common = dict(bf16_autocast=False, channels_last=False, ac_windows_per_sequence=1, share_model_frames=False)
    fast, plain = _pair({"fused_adam": True}, {"fused_adam": False}, **common)
    assert fast.optimizers["model"].defaults["fused"] and not plain.optimizers["model"].defaults["fused"]
    batch = random_batch(fast.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    for _ in range(2):
        for slac in (fast, plain):
            torch.manual_seed(1)  # the same reparameterisation noise for both
            slac.update_model(batch)
            slac.update_actor_critic(batch)
    for (name, p), q in zip(fast.named_parameters(), plain.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)


def test_explicit_attention_is_scaled_dot_product_attention():
    gen = torch.Generator().manual_seed(0)
    q, k, v = (torch.randn(6, 8, 40, 48, generator=gen) * 2 for _ in range(3))
    reference = torch.nn.functional.scaled_dot_product_attention(q, k, v)
    torch.testing.assert_close(explicit_attention(q, k, v), reference, rtol=1e-4, atol=1e-5)
    # bf16 inputs, as under autocast: within what SDPA's own bf16 kernels give
    bf16 = [t.bfloat16() for t in (q, k, v)]
    error = lambda out: float((out.float() - reference).norm() / reference.norm())  # noqa: E731
    sdpa_error = error(torch.nn.functional.scaled_dot_product_attention(*bf16))
    assert error(explicit_attention(*bf16)) < max(0.01, 2 * sdpa_error)
    # one query token against all keys (the negatives' last VTT block)
    torch.testing.assert_close(explicit_attention(q[:, :, -2:-1], k, v), reference[:, :, -2:-1], rtol=1e-4, atol=1e-5)


def _model_loss_and_encoder_grads(slac, batch) -> dict[str, torch.Tensor]:
    torch.manual_seed(1)
    losses = slac.model_losses(batch)[0]
    losses["model_loss"].backward()
    grads = {name: p.grad.clone() for name, p in slac.encoder.named_parameters() if p.grad is not None}
    return {**grads, "losses": torch.stack([v.detach() for v in losses.values()])}


def _assert_same_model_losses_and_encoder_grads(fast, plain):
    batch = random_batch(fast.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    got, expected = (_model_loss_and_encoder_grads(slac, batch) for slac in (fast, plain))
    assert got.keys() == expected.keys() and len(got) > 10
    for name, grad in got.items():
        torch.testing.assert_close(grad, expected[name], rtol=1e-4, atol=1e-6, msg=name)


def test_vtt_explicit_attention_matches_scaled_dot_product_attention():
    common = dict(encoder="vtt", bf16_autocast=False, ac_windows_per_sequence=1, share_model_frames=False)
    fast, plain = _pair({"vtt_explicit_attention_on_cpu": True}, {"vtt_explicit_attention_on_cpu": False},
                        **common)
    assert fast.encoder.blocks[0].attn.explicit_on_cpu and not plain.encoder.blocks[0].attn.explicit_on_cpu
    _assert_same_model_losses_and_encoder_grads(fast, plain)


def test_vtt_matmul_rewrites_match_plain():
    common = dict(encoder="vtt", bf16_autocast=False, ac_windows_per_sequence=1, share_model_frames=False)
    fast, plain = _pair({"vtt_matmul_rewrites": True}, {"vtt_matmul_rewrites": False}, **common)
    assert fast.encoder.blocks[0].attn.matmul_rewrites and not plain.encoder.blocks[0].attn.matmul_rewrites
    _assert_same_model_losses_and_encoder_grads(fast, plain)
    # the actor-critic features too (the encoder's plain forward, no negatives)
    batch = random_batch(fast.config, 3, A, K, generator=torch.Generator().manual_seed(2))
    torch.testing.assert_close(_features(fast, batch), _features(plain, batch), rtol=1e-4, atol=1e-5)


_FRESH_PROCESS_ALLOCATIONS = """
import torch
from vt_slac import SLAC
from vt_slac.cpu_memory import mmapped_bytes
from vt_slac.synthetic import tiny_config

def grows_mmapped(nbytes=64 << 20):
    before = mmapped_bytes()
    block = torch.empty(nbytes, dtype=torch.uint8)
    grown = mmapped_bytes() - before
    del block
    return grown >= nbytes

print(grows_mmapped(), end=" ")
SLAC(tiny_config(reuse_freed_memory=True), 2, 5)
print(grows_mmapped())
"""


def test_reuse_freed_memory_serves_large_tensors_from_the_heap():
    from vt_slac.cpu_memory import mmapped_bytes

    if mmapped_bytes() is None:
        pytest.skip("not glibc: reuse_freed_memory is a no-op")
    # a fresh process: in this one, earlier tests' SLACs have already switched it on
    out = subprocess.run([sys.executable, "-c", _FRESH_PROCESS_ALLOCATIONS], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    assert out == ["True", "False"]  # glibc's default: a fresh mmap per 64 MiB tensor; after a SLAC: the heap


def test_fused_image_nll_equals_elementwise_gaussian_nll():
    from vt_slac.latent_model import fixed_std_gaussian_nll_sum, gaussian_nll

    x = torch.rand(3, 4, 3, 8, 8, dtype=torch.float64)
    mean = torch.rand_like(x, requires_grad=True)
    fused = fixed_std_gaussian_nll_sum(x, mean, 0.3)
    (fused_grad,) = torch.autograd.grad(fused, mean)
    reference = gaussian_nll(x, mean, 0.3).sum()
    (reference_grad,) = torch.autograd.grad(reference, mean)
    torch.testing.assert_close(fused, reference, rtol=1e-5, atol=0)
    torch.testing.assert_close(fused_grad, reference_grad, rtol=1e-5, atol=1e-8)


def test_plain_config_turns_every_switch_off():
    plain = tiny_config().plain()
    assert not plain.bf16_autocast and not plain.bf16_decoder and not plain.channels_last and not plain.compile
    assert not plain.fused_adam and not plain.vtt_explicit_attention_on_cpu and not plain.reuse_freed_memory
    assert not plain.vtt_matmul_rewrites and not plain.decoder_bias_after_conv
    assert plain.ac_windows_per_sequence == 1 and not plain.shares_model_frames


@pytest.mark.slow
def test_compiled_encoder_and_decoder_match_eager():
    fast, plain = _pair({"compile": True}, {"compile": False}, encoder="fusion", bf16_autocast=False)
    batch = random_batch(fast.config, 2, A, K, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(_features(fast, batch), _features(plain, batch), rtol=1e-4, atol=1e-5)
    z = torch.randn(2, 5, fast.config.z1_dim + fast.config.z2_dim)
    with torch.no_grad():
        torch.testing.assert_close(fast._kernels["decode"](z), plain.latent.decoder(z), rtol=1e-4, atol=1e-5)


TINY_BENCHMARK_SIZES = ["image_size=28", "vtt_patch_size=14", "vtt_depth=1", "vtt_width=32", "vtt_heads=2",
                        "conv_channels=(4,8)", "model_batch_size=2", "ac_batch_size=16", "seq_len=2", "feature_dim=16",
                        "z2_dim=16", "latent_hidden_dim=16", "ac_hidden_dim=16"]


def _run_script(name: str, *args: str) -> str:
    """A benchmark script's stdout."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / name
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=300,
                          check=True).stdout


def _last_json(stdout: str) -> dict:
    """The JSON object a benchmark script prints last."""
    return json.loads(stdout.strip().splitlines()[-1])


def _run_benchmark(name: str, *args: str) -> dict:
    return _last_json(_run_script(name, *args))


def test_slac_update_benchmark_runs_and_ends_with_its_json_line():
    results = _run_benchmark("slac_update.py", "--encoders", "fusion,vtt", "--threads", "1", "--warmup", "1",
                             "--max-warmup", "3", "--repeats", "1", "--set", *TINY_BENCHMARK_SIZES)
    for name in ("fusion", "vtt"):
        row = results[name]
        assert row["update_s"] > 0 and row["plain_update_s"] > 0 and row["params"] > 0
        assert row["update_gflop"] > 0 and 0 < row["floor_s"] < row["update_s"]
        assert set(row["warmup_updates"]) == {"fast", "plain"} == set(row["timed_fault_mib"])
        assert all(1 <= n <= 3 for n in row["warmup_updates"].values())


def test_slac_update_benchmark_ab_of_one_switch_and_profile():
    out = _run_script("slac_update.py", "--encoders", "fusion", "--threads", "1", "--warmup", "1", "--max-warmup", "1",
                      "--repeats", "1", "--set", *TINY_BENCHMARK_SIZES, "--against", "bf16_autocast=False",
                      "--profile", "3")
    row = _last_json(out)["fusion"]
    assert row["against_update_s"] > 0 and "plain_update_s" not in row
    assert row["speedup"] == pytest.approx(row["against_update_s"] / row["update_s"], rel=1e-2)
    profile = [line for line in out.splitlines() if line.strip().startswith("aten::")]
    assert "profile of one fusion update" in out and len(profile) == 3


def test_allocator_ab_benchmark_compares_both_settings():
    results = _run_benchmark("allocator_ab.py", "--encoders", "fusion", "--runs", "1", "--repeats", "1",
                             "--warmup", "1", "--threads", "1", "--set", *TINY_BENCHMARK_SIZES)
    row = results["fusion"]
    assert row["reuse_s"] > 0 and row["glibc_default_s"] > 0
    assert row["ratio"] == pytest.approx(row["reuse_s"] / row["glibc_default_s"], rel=1e-2)


# The reference's interface as benchmarks/reference_side_by_side.py drives it, each update a fixed sleep: a
# stand-in for the VTT authors' code, which tests cannot fetch
_STAND_IN_REFERENCE = '''
import time
import numpy as np
import torch

class _Buffer:
    def __init__(self):
        self.stored = 0
    def _append(self, state_, tactile_, action_, reward_, done_):
        assert state_.shape == (9, 3, 84, 84) and state_.dtype == np.uint8 and tactile_.shape == (9, 6)
        self.stored += 1
    def sample_sac(self, batch_size):
        return torch.zeros(batch_size, 9, 3, 84, 84), torch.zeros(batch_size, 9, 6), None, None, None

class _Latent:
    def encoder(self, state_, tactile_):
        time.sleep(0.01)

class pushing_SlacAlgorithm:
    def __init__(self, device, buffer_size, encoder):
        assert device == "cpu" and encoder in ("Concatenation", "POE", "VTT")
        self.buffer, self.latent, self.num_sequences, self.batch_size_sac = _Buffer(), _Latent(), 8, 256
    def update_latent(self, writer):
        writer.add_scalar("loss/kld", 0.0, 0)
        time.sleep(0.03)
    def update_sac(self, writer):
        time.sleep(0.02)
    def update_latent_align(self, writer):
        time.sleep(0.01)
'''


def test_reference_side_by_side_benchmark_with_a_stand_in_reference(tmp_path):
    (tmp_path / "slac").mkdir()
    (tmp_path / "slac" / "__init__.py").write_text("")
    (tmp_path / "slac" / "push_insert_algo.py").write_text(_STAND_IN_REFERENCE)
    results = _run_benchmark("reference_side_by_side.py", "--reference", str(tmp_path), "--encoders", "concat,vtt",
                             "--threads", "1", "--warmup", "1", "--repeats", "2", "--set", *TINY_BENCHMARK_SIZES)
    for name in ("concat", "vtt"):
        row = results[name]
        assert 0.03 <= row["ref_model_s"] < 0.3 and 0.02 <= row["ref_sac_s"] < 0.3 and 0.01 <= row["ref_align_s"]
        assert 0.01 <= row["ref_ac_encode_s"] < 0.3
        assert 0.06 <= row["ref_step_s"] < row["ref_model_s"] + row["ref_sac_s"] + row["ref_align_s"] + 0.1
        assert row["ours_s"] > 0 and row["ratio"] == pytest.approx(row["ref_step_s"] / row["ours_s"], rel=2e-2)


def test_reference_side_by_side_benchmark_explains_a_missing_reference(tmp_path):
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "reference_side_by_side.py"
    done = subprocess.run([sys.executable, str(script), "--reference", str(tmp_path)], capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 2
    assert "slac/push_insert_algo.py" in done.stderr and "git clone" in done.stderr
    (tmp_path / "slac").mkdir()
    (tmp_path / "slac" / "push_insert_algo.py").write_text(_STAND_IN_REFERENCE)
    done = subprocess.run([sys.executable, str(script), "--reference", str(tmp_path), "--encoders", "fusion"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2 and "the reference has only concat, poe, vtt" in done.stderr
