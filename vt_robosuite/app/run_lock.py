"""One `vt-slac train` per run folder: an exclusive `fcntl.flock` on `<run>/.lock`, held for the whole run.

The kernel drops a flock when its file is closed, which includes the process dying (crash, `kill -9`), so a lock
never outlives its holder and there is nothing stale to clean up. The file stays; what it says (pid, host, start
time of the holder) is only read to name the holder in the error a second process gets. A lock on a network file
system is only as good as that file system's flock.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Iterator

from vt_robosuite.app.checkpoint import describe_os_error
from vt_robosuite.app.tasks import UsageError

LOCK_FILE = ".lock"


class RunFolderBusy(UsageError):
    """Another process holds the run folder's lock."""


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode())
        return f"pid {info['pid']} on host {info['host']}, started {info['started']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not yet written its pid"  # it took the lock a moment ago


@contextlib.contextmanager
def run_lock(run_dir: Path, flag: str = "--out") -> Iterator[Path]:
    """Create `run_dir` if needed and hold its lock inside the block. `flag` names the option that gave the folder.

    Raises RunFolderBusy naming the holder, or UsageError when the folder cannot be written (read-only, ...)."""
    run_dir = Path(run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"{flag} {run_dir}: cannot write the run folder: {describe_os_error(error)}") from None
    with file_lock(run_dir / LOCK_FILE, f"{flag} {run_dir}",
                   lambda holder: f"{run_dir} is in use by another vt-slac train ({holder}); wait for it to finish "
                                  "or stop it, then try again"):
        yield run_dir


@contextlib.contextmanager
def file_lock(lock_file: Path, what: str, busy_message) -> Iterator[None]:
    """Hold an exclusive flock on `lock_file` (created if need be) inside the block; `busy_message(holder)` is the
    RunFolderBusy text when another process holds it. `what` names the folder in a write error."""
    try:
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
        raise UsageError(f"{what}: cannot write the folder: {describe_os_error(error)}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderBusy(busy_message(_holder(fd))) from None
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %z")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def lock_holder(run_dir: Path) -> str | None:
    """Who holds `run_dir`'s lock right now (as `RunFolderBusy` names them), or None when nobody does (or the
    folder has no lock file). A probe: the lock is taken and released at once when free."""
    try:
        fd = os.open(Path(run_dir) / LOCK_FILE, os.O_RDWR)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return _holder(fd)
    finally:
        os.close(fd)
    return None
