"""Every speed item of the learning core matches the plain fp32 path within a stated tolerance.

- precision="bf16" (encoder matmuls and convs under bfloat16 autocast, 8-bit mantissa): features within 5 %
  relative L2 error of fp32, model losses within 2 %.
- NHWC conv activations on CPU (``conv_layout``): the same features, decoder output and gradients as NCHW, fp32:
  rtol 1e-4; the weights and their optimizer state stay contiguous.
- ac_windows_per_sequence (encode each frame once, cut the windows afterwards): identical to feeding the windows
  one by one: rtol 1e-4.
- ac_windows_from_model_batch (the actor-critic step reuses the model windows' features and encodes the other
  frames of their sequences once, without gradient): identical to re-encoding the same frames with the encoder as
  it was *before* the model step (the one difference from sampling a fresh batch after the model step, besides
  the windows being drawn from the model batch's sequences): rtol 1e-4.
- fused Adam (torch's fused kernel, always on): the same weights as the per-tensor Adam after two updates:
  rtol 1e-4.
- VTT's attention written out on CPU (softmax(q k^T / sqrt(d)) v instead of scaled_dot_product_attention): the
  same attention as SDPA (fp32 rtol 1e-4; bf16 within 1 % relative L2, as SDPA's own bf16 kernels), and the same
  model losses and encoder gradients, fp32: rtol 1e-4.
- reuse_freed_memory (glibc keeps freed blocks in the heap): building a SLAC leaves malloc alone; the call,
  made at program start-up, serves a 64 MiB tensor from the heap instead of a new mmap.
- the image NLL as one squared-error kernel: the elementwise Gaussian NLL's sum and gradient: rtol 1e-5.
"""

import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from vt_slac import ENCODERS, SLAC, constants as C
from vt_slac.algorithm import model_windows, windows
from vt_slac.encoders import vtt
from vt_slac.encoders.base import run_convs_in_nchw
from vt_slac.encoders.vtt import explicit_attention
from vt_slac.precision import computes_bf16_natively
from vt_slac.synthetic import random_batch, random_replay, tiny_config

A, K = 2, 5


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _pair(fast_precision: str = "fp32", plain_precision: str = "fp32", **common):
    """Two SLACs with identical weights and config, at the precisions given."""
    torch.manual_seed(0)
    a = SLAC(tiny_config(**common), A, K, precision=fast_precision)
    b = SLAC(tiny_config(**common), A, K, precision=plain_precision)
    b.load_state_dict(a.state_dict())
    return a, b


def _features(slac, batch):
    slac.encoder.sample_features = False  # PoE: the mean, not a sample (other encoders have no such switch)
    with torch.no_grad():
        return slac.encode(batch[C.IMAGES], batch[C.WRENCH], batch[C.WRENCH_HISTORY])


def _rel_l2(x, ref):
    return float((x - ref).norm() / ref.norm())


NATIVE_BF16 = computes_bf16_natively(torch.device("cpu"))
needs_native_bf16 = pytest.mark.skipif(not NATIVE_BF16, reason="this CPU has no native bfloat16 kernels (AVX-512 BF16 or AMX)")


@needs_native_bf16
@pytest.mark.parametrize("encoder", ENCODERS)
def test_bf16_precision_is_close_to_fp32(encoder):
    fast, plain = _pair("bf16", "fp32", encoder=encoder)
    batch = random_batch(fast.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    assert _rel_l2(_features(fast, batch), _features(plain, batch)) < 0.05
    fast.train(), plain.train()
    torch.manual_seed(1)
    fast_metrics = fast.update_model(batch)
    torch.manual_seed(1)
    plain_metrics = plain.update_model(batch)
    for key in ("model/kl", "model/image_nll", "model/reward_nll", "model/alignment", "model/contact"):
        assert fast_metrics[key] == pytest.approx(plain_metrics[key], rel=0.02, abs=1e-3), key


@pytest.mark.parametrize("encoder", ["fusion", "concat", "poe", "fusion_seed"])
def test_nhwc_conv_activations_match_nchw(encoder):
    fast, plain = _pair(encoder=encoder, ac_windows_per_sequence=1, ac_windows_from_model_batch=False)
    run_convs_in_nchw(plain)
    batch = random_batch(fast.config, 3, A, K, generator=torch.Generator().manual_seed(0))
    seen = []
    fast.encoder.conv.net[0].register_forward_hook(lambda m, inputs, out: seen.append(inputs[0]))
    plain.encoder.conv.net[0].register_forward_hook(lambda m, inputs, out: seen.append(inputs[0]))
    got, expected = (_model_loss_and_encoder_grads(slac, batch) for slac in (fast, plain))
    assert seen[0].is_contiguous(memory_format=torch.channels_last) and seen[-1].is_contiguous()
    for name, grad in got.items():
        torch.testing.assert_close(grad, expected[name], rtol=1e-4, atol=1e-6, msg=name)
    z = torch.randn(2, 3, fast.config.z1_dim + fast.config.z2_dim)
    with torch.no_grad():
        torch.testing.assert_close(fast.latent.decoder(z), plain.latent.decoder(z), rtol=1e-4, atol=1e-5)
    fast.update_model(batch)
    assert all(p.is_contiguous() for p in fast.parameters())
    assert all(t.is_contiguous() for state in fast.optimizers["model"].state.values() for t in state.values())


@pytest.mark.skipif(not Path("/proc/cpuinfo").is_file(), reason="reads the CPU's flags from /proc/cpuinfo")
def test_native_bf16_means_the_bf16_instructions_not_oneDNN_emulation():
    # oneDNN's own test also says yes on plain AVX-512, where bf16 is emulated and an update half as fast as fp32
    flags = next(line.split(":", 1)[1].split() for line in Path("/proc/cpuinfo").read_text().splitlines()
                 if line.startswith("flags"))
    has_instructions = "avx512_bf16" in flags or "amx_tile" in flags
    assert NATIVE_BF16 == (has_instructions and torch.ops.mkldnn._is_mkldnn_bf16_supported())


def test_precision_is_a_run_time_choice_not_a_config_field():
    slac = SLAC(tiny_config(), A, K)
    assert slac.precision == "auto" and "precision" not in slac.config.to_dict()
    assert slac.uses_bf16 == NATIVE_BF16  # auto: bf16 exactly where the CPU computes it natively
    slac.precision = "fp32"
    assert not slac.uses_bf16
    batch = random_batch(slac.config, 2, A, K, generator=torch.Generator().manual_seed(0))
    assert _features(slac, batch).dtype == torch.float32
    with pytest.raises(ValueError, match=r"precision='fp16': expected one of auto, bf16, fp32"):
        slac.precision = "fp16"
    with pytest.raises(ValueError, match="precision='half'"):
        SLAC(tiny_config(), A, K, precision="half")


@pytest.mark.skipif(NATIVE_BF16, reason="this CPU computes bfloat16 natively")
def test_bf16_asked_for_on_a_cpu_without_it_is_a_clear_error():
    slac = SLAC(tiny_config(), A, K, precision="bf16")
    batch = random_batch(slac.config, 2, A, K, generator=torch.Generator().manual_seed(0))
    with pytest.raises(RuntimeError, match="no native bfloat16 kernels"):
        _features(slac, batch)


@pytest.mark.parametrize("encoder", ["fusion", "concat", "vtt"])
def test_windows_cut_after_encoding_match_windows_fed_one_by_one(encoder):
    s, w = 4, 3
    shared, separate = _pair(encoder=encoder, seq_len=s)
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


def test_actor_critic_windows_from_the_model_batch_equal_pre_step_encoder_features():
    fast, ref = _pair(encoder="fusion", ac_windows_from_model_batch=True)
    cfg = fast.config
    assert cfg.samples_one_batch
    replay = random_replay(cfg, A, K, episodes=3, steps=25)
    torch.manual_seed(5)
    fast_metrics = fast.update(replay, generator=torch.Generator().manual_seed(9))

    chunk = ref.prepare_batch(ref.sample(replay, cfg.model_batch_size, torch.Generator().manual_seed(9),
                                         windows=cfg.ac_windows_per_sequence))
    model_batch, _ = model_windows(chunk, cfg.seq_len)
    torch.manual_seed(5)
    before = copy.deepcopy(ref.encoder)  # the encoder as it was before the model step
    ref_metrics = ref.update_model(model_batch)
    with torch.no_grad():
        features = before(chunk[C.IMAGES].float() / 255, chunk[C.WRENCH], chunk[C.WRENCH_HISTORY])[0]
    ref_metrics.update(ref.update_actor_critic(chunk, features=features))
    assert fast_metrics == pytest.approx(ref_metrics, rel=1e-4, abs=1e-6)
    for (name, p), q in zip(fast.named_parameters(), ref.parameters()):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-6, msg=name)


def test_fused_adam_matches_per_tensor_adam():
    fast, plain = _pair(ac_windows_per_sequence=1, ac_windows_from_model_batch=False)
    assert all(opt.defaults["fused"] for opt in fast.optimizers.values())
    plain.optimizers = {name: torch.optim.Adam(opt.param_groups[0]["params"], lr=opt.defaults["lr"], foreach=False)
                        for name, opt in plain.optimizers.items()}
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


def _model_loss_and_encoder_grads(slac, batch) -> dict[str, torch.Tensor]:
    torch.manual_seed(1)
    losses = slac.model_losses(slac.prepare_batch(batch))[0]
    losses["model_loss"].backward()
    grads = {name: p.grad.clone() for name, p in slac.encoder.named_parameters() if p.grad is not None}
    return {**grads, "losses": torch.stack([v.detach() for v in losses.values()])}


def test_vtt_on_cpu_writes_attention_out_with_the_losses_and_gradients_of_sdpa(monkeypatch):
    fast, plain = _pair(encoder="vtt", ac_windows_per_sequence=1, ac_windows_from_model_batch=False)
    batch = random_batch(fast.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    calls = []
    monkeypatch.setattr(vtt, "explicit_attention", lambda *qkv: calls.append(1) or explicit_attention(*qkv))
    got = _model_loss_and_encoder_grads(fast, batch)
    assert calls, "on CPU VTT's attention is explicit_attention"
    monkeypatch.setattr(vtt, "attention", torch.nn.functional.scaled_dot_product_attention)
    expected = _model_loss_and_encoder_grads(plain, batch)
    assert got.keys() == expected.keys() and len(got) > 10
    for name, grad in got.items():
        torch.testing.assert_close(grad, expected[name], rtol=1e-4, atol=1e-6, msg=name)


_FRESH_PROCESS_ALLOCATIONS = """
import torch
from vt_slac import SLAC
from vt_slac.cpu_memory import mmapped_bytes, reuse_freed_memory
from vt_slac.synthetic import tiny_config

def grows_mmapped(nbytes=64 << 20):
    before = mmapped_bytes()
    block = torch.empty(nbytes, dtype=torch.uint8)
    grown = mmapped_bytes() - before
    del block
    return grown >= nbytes

print(grows_mmapped(), end=" ")
SLAC(tiny_config(), 2, 5)
print(grows_mmapped(), end=" ")
reuse_freed_memory()
print(grows_mmapped())
"""


def test_reuse_freed_memory_is_the_programs_choice_and_serves_large_tensors_from_the_heap():
    from vt_slac.cpu_memory import mmapped_bytes

    if mmapped_bytes() is None:
        pytest.skip("not glibc: reuse_freed_memory is a no-op")
    # a fresh process: this one may have called it already
    out = subprocess.run([sys.executable, "-c", _FRESH_PROCESS_ALLOCATIONS], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    # glibc's default: a fresh mmap per 64 MiB tensor, still after a SLAC is built; after the call: the heap
    assert out == ["True", "True", "False"]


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


def test_original_sampling_turns_the_shared_sampling_off_and_keeps_the_rest():
    config = tiny_config(encoder="vtt", lr_model=3e-4)
    original = config.original_sampling()
    assert original.ac_windows_per_sequence == 1 and not original.samples_one_batch
    assert {k: v for k, v in original.to_dict().items() if not k.startswith("ac_windows")} == \
        {k: v for k, v in config.to_dict().items() if not k.startswith("ac_windows")}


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


def _recorded(path: Path) -> dict:
    """The one line a benchmark appended to ``path``, checked for what makes it an artefact."""
    lines = path.read_text().splitlines()
    assert len(lines) == 1
    record = json.loads(lines[0])
    assert record["commit"] and record["machine"] and record["torch"] == torch.__version__
    assert record["command"].startswith("uv run python benchmarks/")
    return record


def test_slac_update_benchmark_runs_and_records_its_result(tmp_path):
    results = _run_benchmark("slac_update.py", "--encoders", "fusion,vtt", "--threads", "1", "--warmup", "1",
                             "--max-warmup", "3", "--repeats", "1", "--results", str(tmp_path / "r.jsonl"),
                             "--set", *TINY_BENCHMARK_SIZES)
    for name in ("fusion", "vtt"):
        row = results[name]
        assert row["update_s"] > 0 and row["plain_update_s"] > 0 and row["params"] > 0
        assert row["update_gflop"] > 0 and 0 < row["floor_s"] < row["update_s"]
        assert set(row["warmup_updates"]) == {"fast", "plain"} == set(row["timed_fault_mib"])
        assert all(1 <= n <= 3 for n in row["warmup_updates"].values())
    record = _recorded(tmp_path / "r.jsonl")
    assert record["results"] == results and "--encoders fusion,vtt" in record["command"]


def test_slac_update_benchmark_ab_of_one_item_and_profile(tmp_path):
    out = _run_script("slac_update.py", "--encoders", "fusion", "--threads", "1", "--warmup", "1", "--max-warmup", "1",
                      "--repeats", "1", "--results", str(tmp_path / "r.jsonl"), "--set", *TINY_BENCHMARK_SIZES,
                      "--against", "precision=fp32", "--profile", "3")
    row = _last_json(out)["fusion"]
    assert row["against_update_s"] > 0 and "plain_update_s" not in row
    assert row["speedup"] == pytest.approx(row["against_update_s"] / row["update_s"], rel=1e-2)
    profile = [line for line in out.splitlines() if line.strip().startswith("aten::")]
    assert "profile of one fusion update" in out and len(profile) == 3


def test_allocator_ab_benchmark_compares_both_settings(tmp_path):
    results = _run_benchmark("allocator_ab.py", "--encoders", "fusion", "--runs", "1", "--repeats", "1",
                             "--warmup", "1", "--threads", "1", "--results", str(tmp_path / "r.jsonl"),
                             "--set", *TINY_BENCHMARK_SIZES)
    row = results["fusion"]
    assert row["reuse_s"] > 0 and row["glibc_default_s"] > 0
    assert row["ratio"] == pytest.approx(row["reuse_s"] / row["glibc_default_s"], rel=1e-2)
    assert _recorded(tmp_path / "r.jsonl")["results"] == results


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
                             "--threads", "1", "--warmup", "1", "--repeats", "2", "--results",
                             str(tmp_path / "r.jsonl"), "--set", *TINY_BENCHMARK_SIZES)
    for name in ("concat", "vtt"):
        row = results[name]
        assert 0.03 <= row["ref_model_s"] < 0.3 and 0.02 <= row["ref_sac_s"] < 0.3 and 0.01 <= row["ref_align_s"]
        assert 0.01 <= row["ref_ac_encode_s"] < 0.3
        assert 0.06 <= row["ref_step_s"] < row["ref_model_s"] + row["ref_sac_s"] + row["ref_align_s"] + 0.1
        assert row["ours_s"] > 0 and row["ratio"] == pytest.approx(row["ref_step_s"] / row["ours_s"], rel=2e-2)
    assert _recorded(tmp_path / "r.jsonl")["results"] == results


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
