"""Checkpoints: the policy in LeRobot's pretrained format plus the trainer state, written atomically.

Layout of `<run>/checkpoints/`:

    step_000002000/
        pretrained_model/config.json        the policy (LeRobot `save_pretrained` format)
        pretrained_model/model.safetensors
        trainer_state.pt                    optimizers, counters, RNG states (torch.save of plain Python/numpy data)
        replay.pt                           the replay buffer (`SequenceReplay.state_dict()`)
        manifest.json                       size and sha256 of every file above, written last
    latest                                  name of the newest complete checkpoint, replaced last

A checkpoint is first written into a hidden temp folder, every file is fsync'ed, the manifest is added, then the
folder is renamed into place and `latest` is atomically replaced. A crash (or a full disk) at any point leaves the
previous checkpoint and `latest` as they were; a file truncated afterwards is caught by the manifest check.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

CHECKPOINTS = "checkpoints"
LATEST = "latest"
MANIFEST = "manifest.json"
POLICY_DIR = "pretrained_model"
TRAINER_STATE = "trainer_state.pt"
REPLAY = "replay.pt"
TMP_PREFIX = ".tmp-"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated, corrupt, or does not match the run; the message names the file."""


def checkpoint_name(env_steps: int, pretrain_updates: int = 0) -> str:
    return f"step_{env_steps:09d}" if not pretrain_updates else f"step_{env_steps:09d}_pre{pretrain_updates:07d}"


# --- the policy files ----------------------------------------------------------------------------------------------
# These two functions are the only place that knows how a policy is stored.


def save_policy(slac, directory: Path) -> None:
    """Write the policy as LeRobot pretrained files (`config.json` + `model.safetensors`)."""
    from vt_robosuite.app.policy_io import save_pretrained_policy

    save_pretrained_policy(slac, directory)


def load_policy(directory: Path, device: str = "cpu"):
    """The learning-core module (`SLAC`) stored in a pretrained-policy folder."""
    from vt_robosuite.app.policy_io import load_pretrained_policy

    return load_pretrained_policy(directory, device)


# --- writing --------------------------------------------------------------------------------------------------------


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name != MANIFEST)


def write_manifest(root: Path, meta: dict) -> None:
    entries = {str(p.relative_to(root)): {"bytes": p.stat().st_size, "sha256": _sha256(p)} for p in _files(root)}
    (root / MANIFEST).write_text(json.dumps({"files": entries, "meta": meta}, indent=2, sort_keys=True))


def save_checkpoint(
    run_dir: Path,
    name: str,
    slac,
    trainer_state: dict,
    replay_state: Any,
    keep: int = 2,
    meta: dict | None = None,
    write_hook: Callable[[Path], None] | None = None,
) -> Path:
    """Write one checkpoint atomically and point `latest` at it. Raises CheckpointError; the previous one stays valid.

    `write_hook(tmp_dir)` runs after the payload is written and before the manifest (tests use it to inject faults).
    """
    import torch

    root = Path(run_dir) / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f"{TMP_PREFIX}{name}-{os.getpid()}"
    final = root / name
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        save_policy(slac, tmp / POLICY_DIR)
        torch.save(trainer_state, tmp / TRAINER_STATE)
        if replay_state is not None:
            torch.save(replay_state, tmp / REPLAY)
        if write_hook is not None:
            write_hook(tmp)
        write_manifest(tmp, meta or {})
        for path in _files(tmp) + [tmp / MANIFEST]:
            _fsync_file(path)
        for folder in {p.parent for p in _files(tmp)} | {tmp}:
            _fsync_dir(folder)
        if final.exists():  # re-saving the same step (e.g. a signal right after a periodic save)
            shutil.rmtree(final)
        os.rename(tmp, final)
        _fsync_dir(root)
        _write_latest(root, name)
    except Exception as error:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CheckpointError(f"could not write checkpoint {final}: {error}; the previous checkpoint is kept") from error
    _prune(root, keep, protect=name)
    return final


def _write_latest(root: Path, name: str) -> None:
    tmp = root / f"{LATEST}.tmp"
    with open(tmp, "w") as handle:
        handle.write(name + "\n")
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, root / LATEST)
    _fsync_dir(root)


def _prune(root: Path, keep: int, protect: str) -> None:
    """Keep the newest `keep` complete checkpoints and drop abandoned temp folders of dead writers."""
    complete = sorted(p for p in root.iterdir() if p.is_dir() and (p / MANIFEST).is_file() and not p.name.startswith("."))
    for old in complete[:-keep] if keep > 0 else []:
        if old.name != protect:
            shutil.rmtree(old, ignore_errors=True)
    for stale in root.glob(f"{TMP_PREFIX}*"):
        if not stale.name.endswith(f"-{os.getpid()}"):
            shutil.rmtree(stale, ignore_errors=True)


# --- reading --------------------------------------------------------------------------------------------------------


def find_checkpoint(path: Path) -> Path:
    """The checkpoint folder for `path`: a checkpoint itself, or a run folder (its `latest`)."""
    path = Path(path)
    if (path / MANIFEST).is_file():
        return path
    root = path / CHECKPOINTS
    latest = root / LATEST
    if not latest.is_file():
        if (path / "run.json").is_file():
            raise CheckpointError(f"run folder {path} has no checkpoint yet ({latest} is missing)")
        raise CheckpointError(f"{path} is neither a run folder nor a checkpoint (no run.json, no {MANIFEST})")
    name = latest.read_text().strip()
    checkpoint = root / name
    if not (checkpoint / MANIFEST).is_file():
        raise CheckpointError(f"{latest} points at {checkpoint}, which has no {MANIFEST}")
    return checkpoint


def verify_checkpoint(checkpoint: Path) -> dict:
    """Check every file against the manifest; returns the manifest. Raises CheckpointError naming the bad file."""
    checkpoint = Path(checkpoint)
    manifest_path = checkpoint / MANIFEST
    try:
        manifest = json.loads(manifest_path.read_text())
        files = manifest["files"]
    except FileNotFoundError:
        raise CheckpointError(f"{manifest_path} is missing: {checkpoint} is not a complete checkpoint") from None
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise CheckpointError(f"{manifest_path} is corrupt: {error}") from None
    for relative, expected in files.items():
        path = checkpoint / relative
        if not path.is_file():
            raise CheckpointError(f"checkpoint file {path} is missing (listed in {MANIFEST})")
        size = path.stat().st_size
        if size != expected["bytes"]:
            raise CheckpointError(
                f"checkpoint file {path} is truncated or corrupt: {size} bytes, the manifest says {expected['bytes']}"
            )
        if _sha256(path) != expected["sha256"]:
            raise CheckpointError(f"checkpoint file {path} is corrupt: its sha256 does not match {MANIFEST}")
    return manifest


@dataclass
class LoadedCheckpoint:
    path: Path
    slac: Any
    trainer_state: dict
    replay_state: Any
    manifest: dict


def load_checkpoint(path: Path, device: str = "cpu", with_replay: bool = True) -> LoadedCheckpoint:
    import torch

    checkpoint = find_checkpoint(path)
    manifest = verify_checkpoint(checkpoint)
    slac = load_policy(checkpoint / POLICY_DIR, device)
    # Our own files: they hold numpy RNG states and plain dicts, which the weights_only loader refuses.
    trainer_state = torch.load(checkpoint / TRAINER_STATE, map_location="cpu", weights_only=False)
    replay_state = None
    if with_replay and (checkpoint / REPLAY).is_file():
        replay_state = torch.load(checkpoint / REPLAY, map_location="cpu", weights_only=False)
    return LoadedCheckpoint(checkpoint, slac, trainer_state, replay_state, manifest)
