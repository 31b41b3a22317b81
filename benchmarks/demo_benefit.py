"""What demonstrations buy: env steps and wall clock to 50 % / 80 % evaluation success with 0, 5, 20 and 50
scripted-expert episodes (fusion SLAC, the cpu-quick schedule), over seeds; writes results/demo_benefit.json.

    uv run python benchmarks/demo_benefit.py --jobs 2                         # the default grid, resumable
    uv run python benchmarks/demo_benefit.py --tasks DoorOpen-v0 --demos none expert:20 --seeds 0
    uv run python benchmarks/demo_benefit.py --draw-only                      # the figure from the committed result

One `vt-slac compare` grid per demonstration setting, in runs/demo_benefit/<setting>/. It is incremental: interrupt
it at any time and run the same command again; finished runs are reused and unfinished ones resume. After every
setting it rewrites results/demo_benefit.json from every run with results so far (a setting with no finished run
is left out), so a partial grid is reported as partial: each row says how many seeds it holds, and each of its runs
keeps its whole curve. From those curves it draws docs/images/training/demo_benefit.png: evaluation success against
env steps per setting, mean ± std over seeds, one panel per task.

The cpu-quick schedule runs with its time budget off, so every run reaches the same env steps whatever the machine's
load; video off. The default grid is 2 tasks x 4 settings x 2 seeds = 16 runs of ~12 min each on the 2-core CPU,
two at a time with --jobs 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_file import RESULTS_DIR, ROOT, write_result

THRESHOLD = 0.8
FIGURE = ROOT / "docs" / "images" / "training" / "demo_benefit.png"


def _runs(grid: Path, task: str) -> list[tuple[int, list[dict]]]:
    """(seed, metrics.csv rows) of every run of ``task`` in ``grid``."""
    found = []
    for metrics in sorted(grid.glob(f"{task}-fusion-s*/metrics.csv")):
        with metrics.open() as handle:
            found.append((int(metrics.parent.name.rsplit("-s", 1)[1]), list(csv.DictReader(handle))))
    return found


def runs_reaching(grid: Path, task: str, threshold: float) -> list[dict]:
    """Per run of ``task`` in ``grid``: its seed, the env steps it was evaluated to, its best evaluation, the env
    steps and wall clock at its first evaluation at or above ``threshold`` (None when it never got there), and how
    many evaluations from that one on stayed at or above it. The wall clock is the run's own (`wall_time_s` of
    metrics.csv: from the start of its loop, the random baseline and the demonstrations included, imports and env
    creation not)."""
    found = []
    for seed, rows in _runs(grid, task):
        success = [float(r["eval_success_rate"]) for r in rows]
        first = next((i for i, rate in enumerate(success) if rate >= threshold), None)
        hit = rows[first] if first is not None else None
        after = success[first:] if first is not None else []
        found.append({"seed": seed, "evaluated_to": int(rows[-1]["env_steps"]), "best_success": max(success),
                      "env_steps": int(hit["env_steps"]) if hit else None,
                      "wall_time_s": round(float(hit["wall_time_s"]), 1) if hit else None,
                      "evaluations_from_then_on": len(after),
                      "of_them_at_threshold": sum(rate >= threshold for rate in after),
                      # the whole curve, so that the figure is redrawn from this file once the runs are gone
                      "curve": {"env_steps": [int(r["env_steps"]) for r in rows], "success": success}})
    return found


def draw(rows: list[dict], tasks: list[str], settings: list[str]) -> None:
    """The figure from the result's rows: per task and setting, every run's curve."""
    from vt_robosuite.app.plots import plot_comparison

    label = {"none": "none (the paper's SLAC)"}
    drawn = {task: {label.get(s, s.replace("expert:", "") + " expert episodes"):
                    [(run["curve"]["env_steps"], run["curve"]["success"]) for run in row["runs"]]
                    for s in settings for row in rows if row["demos"] == s and row["task"] == task}
             for task in tasks}
    drawn = {task: per for task, per in drawn.items() if per}
    if drawn:
        FIGURE.parent.mkdir(parents=True, exist_ok=True)
        plot_comparison(drawn, FIGURE)
        print(f"drew {FIGURE}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=["DoorOpen-v0", "PegInsertion-v0"])
    parser.add_argument("--demos", nargs="+", default=["none", "expert:5", "expert:20", "expert:50"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--steps", type=int, default=6_000, help="env steps per run (cpu-quick's)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "demo_benefit")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time (one thread each)")
    parser.add_argument("--report-only", action="store_true", help="no training: rewrite the result from the runs")
    parser.add_argument("--draw-only", action="store_true",
                        help="no training, no result: redraw the figure from results/demo_benefit.json")
    args = parser.parse_args(argv)
    if args.draw_only:
        figures = json.loads((RESULTS_DIR / "demo_benefit.json").read_text())["figures"]
        draw(figures["rows"], args.tasks, figures["settings"])
        return 0

    from vt_robosuite.app.cli import main as vt_slac

    rows, status = [], 0
    for demos in args.demos:
        grid = args.out / demos.replace(":", "")
        if not args.report_only:
            status |= vt_slac(["compare", "--tasks", *args.tasks, "--encoders", "fusion", "--seeds",
                               *map(str, args.seeds), "--steps", str(args.steps), "--preset", "cpu-quick",
                               "--demos", demos, "--out", str(grid), "--set", "time_budget_s=none",
                               "--set", "video=false",
                               # one thread for every run, so that their wall clocks compare (left to itself,
                               # compare picks threads by the load average at each run's start)
                               "--threads", "1", "--jobs", str(args.jobs)])
        table = grid / "comparison.csv"
        if table.is_file():
            with table.open() as handle:
                rows += [{"demos": demos, **row, "runs": runs_reaching(grid, row["task"], THRESHOLD)}
                         for row in csv.DictReader(handle)]
        path = write_result("demo_benefit", {"settings": args.demos, "seeds": args.seeds, "steps": args.steps,
                                             "rows": rows})
        print(f"wrote {path} ({len(rows)} rows)")
    draw(rows, args.tasks, args.demos)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
