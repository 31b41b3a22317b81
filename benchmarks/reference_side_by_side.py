"""Our full SLAC update against the reference implementation's learning step, side by side in one process, CPU.

The reference is the VTT authors' SLAC code (github.com/yich7045/Visuo-Tactile-Transformers-for-Manipulation, fp32).
This repository does not include it: put a checkout anywhere and pass the path.

    git clone https://github.com/yich7045/Visuo-Tactile-Transformers-for-Manipulation /tmp/vtt-reference
    uv run python benchmarks/reference_side_by_side.py --reference /tmp/vtt-reference
    uv run python benchmarks/reference_side_by_side.py --reference /tmp/vtt-reference --encoders vtt --repeats 3

For each encoder the reference has (concat, poe, vtt), on synthetic data at the same sizes (84x84 RGB, S = 8,
model batch 32, actor-critic batch 256, 2 threads), the two alternate step by step so that both see the same load:
- the reference's learning step as its trainer runs it every environment step (``push_insert_trainer.py``):
  ``update_latent``, ``update_sac`` and ``update_latent_align``, each sampling its own batch from the reference's
  replay; besides, untimed in the step, two of its parts on their own: the model update (``update_latent``) and
  the encoding of a 256-window actor-critic batch (``latent.encoder`` under ``no_grad``);
- ours: one ``SLAC.update`` (model step with the alignment negatives, then the actor-critic step), the default
  config and precision, or with ``--set`` overrides (SlacConfig fields, ``precision=fp32``, ``layout=nchw``).
Each figure is a median over the repeats; ``ratio`` = reference step / ours. The last line is one JSON object, also
appended with commit, machine, torch version and command to ``results/reference_side_by_side.jsonl``
(``--results``). The process starts as the app does, with ``reuse_freed_memory()`` (vt_slac/cpu_memory.py), which
is process-wide; it speeds the reference up too, so the ratio is if anything conservative. Our decoder is narrower
than the reference's (docs/policies.md); ``--set "decoder_channels=(256,128,64,32)"`` times ours with the
reference's widths.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "policies"))  # runnable without the workspace install
sys.path.insert(0, str(Path(__file__).resolve().parent))
from slac_update import (
    RESULTS,
    append_result,
    build,
    faults_mib,
    minor_faults,
    parse_overrides,
    run_context,
    split_run_options,
    warm_up,
)
from vt_slac import SlacConfig
from vt_slac.cpu_memory import reuse_freed_memory
from vt_slac.synthetic import random_replay

REFERENCE_ENCODERS = {"concat": "Concatenation", "poe": "POE", "vtt": "VTT"}  # our name -> the reference's
REFERENCE_MODULE = Path("slac") / "push_insert_algo.py"
CLONE = "git clone https://github.com/yich7045/Visuo-Tactile-Transformers-for-Manipulation <dir>"


class NoWriter:
    """The reference logs to a tensorboard writer every 1000 steps; nothing to log here."""

    def add_scalar(self, *args, **kwargs) -> None:
        pass


def reference_algorithm(encoder: str, slots: int = 4096, distinct: int = 64, seed: int = 0):
    """The reference's algorithm object on CPU, its replay filled with random sequences.

    ``slots`` stored sequences point at ``distinct`` random ones (the reference keeps images as a Python list, so
    this costs no memory): its misaligned-batch sampler redraws until two sets of 32 indices are disjoint, which
    needs a replay much larger than 32.
    """
    from slac.push_insert_algo import pushing_SlacAlgorithm  # the reference checkout, put on sys.path by main

    algo = pushing_SlacAlgorithm(device="cpu", buffer_size=slots, encoder=encoder)
    rng = np.random.default_rng(seed)
    s = algo.num_sequences
    pool = [(rng.integers(0, 256, (s + 1, 3, 84, 84), dtype=np.uint8),
             (rng.normal(size=(s + 1, 6)) * 20).astype(np.float32),  # N; the reference divides by 50
             rng.uniform(-1, 1, (s, 3)).astype(np.float32),
             rng.normal(size=(s, 1)).astype(np.float32),
             np.zeros((s, 1), dtype=np.float32)) for _ in range(distinct)]
    for i in range(slots):
        algo.buffer._append(*pool[i % distinct])
    return algo


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, required=True,
                        help=f"a checkout of the reference code ({CLONE})")
    parser.add_argument("--encoders", default=",".join(REFERENCE_ENCODERS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5, help="timed steps of each (after warm-up)")
    parser.add_argument("--warmup", type=int, default=4,
                        help="untimed steps of each first (ours keeps warming up, as in slac_update.py, while an "
                             "update still page-faults new heap in, up to --max-warmup)")
    parser.add_argument("--max-warmup", type=int, default=12)
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="SlacConfig overrides (or precision=fp32, layout=nchw) for ours")
    parser.add_argument("--results", type=Path, default=RESULTS / "reference_side_by_side.jsonl",
                        help="the JSON-lines file this run's result is appended to (with commit, machine, torch)")
    args = parser.parse_args(argv)
    context = run_context()
    if not (args.reference / REFERENCE_MODULE).is_file():
        parser.error(f"--reference {args.reference}: no {REFERENCE_MODULE} there; expected a checkout of the "
                     f"reference code: {CLONE}")
    names = args.encoders.split(",")
    unknown = [n for n in names if n not in REFERENCE_ENCODERS]
    if unknown:
        parser.error(f"--encoders {unknown}: the reference has only {', '.join(REFERENCE_ENCODERS)}")
    sys.path.insert(0, str(args.reference.resolve()))
    reuse_freed_memory()
    torch.set_num_threads(args.threads)
    precision, layout, overrides = split_run_options(parse_overrides(args.set))
    writer = NoWriter()
    action_dim, history_len = 3, 25
    print(f"torch {torch.__version__}, {args.threads} threads; reference at {args.reference}")
    print(f"{'encoder':8} {'ref model':>10} {'ref ac enc':>10} {'ref sac':>8} {'ref align':>10} {'ref step':>9} "
          f"{'ours':>8} {'ratio':>7}")
    results = {}
    for name in names:
        torch.manual_seed(0)
        algo = reference_algorithm(REFERENCE_ENCODERS[name])
        cfg = SlacConfig(encoder=name, **overrides)
        ours = build(cfg, precision, layout, action_dim, history_len)
        replay = random_replay(cfg, action_dim, history_len, episodes=4, steps=60)
        parts = {"model": algo.update_latent, "sac": algo.update_sac, "align": algo.update_latent_align}
        for _ in range(args.warmup):
            for update in parts.values():
                update(writer)
        warmups = warm_up(ours, replay, args.warmup, args.max_warmup)
        faults = 0  # minor page faults in our timed updates: new heap paged in
        ac_state, ac_tactile = algo.buffer.sample_sac(algo.batch_size_sac)[:2]
        times = {key: [] for key in (*parts, "ac_encode", "step", "ours")}
        for _ in range(args.repeats):
            step = 0.0
            for key, update in parts.items():
                t0 = time.perf_counter()
                update(writer)
                times[key].append(time.perf_counter() - t0)
                step += times[key][-1]
            times["step"].append(step)
            with torch.no_grad():
                t0 = time.perf_counter()
                algo.latent.encoder(ac_state, ac_tactile)
                times["ac_encode"].append(time.perf_counter() - t0)
            t0, f0 = time.perf_counter(), minor_faults()
            ours.update(replay)
            times["ours"].append(time.perf_counter() - t0)
            faults += minor_faults() - f0
        row = {f"{'ours' if k == 'ours' else 'ref_' + k}_s": round(statistics.median(v), 4) for k, v in times.items()}
        row["ratio"] = round(row["ref_step_s"] / row["ours_s"], 2)
        row["ours_warmup_updates"] = warmups
        row["ours_timed_fault_mib"] = faults_mib(faults)
        results[name] = row
        print(f"{name:8} {row['ref_model_s']:>10.3f} {row['ref_ac_encode_s']:>10.3f} {row['ref_sac_s']:>8.3f} "
              f"{row['ref_align_s']:>10.3f} {row['ref_step_s']:>9.3f} {row['ours_s']:>8.3f} {row['ratio']:>7.2f}",
              flush=True)
        del algo, ours, parts  # the next encoder's pair starts from a freed heap
    append_result(args.results, context, results, args.threads)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
