"""vt-slac building blocks without training: config and flags, checkpoints, statistics, figures, video, tables."""

from __future__ import annotations

import errno
import json

import numpy as np
import pytest
import torch

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.run_config import build_run_config, check_resume_flags, read_run_config, write_run_config
from vt_robosuite.app.stats import wilson_interval
from vt_robosuite.app.tasks import UsageError


def test_wilson_interval_known_values():
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-3) and high == pytest.approx(0.7634, abs=1e-3)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(0, 20)[1] == pytest.approx(0.1611, abs=1e-3)
    assert wilson_interval(20, 20)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_cpu_model_names_the_bf16_instructions_and_the_generation(tmp_path):
    from vt_robosuite.app.report import cpu_model

    def cpuinfo(flags: str, generation: str = "cpu family\t: 26\nmodel\t\t: 2\n") -> str:
        path = tmp_path / "cpuinfo"
        path.write_text(f"processor\t: 0\n{generation}model name\t: AMD EPYC\nflags\t\t: {flags}\n")
        return str(path)

    assert cpu_model(cpuinfo("fpu avx2 avx512f avx512_bf16")) == "AMD EPYC (AVX-512 BF16, family 26 model 2)"
    assert cpu_model(cpuinfo("fpu avx2 avx512f", "cpu family\t: 25\nmodel\t\t: 17\n")) == (
        "AMD EPYC (AVX-512, no BF16, family 25 model 17)")
    assert cpu_model(cpuinfo("fpu sse2", "")) == "AMD EPYC"


@pytest.mark.parametrize("flag, value, listed", [
    ("--task", "Nope-v0", "DoorOpen-v0"), ("--encoder", "resnet", "concat"), ("--preset", "huge", "cpu-quick")])
def test_unknown_names_list_the_valid_ones(flag, value, listed, capsys, tmp_path):
    assert main(["train", flag, value, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert value in err and listed in err
    assert not (tmp_path / "run").exists()


def test_unavailable_device_and_missing_wandb_are_usage_errors(capsys, tmp_path, monkeypatch):
    import importlib.util

    import torch

    assert main(["train", "--device", "tpu", "--out", str(tmp_path / "run")]) == 2
    assert "expected cpu, cuda or cuda:N" in capsys.readouterr().err
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert main(["train", "--device", "cuda", "--out", str(tmp_path / "run")]) == 2
    assert "CUDA is not available" in capsys.readouterr().err
    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real_find_spec(name, *a))
    assert main(["train", "--wandb", "--out", str(tmp_path / "run")]) == 2
    assert "wandb is not installed" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_every_encoder_builds_under_every_preset_and_bad_core_fields_are_usage_errors(capsys, tmp_path):
    from vt_slac import SlacConfig

    for preset in ("cpu-quick", "cpu-learn", "paper"):
        for encoder in ("fusion", "vtt", "poe", "concat"):
            config = build_run_config("DoorOpen-v0", encoder, 0, preset, "cpu")
            SlacConfig.from_dict(dict(config.slac))  # the core accepts what the app resolved
    assert main(["train", "--encoder", "vtt", "--set", "image_size=84", "--set", "vtt_patch_size=16",
                 "--out", str(tmp_path / "run")]) == 2
    assert "multiple of vtt_patch_size=16" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_overrides_are_typed_and_checked():
    config = build_run_config("ToyReach-v0", "concat", 3, "cpu-quick", "cpu", steps=500,
                              overrides=["eval_episodes=7", "slac.gamma=0.9", "conv_channels=4,8,8,8",
                                         "video=false", "camera_size=32", "checkpoint_every_steps=1e3"])
    assert config.schedule.total_env_steps == 500 and config.schedule.eval_episodes == 7
    assert config.slac["gamma"] == 0.9 and config.slac["conv_channels"] == (4, 8, 8, 8)
    assert config.schedule.video is False and config.schedule.checkpoint_every_steps == 1000
    assert build_run_config("ToyReach-v0", "fusion", 0, "cpu-quick", "cpu", overrides=[
        "checkpoint_every_minutes=none"]).schedule.checkpoint_every_minutes is None
    assert config.slac["image_size"] == 32 == config.schedule.camera_size  # the camera follows the model
    assert config.slac["encoder"] == "concat" and config.slac_config().encoder == "concat"
    for bad, message in [("nonsense=1", "unknown field"), ("eval_episodes=many", "expected a int"),
                         ("eval_episodes", "key=value"), ("encoder=vtt", "--encoder"),
                         ("eval_episodes=0", "must be positive"),
                         ("checkpoint_every_minutes=0", "must be positive or none")]:
        with pytest.raises(UsageError, match=message):
            build_run_config("ToyReach-v0", "fusion", 0, "cpu-quick", "cpu", overrides=[bad])


def test_paper_preset_matches_the_original_schedule():
    door = build_run_config("DoorOpen-v0", "fusion", 0, "paper", "cpu").schedule
    push = build_run_config("Push-v0", "fusion", 0, "paper", "cpu").schedule
    assert (door.initial_random_steps, door.pretrain_model_updates) == (10_000, 10_000)
    assert (push.initial_random_steps, push.pretrain_model_updates) == (50_000, 50_000)
    assert (door.update_every, door.model_updates_per_round, door.actor_critic_updates_per_round) == (1, 1, 1)
    assert (door.eval_every_episodes, door.eval_episodes) == (10, 10)


def test_run_config_roundtrip_and_resume_conflicts(tmp_path):
    config = build_run_config("ToyReach-v0", "fusion", 1, "cpu-quick", "cpu", overrides=["eval_episodes=3"])
    write_run_config(config, tmp_path)
    again = read_run_config(tmp_path)
    assert json.loads(again.to_json()) == json.loads(config.to_json())
    assert isinstance(again.slac_config().conv_channels, tuple)
    check_resume_flags(again, task="ToyReach-v0", encoder="fusion", seed=1, overrides=["eval_episodes=3"])
    with pytest.raises(UsageError, match="--encoder concat.*--seed 2"):
        check_resume_flags(again, encoder="concat", seed=2)
    with pytest.raises(UsageError, match="changes the stored config"):
        check_resume_flags(again, overrides=["eval_episodes=4"])
    with pytest.raises(UsageError, match="not a vt-slac run folder"):
        read_run_config(tmp_path / "elsewhere")


def test_resume_of_a_folder_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("keep me")
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "neither a run folder nor a checkpoint" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


class _Tiny(torch.nn.Module):
    """Stands in for SLAC in the checkpoint tests (save_policy is patched to write its weights)."""

    def __init__(self):
        super().__init__()
        self.linear = torch.nn.Linear(3, 2)


@pytest.fixture
def fake_policy_io(monkeypatch):
    from safetensors.torch import save_file

    def save(module, directory):
        directory.mkdir(parents=True)
        (directory / "config.json").write_text("{}")
        save_file(dict(module.state_dict()), str(directory / "model.safetensors"))

    monkeypatch.setattr(ckpt, "save_policy", save)


def _save(run_dir, name, value=0.0, **kwargs):
    module = _Tiny()
    torch.nn.init.constant_(module.linear.weight, value)
    state = {"counters": {"env_steps": int(value)}, "rng": np.random.get_state()}
    return ckpt.save_checkpoint(run_dir, name, module, state, {"images": torch.zeros(4, 3)}, **kwargs)


def test_checkpoints_are_atomic_verified_and_pruned(tmp_path, fake_policy_io):
    for step in (1, 2, 3):
        _save(tmp_path, ckpt.checkpoint_name(step), float(step), keep=2)
    root = tmp_path / ckpt.CHECKPOINTS
    assert sorted(p.name for p in root.iterdir()) == ["latest", "step_000000002", "step_000000003"]
    latest = ckpt.find_checkpoint(tmp_path)
    assert latest.name == "step_000000003"
    manifest = ckpt.verify_checkpoint(latest)
    assert set(manifest["files"]) == {"pretrained_model/config.json", "pretrained_model/model.safetensors",
                                      "trainer_state.pt", "replay.pt"}
    # truncate the weights: refused, naming the file and both sizes
    weights = latest / "pretrained_model" / "model.safetensors"
    size = weights.stat().st_size
    with open(weights, "r+b") as handle:
        handle.truncate(size - 10)
    with pytest.raises(ckpt.CheckpointError, match=rf"model.safetensors is truncated.*{size - 10} bytes.*{size}"):
        ckpt.verify_checkpoint(latest)
    # same size, different bytes: caught by the hash
    state_file = root / "step_000000002" / "trainer_state.pt"
    data = bytearray(state_file.read_bytes())
    data[-1] ^= 0xFF
    state_file.write_bytes(bytes(data))
    with pytest.raises(ckpt.CheckpointError, match="trainer_state.pt is corrupt"):
        ckpt.verify_checkpoint(root / "step_000000002")


def test_disk_full_while_saving_keeps_the_previous_checkpoint(tmp_path, fake_policy_io):
    _save(tmp_path, ckpt.checkpoint_name(10), 10.0)

    def disk_full(tmp_dir):
        (tmp_dir / "replay.pt").write_bytes(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(ckpt.CheckpointError, match="No space left.*previous checkpoint is kept"):
        _save(tmp_path, ckpt.checkpoint_name(20), 20.0, write_hook=disk_full)
    root = tmp_path / ckpt.CHECKPOINTS
    assert (root / "latest").read_text().strip() == "step_000000010"
    assert sorted(p.name for p in root.iterdir()) == ["latest", "step_000000010"]  # no temp folder left
    ckpt.verify_checkpoint(ckpt.find_checkpoint(tmp_path))


def test_run_curve_and_comparison_figures(tmp_path):
    from vt_robosuite.app.comparison_table import steps_to
    from vt_robosuite.app.plots import align_seeds, plot_comparison, plot_run_curve

    rows = [{"env_steps": s, "eval_success_rate": v, "eval_return_mean": 10 * v, "eval_return_std": 1.0}
            for s, v in ((100, 0.0), (200, 0.4), (300, 0.9))]
    plot_run_curve(rows, {"success_rate": 0.1, "return_mean": 1.0}, tmp_path / "curve.png", "t")
    runs = [(np.array([100, 200, 300]), np.array([0.0, 0.6, 1.0])), (np.array([100, 200]), np.array([0.0, 0.4]))]
    grid, values = align_seeds(runs)
    assert grid.tolist() == [100, 200] and values.mean(0).tolist() == [0.0, 0.5]
    assert steps_to(0.5, grid, values.mean(0)) == 200 and steps_to(0.8, grid, values.mean(0)) is None
    curves = {"ToyReach-v0": {"fusion": runs, "concat": runs[:1]}}
    plot_comparison(curves, tmp_path / "cmp.png")
    # the random policy's line and the seed paper's points are drawn on top of the same curves
    plot_comparison(curves, tmp_path / "cmp_ref.png", random_levels={"ToyReach-v0": 0.2},
                    references={"ToyReach-v0": {"fusion": [(150, 0.5), (250, 0.8)]}})
    for figure in ("curve.png", "cmp.png", "cmp_ref.png"):
        assert (tmp_path / figure).read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "cmp.png").read_bytes() != (tmp_path / "cmp_ref.png").read_bytes()
    # fusion_seed shares fusion's paper points: drawn once, in fusion's colour, not again over it in its own
    curves = {"ToyReach-v0": {"fusion": runs, "fusion_seed": runs[:1]}}
    points = [(150, 0.5), (250, 0.8)]
    plot_comparison(curves, tmp_path / "once.png", references={"ToyReach-v0": {"fusion": points}})
    plot_comparison(curves, tmp_path / "shared.png", references={"ToyReach-v0": {"fusion": points,
                                                                                "fusion_seed": points}})
    assert (tmp_path / "once.png").read_bytes() == (tmp_path / "shared.png").read_bytes()
    # a given style is the one drawn: concat alone in C0 solid is the default figure, in C3 it is not
    alone = {"ToyReach-v0": {"concat": runs}}
    plot_comparison(alone, tmp_path / "default.png")
    for name, style in (("c0.png", ("C0", "-")), ("c3.png", ("C3", "-")), ("c0_dotted.png", ("C0", ":"))):
        plot_comparison(alone, tmp_path / name, styles={"concat": style})
    assert (tmp_path / "c0.png").read_bytes() == (tmp_path / "default.png").read_bytes()
    assert len({(tmp_path / n).read_bytes() for n in ("c0.png", "c3.png", "c0_dotted.png")}) == 3


def test_a_one_panel_comparison_legend_is_not_clipped(tmp_path):
    """Four encoders, the seed paper's points and the random line below one panel: the saved image holds the whole
    legend (matplotlib clips what runs past the figure's edge, so a clipped legend leaves ink in the edge columns)."""
    from PIL import Image

    from vt_robosuite.app.plots import plot_comparison

    runs = [(np.array([100, 200, 300]), np.array([0.0, 0.6, 1.0]))]
    encoders = ("fusion", "fusion_k1", "concat", "concat_history")
    curves = {"DoorOpen-v0": {encoder: runs for encoder in encoders}}
    plot_comparison(curves, tmp_path / "one.png", random_levels={"DoorOpen-v0": 0.2},
                    references={"DoorOpen-v0": {"fusion": [(150, 0.5), (250, 0.8)]}})
    pixels = np.asarray(Image.open(tmp_path / "one.png").convert("L"))
    for edge in (pixels[:, :2], pixels[:, -2:], pixels[:2], pixels[-2:]):
        assert edge.min() > 250, "something is drawn up to the image's edge: clipped"


def test_comparison_legends_of_long_labels_take_fewer_columns_instead_of_overlapping(tmp_path):
    """Two panels whose curves have long names (benchmarks/demo_benefit.py's settings): three columns would run each
    legend past its panel into the other's and widen the saved image; in fewer columns the image is as wide as with
    short names. The score axis's label stays on the canvas when no legend reaches past it."""
    from PIL import Image

    from vt_robosuite.app.plots import plot_comparison

    runs = [(np.array([100, 200, 300]), np.array([0.0, 0.6, 1.0]))]
    tasks = ("DoorOpen-v0", "PegInsertion-v0")
    widths = {}
    for kind, names in (("short", ("a", "b", "c", "d")), ("long", ("none (the paper's SLAC)", "5 expert episodes",
                                                                   "20 expert episodes", "50 expert episodes"))):
        plot_comparison({task: {name: runs for name in names} for task in tasks}, tmp_path / f"{kind}.png")
        widths[kind] = Image.open(tmp_path / f"{kind}.png").width
    assert widths["long"] <= widths["short"] + 4, widths
    # the rightmost panel's score label is on the canvas: along the image's right edge only that label, centred on
    # the panel's height (without it the edge is the axis line, from the panel's top to its bottom)
    pixels = np.asarray(Image.open(tmp_path / "short.png").convert("L"))
    rows = np.flatnonzero(pixels[:, -20:].min(axis=1) < 200)
    height = pixels.shape[0]
    assert len(rows) > 50 and 0.2 * height < rows.min() and rows.max() < 0.7 * height, (rows.min(), rows.max())


def test_comparison_styles_follow_the_registry_and_the_occlusion_level():
    """An encoder has one colour in every comparison figure, whatever it is drawn beside; occlusion changes the line."""
    from vt_robosuite.app.compare import condition_styles

    main = condition_styles(["fusion", "fusion_seed", "concat", "poe"], ["none"])
    ablation = condition_styles(["concat_history", "concat", "fusion_k1"], ["none"])
    occluded = condition_styles(["concat", "fusion"], ["none", "low", "high"])
    assert main["concat"] == ablation["concat"] == occluded["concat"] and main["fusion"] == occluded["fusion"]
    assert len({colour for colour, _ in {**main, **ablation}.values()}) == 6
    assert {occluded[f"fusion{level}"] for level in ("", ", occlusion low", ", occlusion high")} == {
        (main["fusion"][0], line) for line in ("-", "--", ":")}


def test_comparison_table_on_synthetic_curves():
    """Steps to 50% / 80% per seed (mean ± std, how many reached), the pooled 95% intervals of the last and the late
    evaluations, and the paper's score."""
    from vt_robosuite.app.compare import Cell
    from vt_robosuite.app.comparison_table import markdown_table, pooled_success, steps_to_over_seeds, table_rows
    from vt_robosuite.app.stats import wilson_interval

    steps = np.array([1000, 2000, 3000, 4000])
    curves = [(steps, np.array([0.0, 0.5, 0.8, 0.9])), (steps, np.array([0.1, 0.3, 0.6, 0.7])),
              (steps, np.array([0.0, 0.0, 0.2, 0.4]))]
    assert steps_to_over_seeds(0.5, curves) == {"mean": 2500.0, "std": 500.0, "reached": 2, "seeds": 3}
    assert steps_to_over_seeds(0.8, curves) == {"mean": 3000.0, "std": 0.0, "reached": 1, "seeds": 3}
    assert steps_to_over_seeds(0.95, curves)["reached"] == 0
    rate, low, high = pooled_success([(0.9, 10), (0.7, 10), (0.4, 10)])
    assert rate == 20 / 30 and (low, high) == wilson_interval(20, 30)
    randoms = (0.2, 0.1, None)  # the random policy's success per seed (None: not recorded)
    results = {Cell("T", "fusion", seed): {"steps": s, "success": v, "episodes": np.full(4, 10), "wall_per_1k": 12.5,
                                           "params": 1_500_000, "finished": True, "random": randoms[seed]}
               for seed, (s, v) in enumerate(curves)}
    (row,) = table_rows(results, ["T"], ["fusion"])
    assert row["final_score"] == pytest.approx(25 * (0.9 + 0.7 + 0.4) / 3)
    assert row["random_success_rate"] == pytest.approx(0.15)
    # late success: all four evaluations of each seed (fewer than five), 45 of 120 episodes
    late_low, late_high = wilson_interval(45, 120)
    assert row["late_success_pooled"] == pytest.approx(45 / 120)
    table = markdown_table([row])
    assert (f"| T | fusion | 3 (3) | 4,000 | 2,500 ± 500 (2/3) | 3,000 ± 0 (1/3) | - | 0.67 ± 0.21 | "
            f"[{low:.2f}, {high:.2f}] | 0.38 [{late_low:.2f}, {late_high:.2f}] | 0.15 | 16.7 | 12.5 | 1.50 M |"
            ) in table  # "-": the seed paper has no task T
    # only the last five evaluations count: two early successes of seven evaluations do not
    long = {Cell("T", "fusion", 0): {**results[Cell("T", "fusion", 0)], "steps": np.arange(1, 8) * 1000.0,
                                     "success": np.array([1.0, 1.0, 0, 0, 0, 0, 0.5]), "episodes": np.full(7, 10)}}
    assert table_rows(long, ["T"], ["fusion"])[0]["late_success_pooled"] == pytest.approx(5 / 50)
    # seed 2's random level, measured on the same episodes by another encoder's run, fills the gap
    other = {Cell("T", "concat", 2): {**results[Cell("T", "fusion", 2)], "random": 0.3}}
    assert table_rows({**results, **other}, ["T"], ["fusion"])[0]["random_success_rate"] == pytest.approx(0.2)
    assert table_rows({**results, **{Cell("T", "concat", 2, "high"): other[Cell("T", "concat", 2)]}}, ["T"],
                      ["fusion"])[0]["random_success_rate"] == pytest.approx(0.15)  # other episodes: not taken
    # a run's own level stands where another machine measured another one on the same episodes; two others average
    elsewhere = {Cell("T", encoder, seed): {**results[Cell("T", "fusion", 0)], "random": rate}
                 for encoder, seed, rate in (("concat", 0, 0.5), ("concat", 2, 0.3), ("poe", 2, 0.5))}
    assert table_rows({**results, **elsewhere}, ["T"], ["fusion"])[0]["random_success_rate"] == pytest.approx(
        (0.2 + 0.1 + 0.4) / 3)
    door = {Cell("DoorOpen-v0", encoder, 0): results[Cell("T", "fusion", 0)] for encoder in ("fusion_seed", "concat")}
    seed_model, concat = table_rows(door, ["DoorOpen-v0"], ["fusion_seed", "concat"])
    assert (seed_model["seed_paper_steps_to_50pct"], seed_model["seed_paper_steps_to_80pct"]) == (24_500, 30_400)
    assert "| ~34.2k / ~46.6k |" in markdown_table([concat])


def test_video_draws_the_wrench_beside_the_image(tmp_path):
    import imageio.v3 as iio

    from vt_robosuite.app.video import PANEL_HEIGHT, compose_frames, write_video

    frames = [np.full((32, 32, 3), 200, np.uint8) for _ in range(6)]
    wrenches = np.linspace(-20, 20, 36, dtype=np.float32).reshape(6, 6)
    video = compose_frames(frames, wrenches, fps=20)
    assert video.shape[0] == 6 and video.shape[1] == PANEL_HEIGHT - PANEL_HEIGHT % 2
    assert video.shape[2] > PANEL_HEIGHT  # camera (scaled to PANEL_HEIGHT) + the plot on its right
    assert not np.array_equal(video[0], video[-1])  # the cursor moves
    for name in ("ep.mp4", "ep.gif"):
        path = write_video(video, tmp_path / name, fps=20)
        assert path.name == name and len(iio.imread(path, index=None)) == 6


def test_cpu_learn_schedule_keeps_the_whole_run_and_updates_every_step():
    from vt_robosuite.app.schedule import make_schedule

    s = make_schedule("cpu-learn", "DoorOpen-v0")
    assert s.replay_capacity >= s.total_env_steps  # at most the first random steps' frames are evicted, at the end
    assert s.update_every == 1 and s.model_updates_per_round == 1 and s.actor_critic_updates_per_round == 1
    assert s.initial_random_steps == 10_000 and s.pretrain_model_updates >= 1_000
    assert s.slac_overrides["model_batch_size"] >= 16


@pytest.mark.parametrize("task, size, patch", [("DoorOpen-v0", 64, 16), ("PegInsertion-v0", 84, 14)])
def test_cpu_learn_image_size_per_task_and_vtt_patches_that_tile_it(task, size, patch):
    config = build_run_config(task, "vtt", 0, "cpu-learn", "cpu")  # SlacConfig validates that the patches tile
    assert config.schedule.camera_size == config.slac["image_size"] == size
    assert config.slac["vtt_patch_size"] == patch


@pytest.mark.parametrize("spec, message", [
    ("expert:0", "expert:N with N a positive number"), ("expert:many", "expert:N with N a positive number"),
    ("dataset", "neither an existing local folder nor a Hub repo id"), ("expert:5", "ToyReach-v0 has no scripted expert")])
def test_bad_demos_are_usage_errors_before_any_run_folder(spec, message, capsys, tmp_path):
    task = "ToyReach-v0" if spec == "expert:5" else "DoorOpen-v0"
    assert main(["train", "--task", task, "--demos", spec, "--out", str(tmp_path / "run")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_demos_default_to_the_preset_and_a_resume_keeps_them(tmp_path):
    assert build_run_config("DoorOpen-v0", "fusion", 0, "cpu-quick", "cpu").schedule.demos == "expert:20"
    assert build_run_config("DoorOpen-v0", "fusion", 0, "cpu-learn", "cpu").schedule.demos == "none"
    assert build_run_config("ToyReach-v0", "fusion", 0, "cpu-quick", "cpu").schedule.demos == "none"
    config = build_run_config("DoorOpen-v0", "fusion", 0, "cpu-quick", "cpu", overrides=["schedule.demos=none"])
    assert config.schedule.demos == "none"
    with pytest.raises(UsageError, match="changes the stored config"):
        check_resume_flags(config, overrides=["schedule.demos=expert:3"])


def test_occlusion_is_a_training_condition_checked_before_any_run_folder(tmp_path, capsys):
    from vt_robosuite.app.run_config import write_run_config
    from vt_robosuite.app.trainer import Trainer

    config = build_run_config("DoorOpen-v0", "concat", 0, "cpu-quick", "cpu",
                              overrides=["occlusion=high", "camera_size=32"])
    assert config.schedule.occlusion == "high"
    assert build_run_config("DoorOpen-v0", "concat", 0, "cpu-learn", "cpu").schedule.occlusion == "none"
    write_run_config(config, tmp_path / "run")
    trainer = Trainer(config, tmp_path / "run", progress=False)
    try:  # training and evaluation episodes both see the occluders
        assert trainer.env.unwrapped.sim_env.occlusion == trainer.eval_env.unwrapped.sim_env.occlusion == "high"
    finally:
        trainer.env.close()
        trainer.eval_env.close()
    for task, level, message in [("DoorOpen-v0", "foggy", "occlusion must be one of none, low, high"),
                                 ("ToyReach-v0", "low", "ToyReach-v0 has no occlusion setting")]:
        assert main(["train", "--task", task, "--set", f"occlusion={level}", "--out", str(tmp_path / task)]) == 2
        assert message in capsys.readouterr().err
        assert not (tmp_path / task).exists()
    build_run_config("ToyReach-v0", "concat", 0, "cpu-quick", "cpu", overrides=["occlusion=none"])  # the default


def test_the_runs_table_times_the_learning_phase_of_each_run():
    """A run's wall clock per env step while learning spans its evaluations with actor-critic updates (the random
    steps and the pre-training left out); with fewer than two of those there is none. A line per run, seeds
    ascending, a machine not recorded said so."""
    from vt_robosuite.app.compare import Cell
    from vt_robosuite.app.comparison_table import learning_seconds_per_step, run_rows, runs_markdown

    def row(steps, ac_updates, wall):
        return {"env_steps": str(steps), "actor_critic_updates": str(ac_updates), "wall_time_s": str(wall)}

    # 1,000 random steps in 10 s, pre-training to 1,200 s, then 2,000 env steps in 1,000 s
    rows = [row(1000, 0, 10.0), row(1500, 500, 1200.0), row(2500, 1500, 1700.0), row(3500, 2500, 2200.0)]
    assert learning_seconds_per_step(rows) == pytest.approx(0.5)
    assert learning_seconds_per_step(rows[:2]) is None and learning_seconds_per_step([]) is None
    results = {Cell("T", "fusion", seed): {"steps": np.array([1000.0, 3500.0 - 1000 * seed]), "finished": seed == 0,
                                           "rows": rows[:4 - seed * 2],
                                           "facts": {"target_env_steps": 3500,
                                                     "hardware": "CPU X, 2 cores" if seed == 0 else None}}
               for seed in (1, 0)}
    lines = runs_markdown(run_rows(results, ["T"], ["fusion"])).splitlines()
    assert lines[2:4] == ["| T-fusion-s0 | 3,500 of 3,500 | yes | 0.50 | CPU X, 2 cores |",
                          "| T-fusion-s1 | 2,500 of 3,500 | no | - | not recorded |"]


def test_compare_occlusion_levels_are_cells_of_their_own(tmp_path, capsys):
    import argparse

    from vt_robosuite.app.compare import Cell, train_command
    from vt_robosuite.app.comparison_table import markdown_table, table_rows

    args = argparse.Namespace(device="cpu", steps=None, overrides=["video=false"], preset="cpu-learn", demos="none")
    plain, occluded = Cell("DoorOpen-v0", "fusion", 0), Cell("DoorOpen-v0", "fusion", 0, "high")
    assert (plain.name, occluded.name) == ("DoorOpen-v0-fusion-s0", "DoorOpen-v0-fusion-occlusion_high-s0")
    command = train_command(occluded, tmp_path, args, threads=1)
    assert command[command.index("--out") + 1] == str(tmp_path / occluded.name)
    assert "occlusion=high" in command and "occlusion=none" not in train_command(plain, tmp_path, args, 1)
    steps = np.array([1000, 2000])
    results = {cell: {"steps": steps, "success": np.array([0.2, success]), "episodes": np.full(2, 10),
                      "wall_per_1k": 9.0, "params": 1_000_000, "finished": True}
               for cell, success in ((plain, 0.6), (occluded, 0.3))}
    rows = table_rows(results, ["DoorOpen-v0"], ["fusion"], ["none", "high"])
    assert [(r["occlusion"], r["final_success_mean"]) for r in rows] == [("none", 0.6), ("high", 0.3)]
    table = markdown_table(rows)
    assert "| DoorOpen-v0 | fusion | 1 (1) | 2,000 | 2,000 ± 0 (1/1) | not reached | ~24.5k / ~30.4k |" in table
    # the seed paper has no occluders: no value of its beside an occluded row
    assert "| DoorOpen-v0 | fusion, occlusion high | 1 (1) | 2,000 | not reached | not reached | - |" in table
    for flags, message in [(["--occlusions", "foggy"], "unknown --occlusions foggy"),
                           (["--set", "occlusion=high"], "--occlusions, not --set"),
                           (["--tasks", "ToyReach-v0", "--occlusions", "none", "low"], "no occlusion setting"),
                           (["--name", "../table"], "--name is the stem of file names")]:
        assert main(["compare", "--out", str(tmp_path / "grid"), *flags]) == 2
        assert message in capsys.readouterr().err
