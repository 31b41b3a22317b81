"""What a LeRobotDataset folder says about itself, read from its metadata files only (no frames, no video decoding):
`vt-slac record` (appending), `--demos DATASET` (checking it fits the run) and the dataset card read it here."""

from __future__ import annotations

import json
from pathlib import Path

# in a dataset folder while `vt-slac record` writes an episode: what a roll-back returns to (app/record.py)
JOURNAL = ".episode-journal"


def read_dataset_info(root: Path) -> dict:
    """`meta/info.json` of a LeRobotDataset folder (fps, episodes, frames, features, codebase_version, ...)."""
    path = Path(root) / "meta" / "info.json"
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        info = None
    if not isinstance(info, dict):
        raise FileNotFoundError(f"{root} is not a LeRobotDataset folder: {path} is missing or unreadable")
    return info


def dataset_tasks(root: Path) -> list[str]:
    """The task strings of a LeRobotDataset folder (`meta/tasks.parquet`), in index order; [] if unreadable."""
    try:
        import pandas as pd

        return [str(t) for t in pd.read_parquet(Path(root) / "meta" / "tasks.parquet").index]
    except Exception:  # an older layout or no tasks file: the caller says "not reported" or names what is missing
        return []
