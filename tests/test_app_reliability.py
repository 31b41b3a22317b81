"""What the app refuses before it writes or deletes anything: bad repo ids, `record --overwrite` of a folder that is
not a LeRobotDataset, checkpoint pointers out of the run folder, a read-only run folder; and which checkpoint a
run folder resolves to when its `latest` is missing or names an incomplete one. No training here (see
tests/test_app_training.py for the run-folder lock and the failed final checkpoint)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from test_app_units import _save, fake_policy_io  # noqa: F401 - the fixture

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.tasks import UsageError

BAD_REPO_IDS = ("noslash", "bad id/with spaces!", "../../somewhere/escape", "a/b/c", "alice/..", "/abs/x")
# the quickest valid recording: DoorOpen has an expert; two steps at a small camera
RECORD = ["record", "--task", "DoorOpen-v0", "--episodes", "1", "--episode-length", "2", "--camera-size", "32",
          "--no-progress"]


def test_repo_ids_are_checked_by_huggingface_hubs_rules_plus_a_namespace():
    from vt_robosuite.app.repo_ids import check_repo_id

    assert check_repo_id("alice/vt-slac_door.v2") == "alice/vt-slac_door.v2"
    for bad in BAD_REPO_IDS:
        with pytest.raises(UsageError, match="not a Hub repo id of the form USER/NAME"):
            check_repo_id(bad)


@pytest.fixture
def lerobot_home(tmp_path, monkeypatch) -> Path:
    """LeRobot's dataset home (where `record` writes without --root) inside tmp_path."""
    home = tmp_path / "cache" / "lerobot"  # `../../somewhere/escape` would land in tmp_path/somewhere
    monkeypatch.setattr("lerobot.utils.constants.HF_LEROBOT_HOME", home)
    return home


@pytest.mark.parametrize("repo_id", BAD_REPO_IDS[:3])
def test_record_refuses_a_bad_repo_id_before_writing_anything(repo_id, lerobot_home, tmp_path, capsys):
    assert main([*RECORD, "--repo-id", repo_id]) == 2
    assert f"--repo-id {repo_id!r}: not a Hub repo id" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_push_and_eval_refuse_a_bad_repo_id(capsys):
    assert main(["push", "--policy.path", "nowhere", "--repo-id", "../../x"]) == 2
    assert "--repo-id '../../x': not a Hub repo id" in capsys.readouterr().err
    assert main(["eval", "--policy.path", "some user/bad!!"]) == 2
    err = capsys.readouterr().err
    assert "--policy.path 'some user/bad!!': no such local folder, and not a Hub repo id" in err
    assert "Traceback" not in err


def test_record_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    assert main([*RECORD, "--repo-id", "local/x", "--root", str(folder), "--overwrite"]) == 2
    assert "is not a LeRobotDataset folder" in capsys.readouterr().err
    assert [p.name for p in folder.iterdir()] == ["notes.txt"] and (folder / "notes.txt").read_text() == "keep me"


@pytest.fixture
def dataset_folder(tmp_path) -> Path:
    from test_hub_dataset import make_dataset

    root = tmp_path / "dataset"
    make_dataset(root, episodes=1, frames=2)
    return root


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("bad", [["--task", "ToyReach-v0"],  # no expert
                                 ["--task", "ToyReach-v0", "--policy", "/nonexistent"],
                                 ["--task", "Nope-v0"], ["--episodes", "0"]])
def test_record_overwrite_checks_every_argument_before_deleting(bad, dataset_folder, capsys):
    before = _tree(dataset_folder)
    args = [*RECORD, "--repo-id", "local/x", "--root", str(dataset_folder), "--overwrite"]
    for flag, value in zip(bad[::2], bad[1::2]):
        index = args.index(flag) if flag in args else None
        if index is None:
            args += [flag, value]
        else:
            args[index + 1] = value
    assert main(args) == 2
    assert "vt-slac record: error:" in capsys.readouterr().err
    assert _tree(dataset_folder) == before


def test_record_overwrite_replaces_a_dataset(dataset_folder):
    assert main([*RECORD, "--repo-id", "local/x", "--root", str(dataset_folder), "--overwrite"]) == 0
    info = json.loads((dataset_folder / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_frames"] == 2
    assert "observation.images.taskview" in info["features"]  # the new recording, not the old dataset


# --- which checkpoint a run folder resolves to --------------------------------------------------------------------


def _three_checkpoints(run_dir: Path) -> Path:
    for step in (1, 2, 3):
        _save(run_dir, ckpt.checkpoint_name(step), float(step), keep=3, meta={"env_steps": step})
    return run_dir / ckpt.CHECKPOINTS


@pytest.mark.parametrize("pointer", ["../../../etc", "/etc", "..", ".", "step_000000003/../../x"])
def test_latest_pointing_out_of_the_checkpoints_folder_is_refused(pointer, tmp_path, fake_policy_io, capsys):  # noqa: F811
    root = _three_checkpoints(tmp_path)
    (root / ckpt.LATEST).write_text(pointer + "\n")
    with pytest.raises(ckpt.CheckpointError, match="not a folder inside .*refusing to follow it"):
        ckpt.find_checkpoint(tmp_path)
    (tmp_path / "run.json").write_text("{}")
    assert main(["eval", "--policy.path", str(tmp_path)]) == 2
    assert "refusing to follow it" in capsys.readouterr().err


def test_a_checkpoint_symlinked_out_of_the_run_folder_is_refused(tmp_path, fake_policy_io):  # noqa: F811
    root = _three_checkpoints(tmp_path / "run")
    outside = tmp_path / "elsewhere"
    shutil.copytree(root / "step_000000003", outside)
    os.symlink(outside, root / "step_000000009")
    (root / ckpt.LATEST).write_text("step_000000009\n")
    with pytest.raises(ckpt.CheckpointError, match="refusing to follow it"):
        ckpt.find_checkpoint(tmp_path / "run")
    (root / ckpt.LATEST).unlink()  # and the fallback ignores it
    assert ckpt.find_checkpoint(tmp_path / "run").name == "step_000000003"


def test_missing_latest_falls_back_to_the_newest_complete_checkpoint(tmp_path, fake_policy_io, capsys):  # noqa: F811
    root = _three_checkpoints(tmp_path)
    (root / ckpt.LATEST).unlink()
    assert ckpt.find_checkpoint(tmp_path).name == "step_000000003"
    assert f"{root / ckpt.LATEST} is missing; using the newest complete checkpoint, step_000000003" in \
        capsys.readouterr().err


@pytest.mark.parametrize("damage", ["deleted", "not json", "no file list"])
def test_a_newest_checkpoint_without_a_readable_manifest_is_skipped(damage, tmp_path, fake_policy_io, capsys):  # noqa: F811
    root = _three_checkpoints(tmp_path)
    manifest = root / "step_000000003" / ckpt.MANIFEST
    if damage == "deleted":
        manifest.unlink()
    else:
        manifest.write_text("{truncated" if damage == "not json" else json.dumps({"meta": {}}))
    for latest in ("step_000000003", None):  # `latest` names the broken one, or is missing
        if latest is None:
            (root / ckpt.LATEST).unlink()
        else:
            (root / ckpt.LATEST).write_text(latest)
        assert ckpt.find_checkpoint(tmp_path).name == "step_000000002"
        err = capsys.readouterr().err
        assert "step_000000002" in err and ("names step_000000003, which is not a complete checkpoint" in err
                                             or f"skipping {root / 'step_000000003'}" in err)
    ckpt.verify_checkpoint(root / "step_000000002")


def test_the_end_of_pre_training_counts_as_newer_than_its_middle(tmp_path, fake_policy_io):  # noqa: F811
    """Pre-training that began at step 100 saves `step_000000100_pre0000005` on a signal, then its end under the
    plain `step_000000100` again: the manifest's update count orders them, not the name."""
    _save(tmp_path, ckpt.checkpoint_name(100, 5), 100.0, keep=3, meta={"env_steps": 100, "pretrain_updates": 5})
    _save(tmp_path, ckpt.checkpoint_name(100), 100.0, keep=3, meta={"env_steps": 100, "pretrain_updates": 10})
    (tmp_path / ckpt.CHECKPOINTS / ckpt.LATEST).unlink()
    assert ckpt.find_checkpoint(tmp_path).name == "step_000000100"
    _save(tmp_path, ckpt.checkpoint_name(200), 200.0, keep=1, meta={"env_steps": 200, "pretrain_updates": 10})
    assert sorted(p.name for p in (tmp_path / ckpt.CHECKPOINTS).iterdir()) == ["latest", "step_000000200"]


# --- writing where it cannot ----------------------------------------------------------------------------------------


def test_read_only_run_folder_is_a_usage_error(tmp_path, monkeypatch, capsys):
    """As root a chmod does not stop a write, so the read-only file system is simulated where it would first
    refuse: creating the run folder."""
    read_only = tmp_path / "ro"
    mkdir = Path.mkdir

    def refuse(self, *args, **kwargs):
        if str(self).startswith(str(read_only)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["train", "--task", "ToyReach-v0", "--no-progress", "--out", str(read_only / "run")]) == 2
    err = capsys.readouterr().err
    assert f"--out {read_only / 'run'}: cannot write the run folder: Read-only file system (EROFS)" in err


def test_mp4_without_an_h264_encoder_is_still_an_mp4(tmp_path, monkeypatch, capsys):
    """Where PyAV's FFmpeg has no H.264 encoder, `--video v.mp4` writes v.mp4 with FFmpeg's own MPEG-4 encoder
    and says so, not a v.gif next to it."""
    import av
    import imageio.v3 as iio

    from vt_robosuite.app.video import write_video

    imwrite = iio.imwrite

    def no_h264(path, frames, **kwargs):
        if kwargs.get("codec") in ("libx264", "h264", "libopenh264"):
            raise ValueError(f"unknown encoder {kwargs['codec']}")
        return imwrite(path, frames, **kwargs)

    monkeypatch.setattr(iio, "imwrite", no_h264)
    frames = np.random.default_rng(0).integers(0, 255, (6, 32, 48, 3), dtype=np.uint8)
    written = write_video(frames, tmp_path / "v.mp4", fps=20)
    assert written == tmp_path / "v.mp4" and sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    with av.open(str(written)) as container:
        assert container.streams.video[0].codec_context.name == "mpeg4"
        assert sum(1 for _ in container.decode(video=0)) == 6
    assert f"wrote {written} with mpeg4" in capsys.readouterr().out


def test_checkpoint_writes_report_the_os_error_not_torchs_text(tmp_path):
    """torch.save into a full disk raises torch's internal assertion; through a Python file it is the OSError."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    with pytest.raises(OSError) as error:
        ckpt._torch_save({"x": torch.zeros(100_000)}, Path("/dev/full"))
    assert ckpt.describe_os_error(error.value) == "No space left on device (ENOSPC)"


@pytest.mark.parametrize("stage", ["written", "moved aside", "renamed in", "latest"])
def test_a_kill_at_any_stage_of_a_re_save_leaves_a_complete_checkpoint(stage, tmp_path, fake_policy_io):  # noqa: F811
    """Re-saving a step (the end of pre-training at the step its collection ended, a signal right after a
    periodic save): the writing process is SIGKILLed after each step of the commit; the run folder still resolves
    to a complete, verified checkpoint, the old one or the new one, and the next save tidies up."""
    import signal

    name = ckpt.checkpoint_name(100)
    _save(tmp_path, ckpt.checkpoint_name(50), 50.0)
    _save(tmp_path, name, 100.0)
    pid = os.fork()
    if pid == 0:  # the writer: re-save the step, die at the stage
        def die(at):
            if at == stage:
                os.kill(os.getpid(), signal.SIGKILL)
        try:
            _save(tmp_path, name, 101.0, stage_hook=die)
        finally:
            os._exit(3)  # not reached when the kill lands
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    found = ckpt.find_checkpoint(tmp_path, quiet=True)
    ckpt.verify_checkpoint(found)
    from safetensors.torch import load_file

    weight = float(load_file(str(found / ckpt.POLICY_DIR / "model.safetensors"))["linear.weight"][0, 0])
    assert weight == (100.0 if stage in ("written", "moved aside") else 101.0), (stage, found.name)
    _save(tmp_path, ckpt.checkpoint_name(150), 150.0)  # the next save leaves only whole checkpoints
    root = tmp_path / ckpt.CHECKPOINTS
    assert sorted(p.name for p in root.iterdir()) == ["latest", name, "step_000000150"]
    ckpt.verify_checkpoint(root / name)


def _tiny_train(*args: str) -> list[str]:
    from tiny_run import SETS

    return [sys.executable, "-m", "vt_robosuite.app.cli", "train", "--task", "ToyReach-v0", "--no-progress",
            "--threads", "1", *SETS, "--set", "video=false", *args]


def test_a_run_that_fails_before_its_first_checkpoint_leaves_a_folder_the_same_out_starts_again(tmp_path, capsys):
    """A failure after run.json is written and before any checkpoint (here a replay too large for the machine)
    clears what the run wrote, so the same --out works again; what the folder held before stays."""
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "notes.txt").write_text("mine")
    with pytest.raises(MemoryError):
        main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--out", str(run_dir),
              "--set", "replay_capacity=1000000000000"])
    assert "cleared what it wrote" in capsys.readouterr().err
    assert sorted(p.name for p in run_dir.iterdir()) == [".lock", "notes.txt"]
    from tiny_run import SETS

    assert main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--out", str(run_dir),
                 "--steps", "110", *SETS, "--set", "video=false"]) == 0


def test_sigterm_during_set_up_stops_cleanly_and_leaves_no_dead_folder(tmp_path):
    """SIGTERM while the command is still importing and building its envs: a line saying so, exit 143, and no
    run.json left that --out would refuse and --resume could not take."""
    import signal
    import subprocess
    import time

    run_dir = tmp_path / "run"
    process = subprocess.Popen(_tiny_train("--out", str(run_dir)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    deadline = time.monotonic() + 120
    while not (run_dir / "run.json").exists() and time.monotonic() < deadline:  # set-up has begun
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    if process.returncode == 0:  # the trainer's own handler was in place already: it saved a checkpoint
        ckpt.find_checkpoint(run_dir)
        return
    assert process.returncode == 143, err
    assert "stopped by SIGTERM during set-up" in err
    assert not (run_dir / "run.json").exists()
