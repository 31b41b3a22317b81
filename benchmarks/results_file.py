"""Where benchmark scripts record what they measured: ``results/<name>.json`` (committed), with the figures and what
they depend on (commit, machine, library versions, the command that produced them)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

RESULTS_DIR = Path(__file__).resolve().parent.parent / "results"


def _commit() -> str:
    root = RESULTS_DIR.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+uncommitted changes" if dirty.stdout.strip() else "")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "not installed"


def environment() -> dict:
    cores = os.cpu_count()  # the machine's, not this process's affinity (benchmarks pin themselves)
    return {
        "commit": _commit(),
        "machine": f"{_cpu()}, {cores} cores",
        "python": platform.python_version(),
        "torch": _version("torch"),
        "mujoco": _version("mujoco"),
        "robosuite": _version("robosuite"),
        "command": "uv run python " + " ".join([os.path.relpath(sys.argv[0], RESULTS_DIR.parent), *sys.argv[1:]]),
    }


def write_result(name: str, figures: dict) -> Path:
    """Write ``results/<name>.json``: ``{"figures": ..., **environment()}``; returns the path."""
    RESULTS_DIR.mkdir(exist_ok=True)
    path = RESULTS_DIR / f"{name}.json"
    path.write_text(json.dumps({"figures": figures, **environment()}, indent=2) + "\n")
    return path
