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

`find_checkpoint` is the one place that picks the checkpoint of a run: the one `latest` names, which must be a
folder inside `checkpoints/`; when `latest` is missing, or names a folder without a readable manifest, the newest
complete checkpoint instead, with a warning.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import sys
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
# a re-saved step's previous folder, moved aside while the new one is renamed in (see save_checkpoint)
ASIDE_PREFIX = ".replaced-"
_NAME = re.compile(r"step_(\d{9})(?:_pre(\d{7}))?")
_ASIDE = re.compile(re.escape(ASIDE_PREFIX) + r"(step_\d{9}(?:_pre\d{7})?)-\d+")


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated, corrupt, or does not match the run; the message names the file."""


def checkpoint_name(env_steps: int, pretrain_updates: int = 0) -> str:
    return f"step_{env_steps:09d}" if not pretrain_updates else f"step_{env_steps:09d}_pre{pretrain_updates:07d}"


def describe_os_error(error: BaseException) -> str:
    """The OS's own words for the OSError behind `error` ("No space left on device (ENOSPC)"), else `str(error)`.

    torch and other writers wrap a failed write in their own internal text; the user needs the strerror."""
    seen = set()
    cause: BaseException | None = error
    while cause is not None and id(cause) not in seen:
        seen.add(id(cause))
        # OSError(errno.ENOSPC), with the code as its only argument, leaves .errno unset
        code = cause.errno if isinstance(cause, OSError) else None
        if isinstance(cause, OSError) and code is None and len(cause.args) == 1 and isinstance(cause.args[0], int):
            code = cause.args[0]
        if code in errno.errorcode:
            where = f": {cause.filename}" if cause.filename else ""
            return f"{os.strerror(code)} ({errno.errorcode[code]}){where}"
        cause = cause.__cause__ or cause.__context__
    return str(error)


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
    stage_hook: Callable[[str], None] | None = None,
) -> Path:
    """Write one checkpoint atomically and point `latest` at it. Raises CheckpointError; the previous one stays valid.

    The payload goes to a temporary folder, then is renamed into place. Re-saving a step whose folder exists
    (the end of model pre-training at the step its collection ended, a signal right after a periodic save) moves the
    old folder aside first, renames the new one in, points `latest` at it and only then deletes the old one: a kill
    between any two of these leaves a complete checkpoint that `find_checkpoint` finds (the aside one included).

    `write_hook(tmp_dir)` runs after the payload is written and before the manifest, `stage_hook(stage)` after each
    step of the commit ("written", "moved aside", "renamed in", "latest"): tests inject faults and kills there.
    """
    stage = stage_hook or (lambda name: None)
    root = Path(run_dir) / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f"{TMP_PREFIX}{name}-{os.getpid()}"
    final = root / name
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        save_policy(slac, tmp / POLICY_DIR)
        _torch_save(trainer_state, tmp / TRAINER_STATE)
        if replay_state is not None:
            _torch_save(replay_state, tmp / REPLAY)
        if write_hook is not None:
            write_hook(tmp)
        write_manifest(tmp, meta or {})
        for path in _files(tmp) + [tmp / MANIFEST]:
            _fsync_file(path)
        for folder in {p.parent for p in _files(tmp)} | {tmp}:
            _fsync_dir(folder)
        stage("written")
        aside = None
        if final.exists():  # re-saving the same step: the old folder stays whole until the new one is in
            aside = root / f"{ASIDE_PREFIX}{name}-{os.getpid()}"
            shutil.rmtree(aside, ignore_errors=True)
            os.rename(final, aside)
            _fsync_dir(root)
            stage("moved aside")
        try:
            os.rename(tmp, final)
        except OSError:
            if aside is not None:
                os.rename(aside, final)
            raise
        _fsync_dir(root)
        stage("renamed in")
        _write_latest(root, name)
        stage("latest")
    except Exception as error:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CheckpointError(f"could not write checkpoint {final}: {describe_os_error(error)}; the previous "
                              "checkpoint is kept") from error
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)
    _prune(root, keep, protect=name)
    return final


def _torch_save(value: Any, path: Path) -> None:
    """torch.save through a Python file: a failed write then raises the OSError itself (ENOSPC, EIO, ...), where
    torch's own file writer reports only an internal assertion."""
    import torch

    with open(path, "wb") as handle:
        torch.save(value, handle)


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
    for aside in root.glob(f"{ASIDE_PREFIX}*"):  # a killed re-save's old folder: back under its name, or gone
        match = _ASIDE.fullmatch(aside.name)
        if match is not None and not (root / match[1]).exists() and manifest_meta(aside) is not None:
            os.rename(aside, root / match[1])
        else:
            shutil.rmtree(aside, ignore_errors=True)
    complete = [path for path, meta in _checkpoints_newest_first(root) if meta is not None]
    for old in complete[keep:] if keep > 0 else []:
        if old.name != protect:
            shutil.rmtree(old, ignore_errors=True)
    for stale in root.glob(f"{TMP_PREFIX}*"):
        if not stale.name.endswith(f"-{os.getpid()}"):
            shutil.rmtree(stale, ignore_errors=True)


# --- reading --------------------------------------------------------------------------------------------------------


def _warn(message: str) -> None:
    print(f"vt-slac: warning: {message}", file=sys.stderr, flush=True)


def manifest_meta(checkpoint: Path) -> dict | None:
    """The `meta` of a checkpoint's manifest (env_steps, reason, ...), or None when the manifest is missing or not
    readable, i.e. when the folder is not a complete checkpoint. Files are not verified here."""
    try:
        manifest = json.loads((Path(checkpoint) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        return None
    meta = manifest.get("meta")
    return meta if isinstance(meta, dict) else {}


def _checkpoints_newest_first(root: Path) -> list[tuple[Path, dict | None]]:
    """The checkpoint folders in `root` (`step_*` inside it, symlinks out of it ignored) with their manifest meta
    (None: incomplete), newest first: by env steps, then model pre-training updates. The meta's count wins over the
    name's, since the end of pre-training is saved under the plain name of the step where pre-training began."""
    found = []
    for path in root.iterdir() if root.is_dir() else ():
        aside = _ASIDE.fullmatch(path.name)  # a re-save killed before it renamed the new folder in: the old one
        match = _NAME.fullmatch(aside[1] if aside else path.name)
        if match is None or not path.is_dir() or not _inside(root, path):
            continue
        meta = manifest_meta(path)
        pretrain = (meta or {}).get("pretrain_updates")
        pretrain = pretrain if isinstance(pretrain, int) else int(match[2] or 0)
        # at the same step the folder under its own name is newer than one moved aside
        found.append(((int(match[1]), pretrain, aside is None, path.name), path, meta))
    return [(path, meta) for _, path, meta in sorted(found, key=lambda item: item[0], reverse=True)]


def _inside(root: Path, path: Path) -> bool:
    return path.resolve().parent == root.resolve()


def _named_by_latest(root: Path) -> Path | None:
    """The folder `latest` names; None when there is no `latest`. A name that leads out of `root` is refused."""
    latest = root / LATEST
    if not latest.exists():
        return None
    try:
        name = latest.read_text().strip()
    except (OSError, UnicodeDecodeError) as error:
        raise CheckpointError(f"{latest} is not readable ({describe_os_error(error)}); delete it to use the newest "
                              "complete checkpoint") from None
    if not name or name in (".", "..") or "/" in name or os.sep in name or not _inside(root, root / name):
        raise CheckpointError(f"{latest} names {name!r}, which is not a folder inside {root}; refusing to follow "
                              f"it (delete {latest} to use the newest complete checkpoint)")
    return root / name


def find_checkpoint(path: Path, quiet: bool = False) -> Path:
    """The checkpoint folder for `path`: a checkpoint itself, or a run folder's (see the module docstring).

    A `latest` that is missing or names an incomplete checkpoint is reported on stderr unless `quiet`."""
    path = Path(path)
    warn = (lambda message: None) if quiet else _warn
    if (path / MANIFEST).is_file():
        return path
    root = path / CHECKPOINTS
    if not root.is_dir() and not (path / "run.json").is_file():
        raise CheckpointError(f"{path} is neither a run folder nor a checkpoint (no run.json, no {MANIFEST})")
    named = _named_by_latest(root)
    if named is not None and manifest_meta(named) is not None:
        return named
    for candidate, meta in _checkpoints_newest_first(root):
        if meta is None:
            warn(f"skipping {candidate}: its {MANIFEST} is missing or unreadable (an incomplete checkpoint)")
            continue
        if named is None:
            warn(f"{root / LATEST} is missing; using the newest complete checkpoint, {candidate.name}")
        else:
            warn(f"{root / LATEST} names {named.name}, which is not a complete checkpoint (no readable "
                 f"{MANIFEST}); using the newest complete one, {candidate.name}")
        return candidate
    raise CheckpointError(f"run folder {path} has no complete checkpoint yet (none in {root} has a readable "
                          f"{MANIFEST})")


def describe_last_saved(run_dir: Path) -> str:
    """What a resume of ``run_dir`` would start from, in words (for the message after a failed save)."""
    try:
        checkpoint = find_checkpoint(run_dir, quiet=True)
    except CheckpointError:
        return "no checkpoint of this run was saved"
    steps = (manifest_meta(checkpoint) or {}).get("env_steps", "?")
    return f"the last saved checkpoint is {checkpoint.name} at {steps} env steps ({checkpoint})"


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


TRAINER_STATE_KEYS = ("task", "encoder", "counters", "baseline", "last_eval", "optimizers", "rng")


def load_checkpoint(path: Path, device: str = "cpu", with_replay: bool = True) -> LoadedCheckpoint:
    checkpoint = find_checkpoint(path)
    manifest = verify_checkpoint(checkpoint)
    slac = load_policy(checkpoint / POLICY_DIR, device)
    trainer_state = _torch_load(checkpoint / TRAINER_STATE)
    missing = ([key for key in TRAINER_STATE_KEYS if key not in trainer_state] if isinstance(trainer_state, dict)
               else list(TRAINER_STATE_KEYS))
    if missing or not isinstance(trainer_state.get("counters"), dict):
        raise CheckpointError(f"checkpoint file {checkpoint / TRAINER_STATE} is not a vt-slac trainer state "
                              f"(missing {', '.join(missing) or 'counters'})")
    replay_state = None
    if with_replay and (checkpoint / REPLAY).is_file():
        replay_state = _torch_load(checkpoint / REPLAY)
    return LoadedCheckpoint(checkpoint, slac, trainer_state, replay_state, manifest)


def _torch_load(path: Path) -> Any:
    """One of our own torch files. They hold numpy RNG states and plain dicts, which the weights_only loader
    refuses. A file that matches its manifest but does not unpickle (written by something else) names itself."""
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:  # UnpicklingError, RuntimeError (not a zip), EOFError, ... depending on the bytes
        first = (str(error).splitlines() or [""])[0][:300]
        raise CheckpointError(f"checkpoint file {path} cannot be read: {type(error).__name__}: {first}") from None
