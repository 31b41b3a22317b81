"""vt-slac train / eval end to end on the numpy ToyReach task with a tiny SLAC (small budgets)."""

from __future__ import annotations

import errno
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tiny_run import SETS, TINY

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.metrics import read_csv

ROOT = Path(__file__).resolve().parents[1]


def train(*args: str) -> int:
    return main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", *args])


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """200 env steps, video off (the video has its own test below)."""
    run_dir = tmp_path_factory.mktemp("runs") / "toy"
    assert train("--out", str(run_dir), "--steps", "200", *SETS, "--set", "video=false") == 0
    return run_dir


def _counters(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())["counters"]


def test_run_folder_layout(short_run):
    names = {p.name for p in short_run.iterdir()}
    assert {"run.json", "metrics.csv", "train_episodes.csv", "curve.png", "baseline.json", "summary.json", "tb",
            "checkpoints"} <= names
    checkpoint = ckpt.find_checkpoint(short_run)
    assert checkpoint.name == "step_000000200"
    assert {"config.json", "model.safetensors"} <= {p.name for p in (checkpoint / "pretrained_model").iterdir()}
    counters = _counters(short_run)
    # 100 random steps, 10 pre-training model updates, then one model + one actor-critic update per env step
    assert (counters["env_steps"], counters["model_updates"], counters["actor_critic_updates"]) == (200, 110, 100)
    rows = read_csv(short_run / "metrics.csv")
    assert [int(r["env_steps"]) for r in rows] == [100, 200]  # every 2 episodes of 50 steps
    assert 0.0 <= float(rows[-1]["eval_success_rate"]) <= 1.0
    assert list((short_run / "tb").iterdir())


def test_random_baseline_benchmark_plays_the_episodes_a_run_measures(short_run, tmp_path):
    """benchmarks/random_baseline.py records a preset's random level per machine: its first episodes are the ones the
    run's baseline played (same evaluation seeds, same action generator; the tiny run plays 2 of cpu-quick's 10), and
    a bad task name is refused naming the valid ones."""
    script = ROOT / "benchmarks" / "random_baseline.py"
    results = tmp_path / "random_baseline.jsonl"
    out = subprocess.run([sys.executable, str(script), "--preset", "cpu-quick", "--tasks", "ToyReach-v0", "--seeds",
                          "0", "--results", str(results)], capture_output=True, text=True, timeout=300, check=True)
    level = json.loads(out.stdout.strip().splitlines()[-1])["ToyReach-v0"]["0"]
    run_baseline = json.loads((short_run / "baseline.json").read_text())
    assert len(level["returns"]) == 10 and level["success_rate"] == level["successes"] / 10
    assert level["returns"][:2] == run_baseline["returns"]
    record = json.loads(results.read_text())
    assert record["figures"]["levels"]["ToyReach-v0"]["0"] == level and record["machine"] and record["mujoco"]

    bad = subprocess.run([sys.executable, str(script), "--tasks", "Nope-v0", "--results", str(results)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Nope-v0" in bad.stderr and "DoorOpen-v0" in bad.stderr


def test_resume_continues_the_same_run(short_run, tmp_path):
    """Resuming 200 -> 300 gives exactly what one uninterrupted 300-step run gives (counters, config, curve)."""
    resumed = tmp_path / "resumed"
    shutil.copytree(short_run, resumed)
    config_before = json.loads((resumed / "run.json").read_text())
    assert train("--resume", str(resumed), "--steps", "300") == 0
    straight = tmp_path / "straight"
    assert train("--out", str(straight), "--steps", "300", *SETS, "--set", "video=false") == 0

    config_after = json.loads((resumed / "run.json").read_text())
    assert config_after["schedule"].pop("total_env_steps") == 300
    config_before["schedule"].pop("total_env_steps")
    assert config_after == config_before
    counters = _counters(resumed)
    assert (counters["env_steps"], counters["model_updates"], counters["actor_critic_updates"]) == (300, 210, 200)
    assert counters["episodes"] == 6 and counters["sessions"] == 2
    drop = ("wall_time_s",)
    rows = [{k: v for k, v in r.items() if k not in drop} for r in read_csv(resumed / "metrics.csv")]
    expected = [{k: v for k, v in r.items() if k not in drop} for r in read_csv(straight / "metrics.csv")]
    assert rows == expected  # same evaluations at the same steps, bit for bit
    weights = [torch.load(p / "checkpoints" / "step_000000300" / "trainer_state.pt", weights_only=False)
               ["optimizers"]["actor"]["state"][0]["exp_avg"] for p in (resumed, straight)]
    assert torch.equal(*weights)


def test_time_checkpoints_land_within_pre_training_and_at_episode_ends_and_resume_the_same_run(short_run, tmp_path,
                                                                                               capsys):
    """checkpoint_every_minutes, made tiny: a checkpoint after every pre-training update and at every episode end
    (ToyReach's are 50 steps), none mid-episode; the saves leave the run as it was (short_run's curve), and a resume
    from the middle of the pre-training gives that curve again."""
    timed = tmp_path / "timed"
    assert train("--out", str(timed), "--steps", "200", *SETS, "--set", "video=false",
                 "--set", "checkpoint_every_steps=100000", "--set", "checkpoint_every_minutes=1e-9",
                 "--set", "keep_checkpoints=100") == 0
    names = sorted(p.name for p in (timed / "checkpoints").iterdir() if p.is_dir())
    within_pretraining = [ckpt.checkpoint_name(100, n) for n in range(1, 10)]
    assert names == sorted([ckpt.checkpoint_name(s) for s in (50, 100, 150, 200)] + within_pretraining)
    out = capsys.readouterr().out
    assert "model pre-training: 1/10 updates (" in out and "model pre-training: 10/10 updates (" in out

    def curve(run_dir):
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in read_csv(run_dir / "metrics.csv")]

    assert curve(timed) == curve(short_run)
    assert train("--resume", str(timed / "checkpoints" / ckpt.checkpoint_name(100, 5)), "--steps", "200") == 0
    assert _counters(timed)["pretrain_updates"] == 10 and _counters(timed)["sessions"] == 2
    assert curve(timed) == curve(short_run)


def test_resume_refuses_conflicting_flags_and_writes_nothing(short_run, capsys):
    before = {p: p.stat().st_mtime_ns for p in short_run.rglob("*") if p.is_file()}
    assert train("--resume", str(short_run), "--encoder", "concat") == 2
    assert "--encoder concat (run has fusion)" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in short_run.rglob("*") if p.is_file()} == before


def test_truncated_checkpoint_is_refused(short_run, tmp_path, capsys):
    broken = tmp_path / "broken"
    shutil.copytree(short_run, broken)
    weights = ckpt.find_checkpoint(broken) / "pretrained_model" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    assert train("--resume", str(broken), "--steps", "300") == 2
    err = capsys.readouterr().err
    assert str(weights) in err and "truncated" in err and "1000 bytes" in err


def test_checkpoint_of_another_encoder_is_refused(short_run, tmp_path, capsys):
    other = tmp_path / "other"
    shutil.copytree(short_run, other)
    config_path = ckpt.find_checkpoint(other) / "pretrained_model" / "config.json"
    config = json.loads(config_path.read_text())
    config["encoder"] = "concat"
    config_path.write_text(json.dumps(config))
    ckpt.write_manifest(config_path.parent.parent, {})  # a consistent manifest: only the content disagrees
    assert train("--resume", str(other), "--steps", "300") == 2
    err = capsys.readouterr().err
    assert f"{config_path.parent / 'model.safetensors'} does not match" in err and "'concat'" in err


def test_eval_prints_a_success_rate_and_writes_json(short_run, tmp_path, capsys):
    summary = tmp_path / "eval.json"
    video = tmp_path / "episode.mp4"
    assert main(["eval", "--policy.path", str(short_run), "--episodes", "3", "--json", str(summary),
                 "--video", str(video)]) == 0
    out = capsys.readouterr().out
    assert "ToyReach-v0" in out and "success rate" in out and "95% CI" in out
    result = json.loads(summary.read_text())
    assert result["episodes"] == 3 and 0 <= result["success_rate"] <= 1
    low, high = result["success_ci95"]
    assert 0 <= low <= result["success_rate"] <= high <= 1
    assert video.stat().st_size > 1000
    import torch

    assert torch.is_grad_enabled(), "vt-slac eval must not switch autograd off for the rest of the process"


def test_eval_refuses_a_summary_path_it_cannot_write_before_any_episode(short_run, capsys, monkeypatch):
    from vt_robosuite.app import rollout

    monkeypatch.setattr(rollout, "run_episode", lambda *a, **k: pytest.fail("an episode ran"))
    assert main(["eval", "--policy.path", str(short_run), "--episodes", "3", "--json", "/proc/x.json"]) == 2
    assert "--json /proc/x.json: cannot write the summary there" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_writes_a_loadable_checkpoint_and_exits_0(tmp_path):
    run_dir = tmp_path / "long"
    command = [sys.executable, "-m", "vt_robosuite.app.cli", "train", "--task", "ToyReach-v0", "--no-progress",
               "--threads", "1", "--out", str(run_dir), "--steps", "100000", *SETS,
               "--set", "checkpoint_every_steps=100000"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    # wait until it is learning (past pre-training, whose end writes the first checkpoint)
    while not (run_dir / "checkpoints" / "latest").exists() and time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()[0]
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    output = process.communicate(timeout=60)[0]
    assert process.returncode == 0, output
    assert "stopped by SIGTERM" in output
    loaded = ckpt.load_checkpoint(run_dir)
    counters = loaded.trainer_state["counters"]
    assert counters["env_steps"] > 100 and counters["pretrain_updates"] == 10
    # every finished episode stored its steps + 1 frames after seq_len - 1 = 3 padding frames; an open one its
    # padding, reset frame and steps so far. The signal can land exactly between two episodes (the next reset is
    # lazy), and then no episode is open.
    open_episode = int(loaded.replay_state["current_step"]) >= 0
    started = counters["episodes"] + open_episode
    assert loaded.replay_state["start_padding"] == 6  # S + W - 2 (seq_len 4, ac_windows_per_sequence 4)
    assert loaded.replay_state["size"] == counters["env_steps"] + started * (1 + 6)


def test_wandb_logs_offline_and_a_resume_continues_the_same_wandb_run(tmp_path, monkeypatch, wandb_service_stopped):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    run_dir = tmp_path / "wb"
    assert train("--out", str(run_dir), "--steps", "100", "--wandb", *SETS, "--set", "video=false") == 0
    assert train("--resume", str(run_dir), "--steps", "150") == 0
    runs = sorted((run_dir / "wandb").glob("offline-run-*"))
    assert len(runs) == 2, runs
    ids = {p.name.split("-", 3)[-1] for p in runs}  # offline-run-<time>-<run id>
    assert len(ids) == 1, f"the resume started another wandb run: {runs}"
    for run in runs:
        (log,) = run.glob("run-*.wandb")
        assert log.stat().st_size > 1000  # the history records of the logged scalars


@pytest.fixture
def wandb_service_stopped():
    """wandb.init starts a wandb-core service that outlives the run and keeps a core busy; a CLI process exits
    and ends it, the test process must stop it itself."""
    yield
    import wandb

    wandb.teardown()


@pytest.mark.slow
def test_kill_9_loses_at_most_one_checkpoint_interval(tmp_path):
    """SIGKILL gives the trainer no chance to save: a resume restarts from the last complete checkpoint, which is
    at most checkpoint_every_steps behind the furthest step the killed run had logged, and finishes the run."""
    run_dir = tmp_path / "killed"
    command = [sys.executable, "-m", "vt_robosuite.app.cli", "train", "--task", "ToyReach-v0", "--no-progress",
               "--threads", "1", "--out", str(run_dir), "--steps", "100000", *SETS, "--set", "video=false"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 180
    checkpoints = run_dir / "checkpoints"
    # past the first two periodic checkpoints (every 100 steps), then kill at an arbitrary moment
    while not (checkpoints / "step_000000300").exists() and time.monotonic() < deadline:
        assert process.poll() is None, "training exited before it was killed"
        time.sleep(0.1)
    time.sleep(0.37)
    process.kill()
    process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL

    logged = max(int(r["env_steps"]) for r in read_csv(run_dir / "train_episodes.csv"))
    loaded = ckpt.load_checkpoint(run_dir)  # the newest *complete* checkpoint, verified against its manifest
    saved = loaded.trainer_state["counters"]["env_steps"]
    assert saved >= 300 and logged - saved <= 100, (saved, logged)

    assert train("--resume", str(run_dir), "--steps", str(saved + 100)) == 0
    counters = _counters(run_dir)
    assert counters["env_steps"] == saved + 100 and counters["sessions"] == 2
    rows = [int(r["env_steps"]) for r in read_csv(run_dir / "train_episodes.csv")]
    assert rows == sorted(rows) and len(rows) == len(set(rows)), "rows past the checkpoint were not dropped"


def test_compare_reports_the_parameters_machine_and_commit_of_an_unfinished_run_from_its_checkpoint(short_run,
                                                                                                    tmp_path):
    from vt_robosuite.app.compare import Cell, collect

    cell = Cell("ToyReach-v0", "fusion", 0)
    shutil.copytree(short_run, tmp_path / cell.name)
    summary = json.loads((tmp_path / cell.name / "summary.json").read_text())
    (tmp_path / cell.name / "summary.json").unlink()  # stopped before its end: no summary yet
    facts = collect(tmp_path, [cell])[cell]["facts"]
    assert facts["finished"] is False and facts["parameters"] == summary["parameters"] > 0
    assert (facts["hardware"], facts["commit"]) == (summary["hardware"], summary["commit"])  # the same process's
    shutil.rmtree(tmp_path / cell.name / "checkpoints")
    facts = collect(tmp_path, [cell])[cell]["facts"]
    assert facts["parameters"] is None and facts["hardware"] is None and facts["commit"] is None


def test_time_budget_ends_the_run_early_but_completely(tmp_path, monkeypatch):
    from vt_robosuite.app import report

    ages = iter(range(0, 10_000, 1))  # one "second" per check: the budget runs out after ~30 env steps
    monkeypatch.setattr(report, "process_age_s", lambda: float(next(ages)))
    run_dir = tmp_path / "budget"
    assert train("--out", str(run_dir), "--steps", "300", *SETS, "--set", "video=false",
                 "--set", "time_budget_s=50") == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["stopped_by_time_budget"] is True and summary["target_env_steps"] == 300
    assert 0 < summary["counters"]["env_steps"] < 100
    assert summary["final_eval"]["env_steps"] == summary["counters"]["env_steps"]  # a final evaluation happened
    assert ckpt.find_checkpoint(run_dir).name == f"step_{summary['counters']['env_steps']:09d}"


# --- reliability: one writer per run folder, clear refusals, no failed save reported as success ----------------------


def test_concurrent_resume_is_refused_naming_the_holder_and_a_crash_releases_the_lock(short_run, tmp_path, capsys):
    """A second `train` on a run folder in use exits 2 naming the holder's pid and host; the kernel drops the
    lock when its holder dies (here: SIGKILL), so no stale lock is left."""
    import socket

    from vt_robosuite.app.run_lock import run_lock

    run_dir = tmp_path / "busy"
    shutil.copytree(short_run, run_dir)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from vt_robosuite.app.run_lock import run_lock\n"
         f"with run_lock({str(run_dir)!r}):\n    print('locked', flush=True); time.sleep(120)"],
        cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        run_json = (run_dir / "run.json").read_bytes()
        assert train("--resume", str(run_dir), "--steps", "300") == 2
        err = capsys.readouterr().err
        assert f"{run_dir} is in use by another vt-slac train (pid {holder.pid} on host {socket.gethostname()}" in err
        assert (run_dir / "run.json").read_bytes() == run_json
        assert ckpt.find_checkpoint(run_dir).name == "step_000000200"
    finally:
        holder.kill()
        holder.wait(timeout=30)
    with run_lock(run_dir, "--resume"):  # free again
        pass


def test_unreadable_trainer_state_with_a_consistent_manifest_is_refused_naming_it(short_run, tmp_path, capsys):
    broken = tmp_path / "garbage"
    shutil.copytree(short_run, broken)
    checkpoint = ckpt.find_checkpoint(broken)
    (checkpoint / "trainer_state.pt").write_bytes(b"not a torch file" * 64)
    meta = json.loads((checkpoint / "manifest.json").read_text())["meta"]
    ckpt.write_manifest(checkpoint, meta)  # the manifest agrees with the garbage
    assert train("--resume", str(broken), "--steps", "300") == 2
    err = capsys.readouterr().err
    assert f"checkpoint file {checkpoint / 'trainer_state.pt'} cannot be read" in err


def test_resume_with_fewer_steps_than_the_run_has_done_is_refused(short_run, capsys):
    before = {p: p.stat().st_mtime_ns for p in short_run.rglob("*") if p.is_file()}
    assert train("--resume", str(short_run), "--steps", "100") == 2
    err = capsys.readouterr().err
    assert "--steps 100: the run is already at 200 env steps" in err
    assert {p: p.stat().st_mtime_ns for p in short_run.rglob("*") if p.is_file()} == before


def test_failed_final_checkpoint_exits_non_zero_naming_the_last_saved_step(short_run, tmp_path, monkeypatch,
                                                                          capsys):
    """A full disk at the end of the run: not reported as done, the OS's words for the failure, the step a resume
    would start from."""
    run_dir = tmp_path / "full"
    shutil.copytree(short_run, run_dir)
    save_policy = ckpt.save_policy

    def disk_full_at_300(slac, directory):
        if "step_000000300" in str(directory):
            raise OSError(errno.ENOSPC)  # as a write would raise it: errno only, no text
        save_policy(slac, directory)

    monkeypatch.setattr(ckpt, "save_policy", disk_full_at_300)
    assert train("--resume", str(run_dir), "--steps", "300") == 1
    captured = capsys.readouterr()
    out = captured.out + captured.err
    assert "No space left on device (ENOSPC)" in out
    assert "the last saved checkpoint is step_000000200 at 200 env steps" in out
    assert "done:" not in out
    assert ckpt.find_checkpoint(run_dir).name == "step_000000200"
    assert _counters(run_dir)["env_steps"] == 200  # summary.json is still the one of the finished 200-step run


@pytest.mark.slow
def test_expert_demos_fill_a_replay_of_their_own_that_a_resume_restores(tmp_path):
    """DoorOpen with --demos expert:2: the demo replay holds every demo step (padding included) apart from the
    online replay, checkpoints carry it, a resume continues with the very same demos instead of new ones."""
    run_dir = tmp_path / "demos"
    door = ["--task", "DoorOpen-v0", "--demos", "expert:2", "--set", "replay_capacity=120",
            "--set", "initial_random_steps=40", "--set", "checkpoint_every_steps=50", "--set", "video=false"]
    sets = [arg for item in TINY if not item.startswith(("initial_random", "checkpoint_every", "replay_capacity"))
            for arg in ("--set", item)]
    base = ["train", "--no-progress", "--threads", "1", *sets]
    assert main([*base, *door, "--out", str(run_dir), "--steps", "60"]) == 0
    first = ckpt.load_checkpoint(run_dir)
    demos = first.trainer_state["demos"]
    assert demos is not None and demos["start_padding"] == 6
    steps = int((demos["episode_step"] >= 6).sum()) - 2  # frames after the padding, less the two reset frames
    assert demos["size"] == demos["capacity"] == steps + 2 * (1 + 6)
    assert first.replay_state["capacity"] == 120  # the online replay, apart
    assert main(["train", "--no-progress", "--threads", "1", "--resume", str(run_dir), "--steps", "100"]) == 0
    resumed = ckpt.load_checkpoint(run_dir).trainer_state["demos"]
    assert all(torch.equal(torch.as_tensor(resumed[k]), torch.as_tensor(demos[k]))
               for k in ("images", "actions", "rewards", "episode_step"))
