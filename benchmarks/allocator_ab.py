"""Seconds per SLAC update with and without ``reuse_freed_memory``, each in its own process, taken in turn.

glibc's malloc thresholds are process-wide and cannot be put back to their dynamic default once set, so the
comparison needs separate processes: ``benchmarks/slac_update.py --no-plain`` as it starts (with
``reuse_freed_memory()``, as the app does) and with ``--glibc-malloc``, alternating run by run; each figure is the
median over the runs. The last line is one JSON object ``{"fusion": {"reuse_s": ..., "glibc_default_s": ...,
"ratio": ...}, ...}``, also appended with commit, machine, torch version and command to
``results/allocator_ab.jsonl`` (``--results``).

    uv run python benchmarks/allocator_ab.py                        # fusion and concat, 4 runs each
    uv run python benchmarks/allocator_ab.py --encoders vtt --runs 2 --repeats 1
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slac_update import RESULTS, append_result, run_context

SLAC_UPDATE = Path(__file__).resolve().parent / "slac_update.py"


def one_run(args: argparse.Namespace, reuse: bool) -> dict[str, float]:
    # a fixed warm-up: with glibc's defaults every update page-faults, so slac_update's wait for a quiet heap
    # would run to --max-warmup for that setting only
    cmd = [sys.executable, str(SLAC_UPDATE), "--encoders", args.encoders, "--no-plain", "--repeats", str(args.repeats),
           "--warmup", str(args.warmup), "--max-warmup", str(args.warmup), "--threads", str(args.threads),
           "--results", os.devnull, *([] if reuse else ["--glibc-malloc"]), "--set", *args.set]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return {name: row["update_s"] for name, row in json.loads(out.strip().splitlines()[-1]).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encoders", default="fusion,concat")
    parser.add_argument("--runs", type=int, default=4, help="processes per setting")
    parser.add_argument("--repeats", type=int, default=5, help="timed updates per process (slac_update.py)")
    parser.add_argument("--warmup", type=int, default=4, help="untimed updates per process first")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="passed on to slac_update.py")
    parser.add_argument("--results", type=Path, default=RESULTS / "allocator_ab.jsonl",
                        help="the JSON-lines file this run's result is appended to (with commit, machine, torch)")
    args = parser.parse_args(argv)
    context = run_context()
    times: dict[bool, list[dict[str, float]]] = {True: [], False: []}
    for run in range(args.runs):
        for reuse in (True, False):
            times[reuse].append(one_run(args, reuse))
            setting = "reuse_freed_memory" if reuse else "glibc default"
            print(f"run {run + 1}/{args.runs} {setting}: {times[reuse][-1]}", flush=True)
    results = {}
    for name in args.encoders.split(","):
        reuse_s = statistics.median(t[name] for t in times[True])
        default_s = statistics.median(t[name] for t in times[False])
        results[name] = {"reuse_s": round(reuse_s, 4), "glibc_default_s": round(default_s, 4),
                         "ratio": round(reuse_s / default_s, 3)}
        print(f"{name:8} reuse_freed_memory {reuse_s:.3f} s   glibc default {default_s:.3f} s   "
              f"ratio {reuse_s / default_s:.2f}")
    append_result(args.results, context, results, args.threads)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
