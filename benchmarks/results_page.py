"""docs/results.md, written from the comparison's committed files (never by hand): the figure, the table that
`vt-slac compare` wrote, and one line per cell read from its CSV and JSON: how far it got, when it first reached
50 % and 80 %, its late success (the last 5 evaluations pooled) with the mean action, with sampled actions and in
its training episodes, the random policy's level, and the critics' start value against the return received.

    uv run python benchmarks/results_page.py                       # results/comparison -> docs/results.md
    uv run python benchmarks/results_page.py --results DIR --name NAME --out PAGE
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LATE = 5  # evaluations pooled for "late success", as the comparison table's column


def _float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _num(value: float) -> str:
    return f"{value:.0f}" if abs(value) >= 10 else f"{value:.2f}"


def _pooled(rows: list[dict], rate: str, count: str) -> tuple[float, int] | None:
    """(pooled success rate, episodes) of the last LATE rows that have both columns."""
    pairs = [(_float(r.get(rate)), _float(r.get(count))) for r in rows]
    pairs = [(p, int(n)) for p, n in pairs if p is not None and n]
    if not pairs:
        return None
    pairs = pairs[-LATE:]
    episodes = sum(n for _, n in pairs)
    return sum(p * n for p, n in pairs) / episodes, episodes


def _first_at(rows: list[dict], threshold: float) -> str:
    for row in rows:
        if (_float(row.get("eval_success_rate")) or 0.0) >= threshold:
            return f"{int(float(row['env_steps'])):,}"
    return "not reached"


def cell_line(facts: dict, rows: list[dict]) -> str:
    name = f"{facts['task']} {facts['encoder']} seed {facts['seed']}"
    if facts.get("occlusion", "none") != "none":
        name += f" (occlusion {facts['occlusion']})"
    steps = int(float(rows[-1]["env_steps"]))
    state = "finished" if facts.get("finished") else f"unfinished, at {steps:,} of {facts['target_env_steps']:,}"
    parts = [f"**{name}** ({state}; {len(rows)} evaluations)",
             f"first evaluation at >= 50 %: {_first_at(rows, 0.5)}, at >= 80 %: {_first_at(rows, 0.8)}"]
    for label, rate, count in (("mean action", "eval_success_rate", "eval_episodes"),
                               ("sampled actions", "stochastic_success_rate", "stochastic_episodes"),
                               ("training episodes", "train_success_rate", "train_episodes")):
        late = _pooled(rows, rate, count)
        if late is not None:
            parts.append(f"late success, {label}: {late[0]:.2f} ({late[1]} episodes)")
    if facts.get("random_success_rate") is not None:
        parts.append(f"random policy: {facts['random_success_rate']:.2f}")
    last = rows[-1]
    q, ret = _float(last.get("start_q")), _float(last.get("start_return"))
    if q is not None and ret is not None:
        parts.append(f"at the last evaluation the critics' start value {_num(q)} against a discounted return of "
                     f"{_num(ret)}")
    if facts.get("hardware"):
        parts.append(f"ran on {facts['hardware']}")
    return "- " + "; ".join(parts) + "."


def _shown(path: Path) -> str:
    """A folder as the page names it: relative to the repository where it lies inside it."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def page(results: Path, name: str, out: Path) -> str:
    table = results / f"{name}.md"
    cells = []
    for facts_file in sorted(results.glob("*.json")):
        if facts_file.name.startswith(f"{name}."):
            continue
        facts = json.loads(facts_file.read_text())
        csv_file = facts_file.with_suffix(".csv")
        if not ({"task", "encoder", "seed"} <= facts.keys()) or not csv_file.is_file():
            continue
        with open(csv_file, newline="") as handle:
            rows = list(csv.DictReader(handle))
        if rows:
            cells.append(cell_line(facts, rows))
    figure = os.path.relpath(results / f"{name}.png", out.parent)
    lines = [
        "# Results: the comparison",
        "",
        f"Written by `uv run python benchmarks/results_page.py` from `{_shown(results)}/` (each cell's "
        "CSV and JSON, the table and the figure `vt-slac compare` drew); rerun it after new cells land.",
        "",
        f"![{name}]({figure})",
        "",
        table.read_text().strip() if table.is_file() else "(no table yet)",
        "",
        "## Cell by cell",
        "",
        f"Late success pools the last {LATE} evaluations. The mean action is the curve's headline; sampled actions "
        "act on the same episode seeds; the training episodes are those between the evaluations (docs/training.md, "
        "\"Reading a run's diagnostics\").",
        "",
        *(cells or ["(no cell yet)"]),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=ROOT / "results" / "comparison")
    parser.add_argument("--name", default="comparison", help="the drawing's name (NAME.md, NAME.png)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        raise SystemExit(f"--results {args.results}: no such folder")
    args.out.write_text(page(args.results.resolve(), args.name, args.out.resolve()))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
