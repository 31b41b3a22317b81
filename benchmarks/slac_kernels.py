"""Milliseconds of the pieces of a SLAC update that the "what makes it fast" table quotes, two ways each, CPU.

- image NLL, forward + backward, on a model batch of decoded frames (32 x 9 x 3 x 84 x 84): the elementwise Gaussian
  NLL summed vs ``fixed_std_gaussian_nll_sum`` (one fused squared-error reduction);
- one Adam step over the encoder + latent model parameters (the model optimizer): per-tensor loop vs fused;
- the image decoder, forward + backward, on the 288 latents of a model batch (default ``decoder_channels``): fp32
  (what SLAC runs) vs bf16 autocast;
- a bf16 elementwise op on a VTT-MLP-sized activation (576 frames x 40 tokens x 1536) into a freshly allocated
  tensor, with glibc's default thresholds vs ``reuse_freed_memory`` (vt_slac/cpu_memory.py);
- VTT's self-attention (576 frames, 8 heads, 40 tokens, head dim 48, bf16): ``scaled_dot_product_attention``'s
  flash and math backends vs ``explicit_attention`` (the same formula written out, what VTT runs on CPU),
  forward + backward and forward only.

Everything but the allocator pair runs with ``reuse_freed_memory`` on, as training does. The two ways of each pair
alternate and each figure is the median, so a pair sees the same machine load. The result (the last line printed)
is appended with commit, machine, torch version and command to ``results/slac_kernels.jsonl`` (``--results``).

    uv run python benchmarks/slac_kernels.py                  # 2 threads, as slac_update.py
    uv run python benchmarks/slac_kernels.py --threads 1
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from torch.nn.attention import SDPBackend, sdpa_kernel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "policies"))  # runnable without the workspace install
sys.path.insert(0, str(Path(__file__).resolve().parent))
from slac_update import RESULTS, append_result, run_context
from vt_slac import SLAC, SlacConfig
from vt_slac.cpu_memory import reuse_freed_memory
from vt_slac.encoders.vtt import explicit_attention
from vt_slac.latent_model import fixed_std_gaussian_nll_sum, gaussian_nll


def alternate(fns: dict, repeats: int, setup: dict | None = None) -> dict[str, float]:
    """Median milliseconds of each callable, run in turn ``repeats`` times after one untimed call each;
    ``setup[name]`` (untimed) runs before each call of ``fns[name]``."""
    setup = setup or {}
    nothing = lambda: None  # noqa: E731
    for name, fn in fns.items():
        setup.get(name, nothing)()
        fn()
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            setup.get(name, nothing)()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: round(statistics.median(t) * 1000, 2) for name, t in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--results", type=Path, default=RESULTS / "slac_kernels.jsonl",
                        help="the JSON-lines file this run's result is appended to (with commit, machine, torch)")
    args = parser.parse_args(argv)
    context = run_context()
    torch.set_num_threads(args.threads)
    reuse_freed_memory()
    config = SlacConfig()
    b, t, size, std = config.model_batch_size, config.seq_len + 1, config.image_size, config.decoder_std
    results = {}

    images = torch.rand(b, t, 3, size, size)
    decoded = torch.rand_like(images)

    def nll(loss_fn):
        def run():
            mean = decoded.detach().requires_grad_()
            loss_fn(images, mean).backward()
        return run

    results["image_nll_fwd_bwd_ms"] = alternate({
        "elementwise": nll(lambda x, m: gaussian_nll(x, m, std).sum()),
        "fused": nll(lambda x, m: fixed_std_gaussian_nll_sum(x, m, std)),
    }, args.repeats)

    slac = SLAC(config, action_dim=3, wrench_history_len=25)
    params = [*slac.encoder.parameters(), *slac.latent.parameters()]
    for p in params:
        p.grad = torch.randn_like(p)
    adams = {"per_tensor": torch.optim.Adam(params, lr=1e-12), "fused": torch.optim.Adam(params, lr=1e-12, fused=True)}
    results["model_adam_step_ms"] = alternate({name: opt.step for name, opt in adams.items()}, args.repeats)

    z = torch.randn(b, t, config.z1_dim + config.z2_dim)

    def decode(bf16: bool):
        def run():
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                image = slac.latent.decoder(z)
            image.float().sum().backward()
        return run

    results["decoder_fwd_bwd_ms"] = alternate({"fp32": decode(False), "bf16": decode(True)}, args.repeats)

    frames, tokens, width, heads = 2 * b * t, 40, config.vtt_width, config.vtt_heads
    activation = torch.randn(frames * tokens, 4 * width, dtype=torch.bfloat16)
    results["fresh_tensor_add_ms"] = alternate(
        {"glibc_default": lambda: activation + 1, "reuse_freed_memory": lambda: activation + 1}, args.repeats,
        # glibc mmaps any block above 32 MiB under its defaults, so the static 128 KiB thresholds that
        # reuse_freed_memory(False) sets treat this 70 MiB tensor as the defaults do. The reuse case warms the
        # heap once after each switch (switching back trims it): its steady state, as from the second update on
        setup={"glibc_default": lambda: reuse_freed_memory(False),
               "reuse_freed_memory": lambda: (reuse_freed_memory(), activation + 1)})
    reuse_freed_memory()

    # leaf tensors made once: each call times attention (and its backward) only
    q, k, v = (torch.randn(frames, heads, tokens, width // heads, dtype=torch.bfloat16, requires_grad=True)
               for _ in range(3))
    grad_out = torch.randn(frames, heads, tokens, width // heads, dtype=torch.bfloat16)

    def attention(backend: SDPBackend | None, backward: bool):
        def run():
            with torch.set_grad_enabled(backward):
                if backend is None:
                    out = explicit_attention(q, k, v)
                else:
                    with sdpa_kernel(backend):
                        out = F.scaled_dot_product_attention(q, k, v)
            if backward:
                q.grad = k.grad = v.grad = None
                out.backward(grad_out)
        return run

    for key, backward in (("attention_fwd_bwd_ms", True), ("attention_fwd_ms", False)):
        results[key] = alternate({"sdpa_flash": attention(SDPBackend.FLASH_ATTENTION, backward),
                                  "sdpa_math": attention(SDPBackend.MATH, backward),
                                  "explicit": attention(None, backward)}, args.repeats)

    for name, row in results.items():
        print(f"{name:24} " + "  ".join(f"{k} {v:.2f}" for k, v in row.items()))
    results = {"pixels": math.prod(images.shape), **results}
    append_result(args.results, context, results, args.threads)
    print(json.dumps({"threads": args.threads, **results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
