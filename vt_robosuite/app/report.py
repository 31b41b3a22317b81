"""What a run leaves for people to read: the files' names, the curve beside the random level, the hardware line, the
parameter count, and the command's clock. `vt-slac train` writes them at the end of a run; `vt-slac eval` adds the
hardware line to its result."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

from vt_robosuite.app.metrics import EVAL_CSV, TRAIN_CSV, read_csv

BASELINE_FILE = "baseline.json"  # the random policy's evaluation, measured at the start of the run
SUMMARY_FILE = "summary.json"  # counters, final evaluation, random baseline, hardware: written by a finished run
CURVE_FILE = "curve.png"
VIDEO_FILE = "eval_episode.mp4"


def write_curve(run_dir: Path, baseline: dict | None, title: str) -> None:
    """The run's learning curve (metrics.csv) beside the random level and the training episodes, as curve.png."""
    from vt_robosuite.app.plots import plot_run_curve

    rows = read_csv(run_dir / EVAL_CSV)
    if rows:
        plot_run_curve(rows, baseline, run_dir / CURVE_FILE, title, read_csv(run_dir / TRAIN_CSV))


def write_summary(run_dir: Path, config, counters: dict, *, final_eval: dict, baseline: dict, policy,
                  stopped_by_budget: bool, video: Path | None) -> Path:
    """summary.json, the mark of a finished run: its counters, final evaluation beside the random baseline,
    parameters, hardware, commit and video. ``config`` is the run's ``RunConfig``."""
    summary = {"run_dir": str(run_dir), "task": config.task, "encoder": config.encoder, "seed": config.seed,
               "counters": counters, "final_eval": final_eval, "random_baseline": baseline,
               "parameters": count_parameters(policy), "target_env_steps": config.schedule.total_env_steps,
               "stopped_by_time_budget": stopped_by_budget, "process_wall_time_s": round(process_age_s(), 1),
               "hardware": hardware(config.device), "commit": source_commit(), "video": str(video) if video else None}
    path = run_dir / SUMMARY_FILE
    path.write_text(json.dumps(summary, indent=2))
    return path


#: what a measured figure depends on, relative to the checkout: a change here marks the commit "-dirty"
SOURCE_PATHS = ("policies", "vt_robosuite", "lerobot_env", "benchmarks", "tests", "pyproject.toml", "uv.lock")


def source_commit() -> str:
    """The commit of the checkout this package runs from, with ``-dirty`` when its code (packages, benchmarks, tests;
    not the docs or the results) differs from it; "unknown" outside a git checkout (an installed wheel)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *SOURCE_PATHS],
                               cwd=root, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU model as /proc/cpuinfo names it, with the widest vector instructions it has for bfloat16 and its
    family and model numbers (the figures depend on all three: one model name covers Xeons with AMX and Xeons with
    plain AVX-512, whose bf16 matmuls differ many-fold, and one "AMD EPYC (AVX-512 BF16)" covered machines whose
    physics differed on the same seed), else what platform knows."""
    try:
        with open(cpuinfo) as handle:
            fields = {key.strip(): value.strip() for key, _, value in (line.partition(":") for line in handle)}
    except OSError:
        fields = {}
    if "model name" not in fields:
        return platform.processor() or platform.machine()
    name, flags = fields["model name"], set(fields.get("flags", "").split())
    isa = next((label for flag, label in (("amx_tile", "AMX"), ("avx512_bf16", "AVX-512 BF16"),
                                         ("avx512f", "AVX-512, no BF16"), ("avx2", "AVX2")) if flag in flags), None)
    generation = (f"family {fields['cpu family']} model {fields['model']}"
                  if "cpu family" in fields and "model" in fields else None)
    details = ", ".join(part for part in (isa, generation) if part)
    return f"{name} ({details})" if details else name


def hardware(device: str) -> str:
    """One line: the CPU model, its cores and torch's threads, and the GPU when ``device`` is one."""
    import torch

    cpu = cpu_model()
    text = f"{cpu}, {os.cpu_count()} cores, torch threads {torch.get_num_threads()}"
    if device.startswith("cuda"):
        text += f", {torch.cuda.get_device_name(torch.device(device))}"
    return text


def count_parameters(module) -> int:
    return int(sum(p.numel() for p in module.parameters()))


#: when the running `vt-slac train` command started (``mark_command_start``); None: the process start counts
COMMAND_START: float | None = None


def mark_command_start() -> None:
    """Called by `vt-slac train` first thing: its time budget and wall clock count from here, so that a command run
    inside a long-lived process (a test, a notebook) gets its whole budget."""
    global COMMAND_START
    COMMAND_START = time.time()


def process_age_s() -> float:
    """Seconds since this `vt-slac train` command started (imports and env creation included), or since the
    process started when no command marked its start."""
    if COMMAND_START is not None:
        return time.time() - COMMAND_START
    import psutil

    return time.time() - psutil.Process().create_time()
