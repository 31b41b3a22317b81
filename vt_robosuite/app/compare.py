"""`vt-slac compare`: a task x encoder x occlusion x seed grid of training runs, then the paper's Figure 4/5 analog
(eval success, mean ± std across seeds, per encoder and occlusion level) and a table: env steps to 50% / 80%
success (each seed's first evaluation at or above it: mean ± std over seeds, and how many seeds got there) beside
the seed paper's, final success with its 95% interval, the paper's score (25 x success rate), wall-clock per 1k env
steps, parameters.

The grid is incremental: a finished run (summary.json at the asked step count) is reused, an unfinished one resumed,
so the same command can be rerun after an interruption or with more --steps. The cells run in local processes
(`--jobs` at a time), or as Ray tasks on a cluster with `--ray ADDRESS` (``ray_grid.py``).

`--results DIR` keeps what the grid measured as small files to commit (checkpoints stay in --out): each cell's
evaluations (``<cell>.csv``, its metrics.csv) and facts (``<cell>.json``: task, encoder, seed, preset, steps
reached of how many, curriculum, demonstrations, image size, finished, parameters, hardware), the table, the
figure, and a manifest (commit, command, machine, torch). A cell finished there is not run again, so on a fresh
clone the same command redraws the figure and table from the committed files, and runs only the cells still
missing or unfinished. The table, figure, runs and manifest are ``NAME.md``, ``NAME.csv``, ``NAME.png``,
``NAME.runs.md`` (a line per cell: how far it got, its wall clock while learning, its machine) and
``NAME.manifest.json`` (``--name``, default comparison), so that grids sharing cells (the input ablation and the
occlusion study share the unoccluded fusion and concat cells with the main grid) keep them in one results folder,
each drawing beside the others.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vt_robosuite.app.comparison_table import (
    THRESHOLDS,
    condition_label,
    markdown_table,
    random_levels,
    run_rows,
    runs_markdown,
    table_rows,
)
from vt_robosuite.app.metrics import EVAL_CSV, read_csv
from vt_robosuite.app.report import SUMMARY_FILE
from vt_robosuite.app.run_config import RUN_FILE, override_field
from vt_robosuite.app.run_lock import LOCK_FILE, lock_holder, run_lock
from vt_robosuite.app.schedule import PRESETS
from vt_robosuite.app.tasks import UsageError, check_occlusion_setting, resolve_encoder, resolve_task
from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION, OCCLUSION_LEVELS

DEFAULT_NAME = "comparison"


def drawing_files(name: str) -> dict[str, str]:
    """The files one drawing of the grid writes into --out and --results."""
    return {"figure": f"{name}.png", "table_md": f"{name}.md", "table_csv": f"{name}.csv",
            "runs_md": f"{name}.runs.md", "manifest": f"{name}.manifest.json"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tasks", nargs="+", default=["DoorOpen-v0"])
    parser.add_argument("--encoders", nargs="+", default=["fusion", "concat"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--occlusions", nargs="+", default=[DEFAULT_OCCLUSION], metavar="LEVEL",
                        help=f"camera occlusion levels to train and evaluate each cell under "
                             f"({', '.join(OCCLUSION_LEVELS)}; default {DEFAULT_OCCLUSION}); a level other than "
                             f"{DEFAULT_OCCLUSION} names its cells <task>-<encoder>-occlusion_<level>-s<seed>")
    parser.add_argument("--steps", type=int, help="env steps per run (default: the preset's)")
    parser.add_argument("--preset", default="cpu-quick", help=f"one of {', '.join(PRESETS)}")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="config override applied to every run (see vt-slac train --help)")
    parser.add_argument("--demos", default="none",
                        help="demonstrations for every run (vt-slac train --demos); default none: the encoders "
                             "are compared on the paper's SLAC, whatever the preset's default")
    parser.add_argument("--out", type=Path, help="grid folder (default runs/compare-<time>/); rerun to continue")
    parser.add_argument("--jobs", type=int, default=1,
                        help="runs in parallel (separate processes, threads split between them); 1 = sequential")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="run the cells as Ray tasks on the cluster at ADDRESS (e.g. auto, ray://head:10001; "
                             "'local' starts one on this machine); --out must be shared by every node. Needs the "
                             "ray extra (uv sync --extra ray)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int,
                        help="torch threads per run (default: idle cores // jobs; 1 with --ray, which asks Ray for "
                             "that many CPUs per cell)")
    parser.add_argument("--results", type=Path,
                        help="also keep each cell's evaluations and facts, the table, the figure and a manifest "
                             "here (small files to commit); a cell finished here is not run again")
    parser.add_argument("--draw-only", action="store_true",
                        help="run nothing: draw the figure and table (and update --results) from what --out and "
                             "--results hold now, e.g. while the grid runs elsewhere")
    parser.add_argument("--name", default=DEFAULT_NAME,
                        help="the drawing's file names in --out and --results: NAME.md, NAME.csv, NAME.png, "
                             "NAME.runs.md and NAME.manifest.json (default %(default)s); another name draws a grid "
                             "that shares cells with the first beside it")
    parser.add_argument("--figure", type=Path, help="also copy the figure here (default only <out>/NAME.png)")
    parser.add_argument("--table", type=Path, help="also copy the markdown table here")


@dataclass(frozen=True)
class Cell:
    task: str
    encoder: str
    seed: int
    occlusion: str = DEFAULT_OCCLUSION

    @property
    def condition(self) -> str:
        """A curve of the figure and a row of the table per condition: the encoder and the occlusion level."""
        return condition_label(self.encoder, self.occlusion)

    @property
    def name(self) -> str:
        occlusion = "" if self.occlusion == DEFAULT_OCCLUSION else f"-occlusion_{self.occlusion}"
        return f"{self.task}-{self.encoder}{occlusion}-s{self.seed}"


def run(args: argparse.Namespace) -> int:
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    if args.preset not in PRESETS:
        raise UsageError(f"unknown preset {args.preset!r}; valid presets: {', '.join(PRESETS)}")
    if args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", args.name):
        raise UsageError(f"--name is the stem of file names (letters, digits, _ . -), got {args.name!r}")
    files = drawing_files(args.name)
    tasks = [resolve_task(t) for t in args.tasks]
    encoders = [resolve_encoder(e) for e in args.encoders]
    if len(set(args.seeds)) != len(args.seeds):
        raise UsageError(f"--seeds has duplicates: {args.seeds}")
    if bad := [o for o in args.occlusions if o not in OCCLUSION_LEVELS]:
        raise UsageError(f"unknown --occlusions {' '.join(bad)}; valid levels: {', '.join(OCCLUSION_LEVELS)}")
    if len(set(args.occlusions)) != len(args.occlusions):
        raise UsageError(f"--occlusions has duplicates: {args.occlusions}")
    if any(override_field(o) == "occlusion" for o in args.overrides):
        raise UsageError("choose the occlusion with --occlusions, not --set (it names the cells)")
    out = args.out or Path("runs") / f"compare-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    out = out.resolve()  # the cells' commands name their run folders wherever they run (a Ray node)
    if any(o != DEFAULT_OCCLUSION for o in args.occlusions):  # before any cell starts, not in each cell's log
        for task in tasks:
            check_occlusion_setting(task)
    cells = [Cell(t, e, s, o) for t in tasks for e in encoders for o in args.occlusions for s in args.seeds]
    from vt_robosuite.app.train import auto_threads

    threads = args.threads or (1 if args.ray else max(1, auto_threads() // args.jobs))
    committed = read_committed(args.results, cells) if args.results else {}
    # a cell another process is training (another compare, a vt-slac train by hand) is left to it: never cleared,
    # never trained twice
    busy = {} if args.draw_only else {cell: holder for cell in cells
                                      if (holder := lock_holder(out / cell.name)) is not None}
    for cell, holder in busy.items():
        print(f"skipping {cell.name}: its run folder is in use by {holder}", file=sys.stderr)
    # (train_command clears a run folder that died before its first checkpoint: not while only drawing)
    commands = {} if args.draw_only else {
        cell: None if cell in busy or _finished_in(committed.get(cell), args) else train_command(cell, out, args,
                                                                                                   threads)
        for cell in cells}
    todo = [cell for cell, command in commands.items() if command is not None]
    if args.draw_only:
        print(f"grid {len(cells)} runs in {out}: drawing what they hold, running nothing")
    else:
        print(f"grid {len(cells)} runs in {out}: {len(cells) - len(todo) - len(busy)} already done, {len(busy)} "
              f"in use elsewhere, {len(todo)} to run")

    def refresh() -> dict:
        """Redraw the figure and table from every run with results so far (after each finished run); the results
        drawn, empty if no run has any yet."""
        results = {**committed}
        for cell, result in collect(out, cells).items():  # a run folder's own, unless a committed one got further
            kept = committed.get(cell)
            if kept is None or result["finished"] or result["steps"][-1] >= kept["steps"][-1]:
                results[cell] = result
        if not results:
            return results
        write_outputs(results, out, tasks, encoders, args.occlusions, args.name)
        if args.results:
            publish_results(results, out, args.results, args.preset, args.name)
        for target, name in ((args.figure, files["figure"]), (args.table, files["table_md"])):
            if target is not None:
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes((out / name).read_bytes())
        return results

    if todo:  # what is there already, drawn before the cells still to run take their hours
        refresh()
    if args.ray:
        from vt_robosuite.app.ray_grid import run_grid_on_ray

        failed = run_grid_on_ray(todo, commands, out, args.ray, cpus_per_cell=threads,
                                 gpus_per_cell=1 if args.device.startswith("cuda") else 0, on_finished=refresh)
    else:
        failed = run_grid(todo, commands, out, args.jobs, on_finished=refresh)
    if not (drawn := refresh()):
        raise UsageError(f"no run in {out} has evaluation results yet")
    print((out / files["table_md"]).read_text())
    if missing := [cell.name for cell in cells if cell not in drawn]:  # a row left out silently reads as "not asked"
        where = f"{out}" + (f" or {args.results}" if args.results else "")
        print(f"{len(missing)} of {len(cells)} runs have no evaluations in {where} and are not drawn: "
              f"{', '.join(missing)}", file=sys.stderr)
    if failed:
        print(f"{len(failed)} runs failed: {', '.join(c.name for c in failed)} (logs in {out}/logs/)",
              file=sys.stderr)
        return 1
    return 0


def train_command(cell: Cell, out: Path, args, threads: int) -> list[str] | None:
    """The `vt-slac train` command for a cell: None when done, `--resume` when started, else a fresh run."""
    run_dir = out / cell.name
    base = [sys.executable, "-m", "vt_robosuite.app.cli", "train", "--no-progress", "--threads", str(threads),
            "--device", args.device]
    steps = ["--steps", str(args.steps)] if args.steps else []
    summary = run_dir / "summary.json"
    if summary.is_file():
        done = json.loads(summary.read_text())["counters"]["env_steps"]
        stored = json.loads((run_dir / RUN_FILE).read_text())["schedule"]["total_env_steps"]
        if args.steps is None or args.steps <= done or stored == done == args.steps:
            return None
    if (run_dir / "checkpoints" / "latest").is_file():
        return base + ["--resume", str(run_dir)] + steps
    if run_dir.exists():  # started but died before its first checkpoint: start over, under its lock
        import shutil

        with run_lock(run_dir, "--out"):  # RunFolderBusy if a trainer took it since _run looked
            for child in run_dir.iterdir():
                if child.name != LOCK_FILE:
                    shutil.rmtree(child) if child.is_dir() and not child.is_symlink() else child.unlink()
    overrides = [item for o in args.overrides for item in ("--set", o)]
    if cell.occlusion != DEFAULT_OCCLUSION:
        overrides += ["--set", f"occlusion={cell.occlusion}"]
    return base + ["--task", cell.task, "--encoder", cell.encoder, "--seed", str(cell.seed), "--preset",
                   args.preset, "--demos", args.demos, "--out", str(run_dir)] + steps + overrides


def run_grid(cells: list[Cell], commands: dict, out: Path, jobs: int, on_finished=None) -> list[Cell]:
    """Run the commands, `jobs` at a time, each logging to <out>/logs/<run>.log. Returns the failed cells."""
    pending, running, failed = list(cells), {}, []
    while pending or running:
        while pending and len(running) < jobs:
            cell = pending.pop(0)
            (out / "logs").mkdir(exist_ok=True)
            log = open(out / "logs" / f"{cell.name}.log", "a")
            print(f"start {cell.name}: {' '.join(commands[cell][1:])}", flush=True)
            running[cell] = (subprocess.Popen(commands[cell], stdout=log, stderr=subprocess.STDOUT), log)
        for cell, (process, log) in list(running.items()):
            if process.poll() is not None:
                log.close()
                del running[cell]
                status = "done" if process.returncode == 0 else f"FAILED (exit {process.returncode})"
                print(f"{status} {cell.name}", flush=True)
                if process.returncode != 0:
                    failed.append(cell)
                if on_finished is not None:
                    on_finished()
        time.sleep(0.5)
    return failed


def collect(out: Path, cells: list[Cell]) -> dict:
    """results[cell] = {"rows", "steps", "success", "wall_per_1k", "params", "finished", ...} for every cell with
    metrics in its run folder."""
    results = {}
    for cell in cells:
        run_dir = out / cell.name
        if not (run_dir / EVAL_CSV).is_file() or not (rows := read_csv(run_dir / EVAL_CSV)):
            continue
        summary = json.loads((run_dir / SUMMARY_FILE).read_text()) if (run_dir / SUMMARY_FILE).is_file() else {}
        run = json.loads((run_dir / RUN_FILE).read_text()) if (run_dir / RUN_FILE).is_file() else {}
        # the run's size, machine and code: a finished run's summary records them, an unfinished one's latest
        # checkpoint too (the commit: of the code that finished the run, or that wrote that checkpoint)
        recorded = {key: summary.get(key) for key in ("parameters", "hardware", "commit")}
        if None in recorded.values():
            meta = _checkpoint_meta(run_dir)
            recorded = {key: meta.get(key) if value is None else value for key, value in recorded.items()}
        schedule = run.get("schedule") or {}
        facts = {"task": cell.task, "encoder": cell.encoder, "seed": cell.seed, "preset": run.get("preset"),
                 "env_steps": int(float(rows[-1]["env_steps"])), "target_env_steps": schedule.get("total_env_steps"),
                 "curriculum": schedule.get("curriculum"), "demos": schedule.get("demos"),
                 "camera_size": schedule.get("camera_size"), "occlusion": cell.occlusion, "finished": bool(summary),
                 "parameters": recorded["parameters"], "hardware": recorded["hardware"],
                 "wall_time_s": float(rows[-1]["wall_time_s"]), "random_success_rate": _random_success(run_dir),
                 "commit": recorded["commit"]}
        results[cell] = _result(rows, facts)
    return results


def _random_success(run_dir: Path) -> float | None:
    """The random policy's success rate on the run's evaluation episodes (measured at its start), if recorded."""
    from vt_robosuite.app.report import BASELINE_FILE

    path = run_dir / BASELINE_FILE
    return json.loads(path.read_text())["success_rate"] if path.is_file() else None


def _checkpoint_meta(run_dir: Path) -> dict:
    """The facts in the manifest of an unfinished run's latest checkpoint (parameters, hardware, commit; empty: no
    readable checkpoint, or one written before it recorded them)."""
    from vt_robosuite.app.checkpoint import CheckpointError, find_checkpoint, manifest_meta

    try:
        return manifest_meta(find_checkpoint(run_dir, quiet=True)) or {}
    except CheckpointError:
        return {}


def _result(rows: list[dict], facts: dict) -> dict:
    steps = np.array([float(r["env_steps"]) for r in rows])
    return {"rows": rows, "facts": facts, "steps": steps,
            "success": np.array([float(r["eval_success_rate"]) for r in rows]),
            "episodes": np.array([int(float(r.get("eval_episodes") or 0)) for r in rows]),  # per evaluation
            "wall_per_1k": 1000 * float(rows[-1]["wall_time_s"]) / max(1.0, steps[-1]),
            "random": facts.get("random_success_rate"),
            "params": facts.get("parameters"), "finished": bool(facts.get("finished"))}


# --- the committed results (--results) -------------------------------------------------------------------------------
def publish_results(results: dict, out: Path, results_dir: Path, preset: str, name: str = DEFAULT_NAME) -> None:
    """Write what the grid measured into ``results_dir``: <cell>.csv and <cell>.json per cell, and the drawing
    ``name``'s table, figure and manifest (the module docstring)."""
    from vt_robosuite.app.report import cpu_model, source_commit

    results_dir.mkdir(parents=True, exist_ok=True)
    for cell, result in results.items():
        with open(results_dir / f"{cell.name}.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, list(result["rows"][0]))
            writer.writeheader()
            writer.writerows(result["rows"])
        facts = {**result["facts"], "preset": result["facts"].get("preset") or preset}
        (results_dir / f"{cell.name}.json").write_text(json.dumps(facts, indent=2) + "\n")
    files = drawing_files(name)
    for kind in ("figure", "table_md", "table_csv", "runs_md"):
        (results_dir / files[kind]).write_bytes((out / files[kind]).read_bytes())
    import torch

    manifest = {"commit": source_commit(), "command": "vt-slac " + shlex.join(sys.argv[1:]),
                "machine": f"{cpu_model()}, {os.cpu_count()} cores", "torch": torch.__version__,
                "cells": sorted(cell.name for cell in results)}
    (results_dir / files["manifest"]).write_text(json.dumps(manifest, indent=2) + "\n")


def read_committed(results_dir: Path, cells: list[Cell]) -> dict:
    """The results ``publish_results`` kept for ``cells`` (those with both files)."""
    results = {}
    for cell in cells:
        table, facts = results_dir / f"{cell.name}.csv", results_dir / f"{cell.name}.json"
        if table.is_file() and facts.is_file() and (rows := read_csv(table)):
            kept = json.loads(facts.read_text())
            kept.setdefault("occlusion", cell.occlusion)  # kept before the facts recorded it: then the default
            results[cell] = _result(rows, kept)
    return results


def _finished_in(result: dict | None, args) -> bool:
    """Whether a committed cell is finished at the steps asked (the preset's when --steps is not given)."""
    if result is None or not result["finished"]:
        return False
    facts = result["facts"]
    return facts.get("preset") == args.preset and facts["env_steps"] >= (args.steps or facts["target_env_steps"])


def condition_styles(encoders: list[str], occlusions: list[str]) -> dict:
    """(colour, line style) per curve: the colour from the encoder's place in the registry and the line from the
    occlusion level's, so that an encoder looks the same in every comparison figure whichever others it is drawn
    beside, and its occluded curves are its colour, dashed (low) or dotted (high)."""
    from vt_slac.encoders import ENCODERS

    lines = ("-", "--", ":", "-.")
    return {condition_label(e, o): (f"C{ENCODERS.index(e) % 10}", lines[OCCLUSION_LEVELS.index(o) % len(lines)])
            for e in encoders for o in occlusions}


def write_outputs(results: dict, out: Path, tasks: list[str], encoders: list[str],
                  occlusions: list[str] = (DEFAULT_OCCLUSION,), name: str = DEFAULT_NAME) -> None:
    from vt_robosuite.app.plots import plot_comparison

    conditions = [condition_label(e, o) for e in encoders for o in occlusions]
    curves = {t: {k: [(results[c]["steps"], results[c]["success"]) for c in results
                      if c.task == t and c.condition == k] for k in conditions} for t in tasks}
    curves = {t: {k: runs for k, runs in per.items() if runs} for t, per in curves.items()}
    curves = {t: per for t, per in curves.items() if per}
    if not curves:
        raise UsageError(f"no run in {out} has evaluation results yet")
    rows = table_rows(results, tasks, encoders, occlusions)
    # the random policy's level per task: the mean over the seeds of the unoccluded episodes
    levels = random_levels(results)
    randoms = {t: [rate for (task, occlusion, _), rate in levels.items()
                   if task == t and occlusion == DEFAULT_OCCLUSION] for t in tasks}
    task_random_levels = {t: float(np.mean(values)) for t, values in randoms.items() if values}
    references = {r["task"]: {} for r in rows}
    for r in rows:
        if r["seed_paper_steps_to_50pct"] is not None:
            references[r["task"]][condition_label(r["encoder"], r["occlusion"])] = [
                (r[f"seed_paper_steps_to_{int(t * 100)}pct"], t) for t in THRESHOLDS]
    files = drawing_files(name)
    plot_comparison(curves, out / files["figure"], random_levels=task_random_levels, references=references,
                    styles=condition_styles(encoders, occlusions))
    with open(out / files["table_csv"], "w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / files["table_md"]).write_text(markdown_table(rows))
    (out / files["runs_md"]).write_text(runs_markdown(run_rows(results, tasks, encoders, occlusions)))
