"""Where benchmark scripts record what they measured, and what a result depends on besides its inputs.

Two forms, both under the committed ``results/``: ``write_result`` writes ``results/<name>.json`` (the figures of
one run, replaced by the next), ``append_result`` appends one JSON line to ``results/<name>.jsonl`` (a history of
runs). Both carry the commit, the machine (CPU model and cores), the library versions and the command.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
from importlib import metadata
from pathlib import Path

from vt_robosuite.app.report import cpu_model, source_commit

ROOT = Path(__file__).resolve().parent.parent
RESULTS_DIR = ROOT / "results"


def machine() -> str:
    """The CPU model (what the figures depend on most) and the machine's core count (not this process's affinity:
    benchmarks pin themselves)."""
    return f"{cpu_model()}, {os.cpu_count()} cores"


def command_line() -> str:
    """How this process was started, as a repo command (the script path relative to the repository)."""
    script = Path(sys.argv[0]).resolve()
    name = script.relative_to(ROOT).as_posix() if script.is_relative_to(ROOT) else sys.argv[0]
    return "uv run python " + shlex.join([name, *sys.argv[1:]])


def _version(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def environment() -> dict:
    return {"commit": source_commit(), "machine": machine(), "python": platform.python_version(),
            "torch": _version("torch"), "mujoco": _version("mujoco"), "robosuite": _version("robosuite"),
            "command": command_line()}


def write_result(name: str, figures: dict) -> Path:
    """Write ``results/<name>.json``: ``{"figures": ..., **environment(), load average}``; returns the path. The
    1-minute load average at the end says whether other work shared the machine (wall clocks depend on it)."""
    RESULTS_DIR.mkdir(exist_ok=True)
    path = RESULTS_DIR / f"{name}.json"
    record = {"figures": figures, **environment(), "load_average": round(os.getloadavg()[0], 2)}
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def report(name: str, figures: dict) -> None:
    """Write ``results/<name>.json`` and print ``figures`` as the last line (one JSON object, for a pipe)."""
    write_result(name, figures)
    print(json.dumps(figures))


def run_dir_parser(doc: str, episodes: int, name: str) -> argparse.ArgumentParser:
    """The arguments of a script that studies one trained run: the run folder, how many episodes to play and the
    results name (``results/<name>.json``); the script adds its own."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="a run folder (its latest checkpoint is loaded)")
    parser.add_argument("--episodes", type=int, default=episodes)
    parser.add_argument("--name", default=name, help="results/<name>.json")
    return parser


def append_figures(name: str, figures: dict, path: Path | None = None) -> Path:
    """Append ``{"figures": ..., **environment(), load average}`` as one line of ``path`` (default
    ``results/<name>.jsonl``; a history: each run's figures stay beside the earlier ones, on whatever machine they
    were measured); returns the path."""
    path = path or RESULTS_DIR / f"{name}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"figures": figures, **environment(), "load_average": round(os.getloadavg()[0], 2)}
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")
    return path


def run_context() -> dict:
    """Taken when a timed run starts: the commit, the machine, the torch version, the command, and the 1-minute
    load average (the machine may be shared)."""
    import torch

    return {"commit": source_commit(), "machine": machine(), "torch": torch.__version__, "command": command_line(),
            "load_average_at_start": round(os.getloadavg()[0], 2)}


def append_result(path: Path, context: dict, results: dict, threads: int) -> None:
    """Append one JSON line (``run_context()`` from the start of the run, the threads, the load average now and
    ``results``) to ``path``."""
    record = {**context, "threads": threads, "load_average_at_end": round(os.getloadavg()[0], 2), "results": results}
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")
    print(f"appended to {path}")
