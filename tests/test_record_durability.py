"""`vt-slac record` loses at most the episode in progress: after a kill -9, a SIGTERM or a full disk the dataset
loads with every episode finished before it, `--resume` continues it, and two recordings never share a folder.
Real processes, a short DoorOpen episode at 32 px."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def _command(root: Path, episodes: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "vt_robosuite.app.cli", "record", "--task", "DoorOpen-v0", "--episodes",
            str(episodes), "--episode-length", "8", "--camera-size", "32", "--repo-id", "local/demos", "--root",
            str(root), "--no-progress", *extra]


def _start(command: list[str], logs: Path) -> subprocess.Popen:
    """The recording in the background, its output to files (a pipe nobody reads fills up with the video encoder's
    log and blocks the recorder)."""
    return subprocess.Popen(command, stdout=open(logs / "out.txt", "w"), stderr=open(logs / "err.txt", "w"),
                            text=True)


def _episodes_on_disk(root: Path) -> int:
    try:
        return int(json.loads((root / "meta" / "info.json").read_text())["total_episodes"])
    except (OSError, ValueError, KeyError):
        return 0


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("local/demos", root=root, video_backend="pyav")
    dataset[len(dataset) - 1]  # the last frame decodes, its video included
    return dataset


def _wait_for_episodes(process, root: Path, count: int, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while _episodes_on_disk(root) < count:
        assert process.poll() is None, "the recording ended early"
        assert time.monotonic() < deadline, "the recording did not get that far"
        time.sleep(0.05)


def test_kill_9_keeps_the_finished_episodes_and_resume_completes_the_recording(tmp_path):
    root = tmp_path / "demos"
    process = _start(_command(root, 40), tmp_path)
    _wait_for_episodes(process, root, 3)
    time.sleep(0.3)  # somewhere inside a later episode, or writing it
    process.kill()
    process.wait(timeout=60)
    from vt_robosuite.app.record import roll_back_unfinished_episode

    roll_back_unfinished_episode(root)  # what --resume and --demos do first: a no-op unless killed mid-write
    kept = _load(root).num_episodes
    assert kept >= 3
    done = subprocess.run(_command(root, kept + 2, "--resume"), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    dataset = _load(root)
    assert dataset.num_episodes == kept + 2
    assert sorted(set(dataset.hf_dataset.with_format(None)["episode_index"])) == list(range(kept + 2))


def test_sigterm_drops_the_episode_in_progress_and_exits_0(tmp_path):
    root = tmp_path / "demos"
    process = _start(_command(root, 40), tmp_path)
    _wait_for_episodes(process, root, 2)
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=120)
    out, err = (tmp_path / "out.txt").read_text(), (tmp_path / "err.txt").read_text()
    assert process.returncode == 0, err[-2000:]
    kept = _load(root).num_episodes
    assert kept >= 2 and f"stopped by SIGTERM: the dataset in {root} keeps {kept} complete episodes" in out
    assert "Traceback" not in err


def test_a_second_recording_into_the_same_folder_is_refused(tmp_path):
    root = tmp_path / "demos"
    first = _start(_command(root, 400), tmp_path)
    _wait_for_episodes(first, root, 1)
    for extra in ((), ("--overwrite",), ("--resume",)):
        second = subprocess.run(_command(root, 2, *extra), capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and "is being recorded by another vt-slac record (pid" in second.stderr, extra
    first.send_signal(signal.SIGTERM)
    assert first.wait(timeout=120) == 0
    assert _load(root).num_episodes >= 1


def test_a_full_disk_keeps_the_episodes_before_it(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        root = mount / "demos"
        done = subprocess.run(_command(root, 200), capture_output=True, text=True, timeout=600)
        assert done.returncode == 2, done.stderr[-2000:]
        assert "No space left on device" in done.stderr and "the dataset keeps its first" in done.stderr
        assert not (root / ".episode-journal").exists()
        assert _load(root).num_episodes >= 1
    finally:
        subprocess.run(["umount", str(mount)], check=False)
