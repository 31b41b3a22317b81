"""Seconds per full SLAC update (model + alignment + contact + critic + actor + alpha + Polyak) per encoder, CPU.

Runs the default (bf16 encoder, NHWC convolutions on CPU, the actor-critic windows cut from the model batch's
sequences) and the plain path (fp32, NCHW, the original SLAC's independent windows:
``SlacConfig.original_sampling``) side by side in one process,
with parameter counts, forward MFLOPs per frame and the GFLOPs of one whole update (torch.utils.flop_counter), and
a floor: that update's FLOPs at the rate this CPU sustains on a VTT-block-shaped matmul (11520x384 @ 384x1536,
into a preallocated output; measured first; bf16 where the CPU computes it natively, fp32 elsewhere, as
``precision="auto"`` does): what the same math would cost if every op ran as fast as that matmul. A 4096^3 matmul
is timed too (``matmul_gflops_4096``; ``matmul_dtype`` says which). The result, one JSON object
``{"fusion": {"update_s": ..., "plain_update_s": ..., "speedup": ..., "params": ..., "mflops_per_frame": ...,
"update_gflop": ..., "floor_s": ...}, ...}``, is the last line printed and is appended, with the commit, the
machine, the torch version and the command, to ``results/slac_update.jsonl`` (``--results``).

    uv run python benchmarks/slac_update.py                      # all encoders, 2 threads, default sizes
    uv run python benchmarks/slac_update.py --encoders fusion --repeats 3
    uv run python benchmarks/slac_update.py --encoders concat --against precision=fp32     # an A/B of one item
    uv run python benchmarks/slac_update.py --encoders fusion,concat --against layout=nchw
    uv run python benchmarks/slac_update.py --encoders concat --no-plain --profile 15   # where the time goes

``--set`` and ``--against`` take SlacConfig fields, ``precision`` (the SLAC's, "auto", "bf16" or "fp32") and ``layout``
("nhwc" or "nchw": the conv stacks' activations on CPU, ``vt_slac.encoders.base.conv_layout``).
Timings on a shared machine are noisy: the two paths alternate update by update and each figure is the median,
so their ratio is measured under the same load. ``cpu_s`` is the process CPU time per update (all threads).
Each path warms up until its heap stops growing (``warmup_updates``); ``timed_fault_mib`` is the heap still paged
in during the timed updates. The process starts as the app does, with ``reuse_freed_memory()``
(vt_slac/cpu_memory.py); ``--glibc-malloc`` leaves glibc's defaults (``benchmarks/allocator_ab.py``).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "policies"))  # runnable without the workspace install
from vt_slac import ENCODERS, SLAC, SequenceReplay, SlacConfig, constants as C
from vt_slac.cpu_memory import reuse_freed_memory
from vt_slac.encoders.base import run_convs_in_nchw
from vt_slac.precision import computes_bf16_natively
from vt_slac.synthetic import random_replay

sys.path.insert(0, str(Path(__file__).resolve().parent))
# the other update benchmarks import these three from here
from results_file import RESULTS_DIR as RESULTS, append_result, run_context


def forward_mflops_per_frame(slac: SLAC, frames: int = 8) -> float:
    """Encoder forward FLOPs per frame (what acting and the actor-critic batch pay per frame)."""
    c = slac.config
    images = torch.randint(0, 256, (1, frames, 3, c.image_size, c.image_size), dtype=torch.uint8)
    wrench = torch.randn(1, frames, 6)
    history = torch.randn(1, frames, slac.wrench_history_len, 6)
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        slac.encoder(images.float() / 255, wrench, history)
    return counter.get_total_flops() / frames / 1e6


def update_gflop(slac: SLAC, replay: SequenceReplay) -> float:
    """FLOPs of one whole update, forward and backward (torch.utils.flop_counter counts the backward ops too)."""
    with FlopCounterMode(display=False) as counter:
        slac.update(replay)
    return counter.get_total_flops() / 1e9


def matmul_gflops(dtype: torch.dtype, m: int = 11520, k: int = 384, n: int = 1536, calls: int = 15) -> float:
    """What this CPU sustains on a (m x k) @ (k x n) matmul in ``dtype``. The default is VTT-block sized (K = 384,
    like most of the model's matmuls): the rate the floor uses. The fastest of ``calls`` calls: a floor is a best
    case, and on a shared machine the fastest call is the least disturbed one."""
    a, b = torch.randn(m, k, dtype=dtype), torch.randn(k, n, dtype=dtype)
    # into one preallocated output: a fresh one per call would time the kernel's page faults too (glibc mmaps
    # blocks this large unless reuse_freed_memory is on)
    out = torch.empty(m, n, dtype=dtype)
    torch.matmul(a, b, out=out)
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        torch.matmul(a, b, out=out)
        times.append(time.perf_counter() - t0)
    return 2 * m * k * n / min(times) / 1e9


def print_profile(slac: SLAC, replay: SequenceReplay, rows: int) -> None:
    """torch.profiler over one update: the ``rows`` costliest ops (self CPU ms, calls) and the aten op count."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        slac.update(replay)
    ops = sorted((e for e in prof.key_averages() if e.key.startswith("aten::")), key=lambda e: -e.self_cpu_time_total)
    print(f"  profile of one {slac.config.encoder} update: {sum(e.count for e in ops)} aten op calls "
          f"(nested included), {sum(e.self_cpu_time_total for e in ops) / 1e3:.0f} ms self CPU")
    for e in ops[:rows]:
        print(f"    {e.key:42} {e.self_cpu_time_total / 1e3:9.1f} ms {e.count:6d} calls")


def minor_faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def faults_mib(faults: int) -> float:
    """Minor page faults -> the MiB they paged in."""
    return round(faults * resource.getpagesize() / 2**20, 1)


def warm_up(slac: SLAC, replay: SequenceReplay, at_least: int, at_most: int, quiet_faults: int = 1024) -> int:
    """Untimed updates until the heap stops growing: ``at_least`` of them, then more while an update page-faults
    more than ``quiet_faults`` pages (4 MiB) in, up to ``at_most``. Returns how many ran."""
    done, faulted = 0, quiet_faults + 1
    while done < at_least or (done < at_most and faulted > quiet_faults):
        before = minor_faults()
        slac.update(replay)
        faulted = minor_faults() - before
        done += 1
    return done


def parse_overrides(items: list[str]) -> dict:
    """FIELD=VALUE strings -> {field: value}, the value read as a Python literal where it is one."""
    overrides = {}
    for item in items:
        key, value = item.split("=", 1)
        try:
            overrides[key] = eval(value, {})  # noqa: S307 - a developer's command line
        except Exception:  # noqa: BLE001
            overrides[key] = value
    return overrides


def split_run_options(overrides: dict, defaults: tuple[str, str] = ("auto", "nhwc")) -> tuple[str, str, dict]:
    """``precision`` (a SLAC argument: auto | bf16 | fp32) and ``layout`` (of the conv stacks on CPU: nhwc | nchw) apart
    from the SlacConfig fields."""
    rest = dict(overrides)
    precision, layout = rest.pop("precision", defaults[0]), rest.pop("layout", defaults[1])
    if layout not in ("nhwc", "nchw"):
        raise SystemExit(f"layout={layout!r}: expected nhwc or nchw")
    return precision, layout, rest


class PreviousSharedSampling(SLAC):
    """The shared sampling this project used before the coverage fix, kept here to time it beside the current one:
    sequences of S + W frames drawn only where all W windows lie inside one episode (S - 1 padding frames), the
    model step on each sequence's first S + 1 frames, every window in the actor-critic loss. Its cost is what the
    current sampler is held to (``--against-previous``)."""

    start_padding_of = staticmethod(lambda config: config.seq_len - 1)

    def update(self, replay, generator=None, demos=None):
        s, w = self.config.seq_len, self.config.ac_windows_per_sequence
        batch = self.prepare_batch(replay.sample(self.config.model_batch_size, generator, seq_len=s + w - 1))
        with torch.no_grad():
            later = self.encode(*(batch[key][:, s + 1:] for key in C.FRAME_KEYS))
        metrics, features = self._model_step({key: batch[key][:, : s + 1 if key in C.FRAME_KEYS else s]
                                              for key in C.BATCH_KEYS})
        return {**metrics, **self._actor_critic_step(batch, torch.cat([features, later], dim=1))}


def build(config: SlacConfig, precision: str, layout: str, action_dim: int, history_len: int,
          kind: type = SLAC) -> SLAC:
    slac = kind(config, action_dim, history_len, precision=precision)
    if layout == "nchw":
        run_convs_in_nchw(slac)
    return slac


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encoders", default=",".join(ENCODERS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5, help="timed updates per path (after warm-up)")
    parser.add_argument("--warmup", type=int, default=4,
                        help="untimed updates first: oneDNN creates its kernels during the first 2-3 updates")
    parser.add_argument("--max-warmup", type=int, default=12,
                        help="after --warmup, keep warming up (to this many updates per path) while an update still "
                             "page-faults new heap in: VTT's heap keeps growing for ~6 updates, and on this VM each "
                             "fault costs ~30 us of system time")
    parser.add_argument("--results", type=Path, default=RESULTS / "slac_update.jsonl",
                        help="the JSON-lines file this run's result is appended to (with commit, machine, torch)")
    parser.add_argument("--no-plain", action="store_true", help="skip the plain path")
    parser.add_argument("--glibc-malloc", action="store_true",
                        help="leave glibc's malloc thresholds as they are (no reuse_freed_memory at start-up)")
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="SlacConfig overrides (or precision=fp32) for both paths, e.g. "
                             "decoder_channels='(64,32,16,8)'")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="after timing, profile one fast update (torch.profiler) and print its N costliest ops "
                             "by self CPU time, and how many aten ops it ran")
    parser.add_argument("--against-previous", action="store_true",
                        help="instead of the plain path, alternate with the previous shared sampling "
                             "(PreviousSharedSampling: no coverage of short episodes and episode ends) at the same "
                             "config: the cost the current sampler is held to")
    parser.add_argument("--against", nargs="*", default=None, metavar="FIELD=VALUE",
                        help="instead of the plain path, alternate with the fast path plus these overrides (an A/B "
                             "of one item under the same load), e.g. --against precision=fp32")
    args = parser.parse_args(argv)
    context = run_context()
    if not args.glibc_malloc:
        reuse_freed_memory()
    torch.set_num_threads(args.threads)
    precision, layout, overrides = split_run_options(parse_overrides(args.set))
    against_precision, against_layout, against = split_run_options(parse_overrides(args.against or []),
                                                                   (precision, layout))
    action_dim, history_len = 3, 25
    results = {}
    # the dtype the encoders compute in at precision "auto": an AVX2-only CPU has no fast bf16 matmul at all
    dtype = torch.bfloat16 if computes_bf16_natively(torch.device("cpu")) else torch.float32
    dtype_name = str(dtype).removeprefix("torch.")
    peak = matmul_gflops(dtype)
    square = matmul_gflops(dtype, 4096, 4096, 4096, calls=3)
    print(f"torch {torch.__version__}, {args.threads} threads, action_dim={action_dim}, K={history_len}; "
          f"{dtype_name} matmul {peak:.0f} GFLOP/s at 11520x384 @ 384x1536 (floor s = an update's GFLOP at that "
          f"rate), {square:.0f} GFLOP/s at 4096^3")
    header = (f"{'encoder':8} {'params':>9} {'MFLOP/fr':>9} {'GFLOP/up':>9} {'floor s':>8} {'fast s':>8} "
              f"{'cpu s':>7} {'plain s' if args.against is None and not args.against_previous else 'B s':>8} "
              f"{'speedup':>8}")
    print(header)
    for name in args.encoders.split(","):
        torch.manual_seed(0)
        fast_cfg = SlacConfig(encoder=name, **overrides)
        paths = {"fast": (fast_cfg, precision, layout)}
        if args.against_previous:
            paths["previous"] = (fast_cfg, precision, layout, PreviousSharedSampling)
        elif args.against is not None:
            paths["against"] = (SlacConfig(encoder=name, **{**overrides, **against}), against_precision, against_layout)
        elif not args.no_plain:
            paths["plain"] = (fast_cfg.original_sampling(), "fp32", "nchw")
        slacs = {k: build(*path[:3], action_dim, history_len, *path[3:]) for k, path in paths.items()}
        # each path samples a replay padded as it expects (the previous sampling: S - 1 frames)
        replays = {key: random_replay(fast_cfg, action_dim, history_len, episodes=4, steps=60,
                                      start_padding=getattr(slac, "start_padding_of", lambda c: None)(fast_cfg))
                   for key, slac in slacs.items()}
        replay = replays["fast"]
        warmups = {key: warm_up(slac, replays[key], args.warmup, args.max_warmup) for key, slac in slacs.items()}
        wall = {k: [] for k in slacs}
        cpu = {k: [] for k in slacs}
        faults = {k: 0 for k in slacs}  # minor page faults in the timed updates: new heap paged in
        for _ in range(args.repeats):
            for key, slac in slacs.items():  # alternate: the same load for both paths
                t0, c0, f0 = time.perf_counter(), time.process_time(), minor_faults()
                slac.update(replays[key])
                wall[key].append(time.perf_counter() - t0)
                cpu[key].append(time.process_time() - c0)
                faults[key] += minor_faults() - f0
        fast = slacs["fast"]
        row = {
            "update_s": round(statistics.median(wall["fast"]), 4),
            "cpu_s": round(statistics.median(cpu["fast"]), 4),
            "warmup_updates": warmups,
            "timed_fault_mib": {k: faults_mib(n) for k, n in faults.items()},
            "params": sum(p.numel() for p in fast.parameters() if p.requires_grad),
            "encoder_params": sum(p.numel() for p in fast.encoder.parameters()),
            "mflops_per_frame": round(forward_mflops_per_frame(fast), 2),
            "update_gflop": round(update_gflop(fast, replay), 3),
        }
        row["floor_s"] = float(f"{row['update_gflop'] / peak:.3g}")  # 3 significant digits: tiny at tiny sizes
        row["matmul_dtype"] = dtype_name
        row["matmul_gflops"] = round(peak, 1)
        row["matmul_gflops_4096"] = round(square, 1)
        other = next((key for key in wall if key != "fast"), None)  # "plain", "previous", "against" or none
        if other:
            row[f"{other}_update_s"] = round(statistics.median(wall[other]), 4)
            row["speedup"] = round(row[f"{other}_update_s"] / row["update_s"], 2)
        results[name] = row
        print(f"{name:8} {row['params']:>9} {row['mflops_per_frame']:>9.1f} {row['update_gflop']:>9.1f} "
              f"{row['floor_s']:>8.3f} {row['update_s']:>8.3f} "
              f"{row['cpu_s']:>7.3f} {row.get(f'{other}_update_s', float('nan')):>8.3f} "
              f"{row.get('speedup', float('nan')):>8.2f}", flush=True)
        if args.profile:
            print_profile(fast, replay, args.profile)
    append_result(args.results, context, results, args.threads)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
