"""Learning curves of the encoders on the robosuite tasks: the longer comparison behind docs/training.md.

    uv run python benchmarks/learning_curves.py                      # default grid, resumable
    uv run python benchmarks/learning_curves.py --encoders fusion concat vtt --steps 40000

It runs `vt-slac compare` (DoorOpen-v0 and PegInsertion-v0, fusion and concat by default, seeds 0 and 1, 10k env steps) into
runs/learning_curves/ and is incremental: interrupt it at any time (Ctrl-C or kill) and run the same command
again; finished runs are reused, unfinished ones resume from their last checkpoint, and a larger --steps extends
every run. After every finished run it redraws docs/images/training/learning_curves.{png,md}; at the end the table
gets the hardware and the command. On the 2-core CPU machine, two runs at a time (--jobs 2), a run costs about
100 s per 1k env steps (measured 2026-12-13), so the default grid of 8 runs x 10k steps is about 1.1 hours.

The cpu-quick preset's network and batch sizes are used with the time budget off; `--preset paper` gives the
original sizes and schedule (for a GPU: add --device cuda).
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "docs" / "images" / "training"


def hardware() -> str:
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "none"
    return f"{cpu}, {cores} cores available, GPU: {gpu}; torch {torch.__version__}, Python {platform.python_version()}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["DoorOpen-v0", "PegInsertion-v0"])
    parser.add_argument("--encoders", nargs="+", default=["fusion", "concat"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--steps", type=int, default=10_000, help="env steps per run (rerun with more to extend)")
    parser.add_argument("--preset", default="cpu-quick")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "learning_curves")
    parser.add_argument("--jobs", type=int, default=1, help="parallel runs (2 suits the 2-core machine: one thread each)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)

    from vt_robosuite.app.cli import main as vt_slac

    command = ["compare", "--tasks", *args.tasks, "--encoders", *args.encoders,
               "--seeds", *map(str, args.seeds), "--steps", str(args.steps), "--preset", args.preset,
               "--out", str(args.out), "--jobs", str(args.jobs), "--device", args.device,
               "--set", "time_budget_s=none", "--set", "video=false",
               # redrawn after every finished run, so a long grid shows its progress
               "--figure", str(OUT_DIR / "learning_curves.png"), "--table", str(OUT_DIR / "learning_curves.md")]
    for override in args.overrides:
        command += ["--set", override]
    started = time.time()
    status = vt_slac(command)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    table = args.out / "comparison.md"
    if not table.is_file():
        return status
    invocation = "uv run python benchmarks/learning_curves.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    (OUT_DIR / "learning_curves.md").write_text(
        "# Learning curves (eval success of the deterministic actor, mean ± std over seeds)\n\n"
        f"![learning curves](learning_curves.png)\n\n{table.read_text()}\n"
        f"- command: `{invocation.strip()}` (this session: {(time.time() - started) / 3600:.2f} h; runs in "
        f"`{args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out}`)\n"
        f"- hardware: {hardware()}\n- written {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
        f"status {'complete' if status == 0 else 'incomplete (some runs failed or were interrupted)'}\n")
    print(f"wrote {OUT_DIR / 'learning_curves.png'} and {OUT_DIR / 'learning_curves.md'}")
    return status


if __name__ == "__main__":
    sys.exit(main())
