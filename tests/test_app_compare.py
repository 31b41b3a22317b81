"""vt-slac compare end to end on the numpy ToyReach task with a tiny SLAC: the grid's figure and table, its committed
results redrawn without training, and its cells on a local Ray instance."""

from __future__ import annotations

import json
import shutil
import time

import pytest
from tiny_run import SETS

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.metrics import read_csv


@pytest.mark.slow
def test_compare_draws_the_grid_plot_and_table(tmp_path):
    out = tmp_path / "grid"
    args = ["compare", "--tasks", "ToyReach-v0", "--encoders", "fusion", "concat", "--seeds", "0", "--steps", "150",
            "--out", str(out), "--jobs", "2", "--threads", "1", *SETS, "--set", "video=false"]
    assert main(args) == 0
    table = (out / "comparison.md").read_text()
    assert "| ToyReach-v0 | fusion | 1 (1) | 150 |" in table and "| ToyReach-v0 | concat | 1 (1) | 150 |" in table
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"
    rows = read_csv(out / "comparison.csv")
    assert [r["encoder"] for r in rows] == ["fusion", "concat"] and all(float(r["parameters"]) > 0 for r in rows)
    # rerunning reuses the finished runs
    started = time.monotonic()
    assert main(args) == 0
    assert time.monotonic() - started < 20


@pytest.mark.slow
def test_compare_keeps_its_results_and_a_fresh_clone_redraws_them_without_training(tmp_path, capsys):
    results = tmp_path / "results"
    grid = ["compare", "--tasks", "ToyReach-v0", "--encoders", "concat", "--seeds", "0", "1", "--steps", "150",
            "--jobs", "2", "--threads", "1", *SETS, "--set", "video=false", "--results", str(results)]
    assert main([*grid, "--out", str(tmp_path / "grid")]) == 0
    facts = json.loads((results / "ToyReach-v0-concat-s1.json").read_text())
    assert (facts["seed"], facts["env_steps"], facts["target_env_steps"], facts["finished"]) == (1, 150, 150, True)
    assert facts["parameters"] > 0 and facts["hardware"] and facts["commit"]
    assert (facts["curriculum"], facts["demos"]) == (True, "none")  # cpu-quick's curriculum, compare's no demos
    assert facts["camera_size"] == 32  # TINY's, not cpu-quick's 64
    assert 0 <= facts["random_success_rate"] <= 1 and facts["occlusion"] == "none"
    evaluations = read_csv(results / "ToyReach-v0-concat-s0.csv")
    assert evaluations == read_csv(tmp_path / "grid" / "ToyReach-v0-concat-s0" / "metrics.csv")
    manifest = json.loads((results / "comparison.manifest.json").read_text())
    assert manifest["cells"] == ["ToyReach-v0-concat-s0", "ToyReach-v0-concat-s1"]
    assert manifest["command"].startswith("vt-slac ") and manifest["torch"] and manifest["machine"]
    table = (results / "comparison.md").read_text()
    assert "| ToyReach-v0-concat-s1 | 150 of 150 | yes |" in (results / "comparison.runs.md").read_text()
    # --draw-only runs nothing, also for a cell that has not started
    assert main([*grid, "--out", str(tmp_path / "grid"), "--draw-only", "--seeds", "0", "1", "2"]) == 0
    assert not (tmp_path / "grid" / "ToyReach-v0-concat-s2").exists()
    err = capsys.readouterr().err  # a row left out is named, not dropped silently
    assert "1 of 3 runs have no evaluations" in err and err.rstrip().endswith("not drawn: ToyReach-v0-concat-s2")
    # a fresh clone: the committed files, no run folders. Nothing trains; the table comes back the same
    shutil.rmtree(tmp_path / "grid")
    (results / "comparison.md").unlink()
    started = time.monotonic()
    assert main([*grid, "--out", str(tmp_path / "fresh")]) == 0
    assert time.monotonic() - started < 20
    assert not (tmp_path / "fresh" / "ToyReach-v0-concat-s0").exists()
    assert (results / "comparison.md").read_text() == table
    # a cell kept unfinished runs again, from the start (its checkpoints went with its run folder)
    facts["finished"] = False
    (results / "ToyReach-v0-concat-s1.json").write_text(json.dumps(facts))
    assert main([*grid, "--out", str(tmp_path / "fresh")]) == 0
    assert (tmp_path / "fresh" / "ToyReach-v0-concat-s1" / "summary.json").is_file()
    assert not (tmp_path / "fresh" / "ToyReach-v0-concat-s0").exists()
    # another drawing of the same cells (here one seed of two) beside the first, in the same folder: its own files
    table = (results / "comparison.md").read_text()
    assert main([*grid, "--out", str(tmp_path / "fresh"), "--seeds", "0", "--name", "seed0"]) == 0
    assert (results / "comparison.md").read_text() == table and "| 2 (2) |" in table
    assert "| 1 (1) |" in (results / "seed0.md").read_text() and read_csv(results / "seed0.csv")
    assert (results / "seed0.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((results / "seed0.manifest.json").read_text())["cells"] == ["ToyReach-v0-concat-s0"]


def test_a_local_ray_start_that_timed_out_is_cleaned_up_and_tried_again():
    """Ray's node registration has a fixed 30 s: a start that ran out (here a stand-in that spawns a process and
    raises Ray's exception) has its processes killed, and the next start is the one kept."""
    import subprocess
    import sys
    from types import SimpleNamespace

    import psutil

    from vt_robosuite.app.ray_grid import start_local_ray

    spawned = []

    def init(**kwargs):
        if not spawned:
            spawned.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]))
            raise Exception("The current node timed out during startup. This could happen because ...")

    def broken_init(**kwargs):
        raise ValueError("another failure")

    start_local_ray(SimpleNamespace(init=init))
    assert len(spawned) == 1 and not psutil.pid_exists(spawned[0].pid)  # killed and reaped, not left running
    with pytest.raises(ValueError, match="another failure"):  # anything else is raised at once
        start_local_ray(SimpleNamespace(init=broken_init))


@pytest.mark.slow
def test_compare_runs_its_cells_on_a_local_ray_instance_and_resumes_a_started_cell(tmp_path):
    """--ray local: each cell is a Ray task (one CPU each) on a Ray instance started for the grid. A cell stopped
    after its first checkpoint (here by the local runner) is resumed from it, a new one starts fresh.

    One Ray start per test: Ray gives a starting node a fixed 30 s to register, which a second start on a machine
    busy with the other test worker once overran."""
    pytest.importorskip("ray")
    out = tmp_path / "grid"
    base = ["compare", "--tasks", "ToyReach-v0", "--encoders", "concat", "--out", str(out), *SETS, "--set",
            "video=false"]
    assert main([*base, "--seeds", "0", "--steps", "100"]) == 0  # seed 0 to its first checkpoint, no Ray
    assert ckpt.find_checkpoint(out / "ToyReach-v0-concat-s0", quiet=True).name.startswith("step_000000100")
    assert main([*base, "--ray", "local", "--seeds", "0", "1", "--steps", "200"]) == 0
    logs = {seed: (out / "logs" / f"ToyReach-v0-concat-s{seed}.log").read_text() for seed in (0, 1)}
    assert logs[0].count("resuming") == 1 and "resuming" not in logs[1], logs  # seed 0 resumed, seed 1 fresh
    rows = read_csv(out / "comparison.csv")
    assert [(r["encoder"], r["seeds"], r["env_steps"]) for r in rows] == [("concat", "2", "200")]


def test_compare_leaves_a_cell_another_process_holds_alone(tmp_path, capsys):
    """A cell folder whose run lock is held (a second compare on the same --out, a vt-slac train by hand) is
    neither cleared nor trained again: it is skipped and named; the other cells run."""
    from vt_robosuite.app.run_lock import run_lock

    out = tmp_path / "grid"
    busy = out / "ToyReach-v0-fusion-s1"
    with run_lock(busy):
        (busy / "run.json").write_text("{}")  # started, no checkpoint yet: what compare used to delete
        args = ["compare", "--tasks", "ToyReach-v0", "--encoders", "fusion", "--seeds", "0", "1", "--steps", "120",
                "--out", str(out), "--jobs", "1", "--threads", "1", *SETS, "--set", "video=false"]
        assert main(args) == 0
        assert (busy / "run.json").read_text() == "{}" and not (busy / "metrics.csv").exists()
    err = capsys.readouterr().err
    assert "skipping ToyReach-v0-fusion-s1: its run folder is in use by pid" in err
    assert (out / "ToyReach-v0-fusion-s0" / "summary.json").is_file()


def test_compare_clears_a_dead_cell_folder_under_its_lock_and_starts_it_again(tmp_path):
    out = tmp_path / "grid"
    dead = out / "ToyReach-v0-fusion-s0"
    dead.mkdir(parents=True)
    (dead / "run.json").write_text("{}")  # a trainer that died before its first checkpoint
    args = ["compare", "--tasks", "ToyReach-v0", "--encoders", "fusion", "--seeds", "0", "--steps", "120",
            "--out", str(out), "--jobs", "1", "--threads", "1", *SETS, "--set", "video=false"]
    assert main(args) == 0
    assert (dead / "summary.json").is_file()
