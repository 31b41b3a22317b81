"""The toy learning test's margin over seeds: how far SLAC (fusion) ends above a random policy on ToyReach.

Runs the training of ``tests/test_learning_toy.py`` (the very function the test calls) for each seed, on one
thread as the test does, and prints one JSON line per seed and, last, a summary object (margins, mean, std, min)
that is also written to ``results/toy_learning_margin.json``. The test asserts a margin far below the minimum:
    uv run python benchmarks/toy_learning_margin.py --seeds 0 1 2 3 --jobs 2
``--offline-demos`` does the same for ``tests/test_learning_toy_demos.py`` (SLAC trained offline on expert
episodes; also the expert's return) into ``results/toy_demos_margin.json``:
    uv run python benchmarks/toy_learning_margin.py --offline-demos --seeds 0 1 2 --jobs 2
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import test_learning_toy as toy
import test_learning_toy_demos as toy_demos

from results_file import report


def run_seed(seed: int) -> dict:
    torch.set_num_threads(1)  # as the test
    start = time.perf_counter()
    random_return, learned_return = toy.train(seed)
    return {"seed": seed, "random_return": round(random_return, 2), "learned_return": round(learned_return, 2),
            "margin": round(learned_return - random_return, 2), "seconds": round(time.perf_counter() - start, 1)}


def run_seed_offline(seed: int) -> dict:
    torch.set_num_threads(1)
    start = time.perf_counter()
    random_return, expert_return, learned_return = toy_demos.train_offline(seed)
    return {"seed": seed, "random_return": round(random_return, 2), "expert_return": round(expert_return, 2),
            "learned_return": round(learned_return, 2), "margin": round(learned_return - random_return, 2),
            "seconds": round(time.perf_counter() - start, 1)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--jobs", type=int, default=1, help="seeds trained at once, one process each")
    parser.add_argument("--offline-demos", action="store_true",
                        help="the offline test from expert demos (tests/test_learning_toy_demos.py) instead")
    args = parser.parse_args(argv)
    runs = []
    work, name, asserted = ((run_seed_offline, "toy_demos_margin", toy_demos.MARGIN) if args.offline_demos
                            else (run_seed, "toy_learning_margin", toy.MARGIN))
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for run in pool.map(work, args.seeds):
            runs.append(run)
            print(json.dumps(run), flush=True)
    margins = [run["margin"] for run in runs]
    summary = {"runs": runs, "asserted_margin": asserted, "margin_mean": round(statistics.mean(margins), 2),
               "margin_std": round(statistics.stdev(margins), 2) if len(margins) > 1 else 0.0,
               "margin_min": min(margins)}
    report(name, summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
