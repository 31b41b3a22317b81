"""`vt-slac push` then pull, through huggingface_hub's real client against the loopback Hub (no network)."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import pytest
from hub_fixture import USER, loopback_hub  # noqa: F401 - the fixture

from vt_robosuite.app import card_facts, cards, cli, hub, repo_ids

REPO = f"{USER}/vt-slac-dooropen-fusion"


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_policy_files(folder: Path) -> None:
    """A pretrained-policy folder: LeRobot config, real safetensors weights and a processor pair."""
    import torch
    from safetensors.torch import save_file

    folder.mkdir(parents=True, exist_ok=True)
    generator = torch.Generator().manual_seed(0)
    save_file({"encoder.conv.weight": torch.randn(32, 3, 3, 3, generator=generator),
               "actor.head.weight": torch.randn(6, 256, generator=generator)}, folder / "model.safetensors")
    (folder / "config.json").write_text(json.dumps(
        {"type": "vt_slac", "encoder": "fusion", "seq_len": 8, "image_size": 64, "device": "cpu",
         "input_features": {"observation.images.taskview": {"type": "VISUAL", "shape": [3, 64, 64]}},
         "output_features": {"action": {"type": "ACTION", "shape": [3]}}}))
    (folder / "policy_preprocessor.json").write_text(json.dumps({"name": "policy_preprocessor", "steps": []}))
    save_file({"observation.state.mean": torch.zeros(4)},
              folder / "policy_preprocessor_step_0_normalizer_processor.safetensors")


def write_run(root: Path) -> Path:
    """A `vt-slac train` run folder (layout of vt_robosuite.app.checkpoint / trainer); returns pretrained_model."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    run = root / "DoorOpen-v0-fusion-s0"
    policy = run / "checkpoints" / "step_000004000" / "pretrained_model"
    write_policy_files(policy)
    (policy.parent / "manifest.json").write_text(json.dumps(
        {"files": {}, "meta": {"env_steps": 4000, "task": "DoorOpen-v0", "encoder": "fusion", "seed": 0}}))
    (run / "run.json").write_text(json.dumps({
        "task": "DoorOpen-v0", "encoder": "fusion", "seed": 0, "preset": "cpu-quick", "device": "cpu",
        "schedule": {"total_env_steps": 4000}, "slac": {"encoder": "fusion"}}))
    rows = [{"env_steps": s, "model_updates": s // 2, "wall_time_s": s / 5, "eval_success_rate": r,
             "eval_episodes": 20} for s, r in ((1000, 0.1), (2000, 0.3), (4000, 0.65))]
    with open(run / "metrics.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    figure, axes = plt.subplots(figsize=(3, 2))
    axes.plot([r["env_steps"] for r in rows], [r["eval_success_rate"] for r in rows])
    figure.savefig(run / "curve.png")
    plt.close(figure)
    (run / "summary.json").write_text(json.dumps({
        "task": "DoorOpen-v0", "encoder": "fusion", "seed": 0,
        "counters": {"env_steps": 4000, "model_updates": 2000, "wall_time_s": 845.0},
        "final_eval": {"env_steps": 4000, "episodes": 20, "successes": 13, "success_rate": 0.65,
                       "success_ci95": [0.4329, 0.8188]}}))
    return policy


def test_push_then_pull_in_a_fresh_cache(loopback_hub, tmp_path, monkeypatch, capsys):  # noqa: F811
    from huggingface_hub import ModelCard, constants

    policy = write_run(tmp_path / "runs")
    assert cli.main(["push", "--policy.path", str(policy), "--repo-id", REPO]) == 0
    assert REPO in capsys.readouterr().out
    # the weights went through the LFS batch API and a PUT of their bytes, not inline in the commit
    assert loopback_hub.requests_matching("POST", r"\.git/info/lfs/objects/batch$")
    assert loopback_hub.requests_matching("PUT", "^/_lfs/upload/" + sha256(policy / "model.safetensors"))

    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "fresh_cache"))
    pulled = hub.resolve_pretrained_path(REPO)
    assert pulled.is_relative_to(tmp_path / "fresh_cache")
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json",
                 "policy_preprocessor_step_0_normalizer_processor.safetensors"):
        assert sha256(pulled / name) == sha256(policy / name), name
    run = policy.parents[2]
    assert sha256(pulled / card_facts.CURVE_IMAGE_IN_REPO) == sha256(run / "curve.png")
    assert json.loads((pulled / "run.json").read_text()) == json.loads((run / "run.json").read_text())

    card = ModelCard.load(pulled / "README.md")
    data = card.data
    assert data.library_name == "lerobot"
    assert data.license == "apache-2.0"
    assert {"robotics", "visuo-tactile", "slac", "vt_slac", "DoorOpen-v0"} <= set(data.tags)
    assert data.eval_results[0].metric_type == "success_rate"
    assert data.eval_results[0].metric_value == 0.65
    assert data.success_rate_ci95 == [0.4329, 0.8188]
    result = data.eval_results[0]  # a complete model-index entry: the simulated task and how it was evaluated
    assert (result.task_type, result.dataset_type, result.dataset_config) == ("robotics", "vt_robosuite", "DoorOpen-v0")
    assert "DoorOpen-v0" in result.dataset_name and "DoorOpen-v0" in result.task_name and result.dataset_split
    assert result.dataset_args == {"simulator": "robosuite/MuJoCo", "episodes": 20}
    text = card.text
    assert "uv pip install ./policies ./lerobot_env . --overrides overrides.txt" in text  # how to get `vt_slac` registered
    assert "| Task | DoorOpen-v0 |" in text and "| Encoder | fusion |" in text
    assert "4,000 environment steps, 2,000 gradient updates, wall time 14 min 05 s" in text
    assert "65% (13/20 episodes), 95% interval 43% to 82%" in text
    assert f"]({card_facts.CURVE_IMAGE_IN_REPO})" in text
    assert "vt-slac train --task DoorOpen-v0 --encoder fusion --seed 0 --preset cpu-quick --steps 4000" in text
    assert f"vt-slac eval --policy.path {REPO} --task DoorOpen-v0" in text
    # the camera size lerobot-eval needs comes from config.json
    assert f"lerobot-eval --policy.path={REPO} --env.type=vt_robosuite --env.task=DoorOpen-v0 --env.camera_size=64" in text
    assert "| Hardware | not reported (device: cpu) |" in text  # nothing in the run folder records it
    assert card_facts.ONLINE_DATA in text
    # the same card straight from the Hub id (hf_hub_download of README.md)
    assert ModelCard.load(REPO).data.to_dict() == data.to_dict()


def test_a_bare_folder_gets_not_reported_instead_of_numbers(loopback_hub, tmp_path):  # noqa: F811
    from huggingface_hub import ModelCard

    policy = tmp_path / "bare"
    write_policy_files(policy)
    facts = card_facts.collect_model_card_facts(policy)
    assert facts.task is None and facts.eval_success_rate is None and facts.curve_image is None
    assert facts.encoder == "fusion"  # config.json's
    hub.push_policy(policy, f"{USER}/bare")
    files = set(__import__("huggingface_hub").HfApi().list_repo_files(f"{USER}/bare"))
    assert card_facts.CURVE_IMAGE_IN_REPO not in files and "README.md" in files
    card = ModelCard.load(f"{USER}/bare")
    assert card.data.eval_results is None
    assert "| Evaluation success | not reported |" in card.text
    assert "| Task | not reported |" in card.text
    assert "Training command: not reported." in card.text


def test_an_earlier_checkpoint_does_not_borrow_the_final_numbers(tmp_path):
    policy = write_run(tmp_path / "runs")
    early = policy.parents[1] / "step_000002000" / "pretrained_model"
    write_policy_files(early)
    (early.parent / "manifest.json").write_text(json.dumps({"files": {}, "meta": {"env_steps": 2000}}))
    facts = card_facts.collect_model_card_facts(early)
    assert facts.env_steps == 2000 and facts.gradient_updates == 1000  # the metrics.csv row of step 2000
    assert facts.eval_success_rate == 0.3 and facts.eval_successes == 6 and facts.eval_episodes == 20
    assert facts.eval_ci95 is not None and facts.eval_ci95[0] < 0.3 < facts.eval_ci95[1]  # Wilson, from 6/20


def test_push_to_a_branch_and_pull_that_revision(loopback_hub, tmp_path):  # noqa: F811
    from huggingface_hub import HfApi

    policy = tmp_path / "policy"
    write_policy_files(policy)
    assert cli.main(["push", "--policy.path", str(policy), "--repo-id", f"{USER}/branchy", "--revision", "dev",
                     "--private"]) == 0
    api = HfApi()
    assert api.model_info(f"{USER}/branchy").private
    assert "model.safetensors" not in api.list_repo_files(f"{USER}/branchy")  # main keeps only .gitattributes
    pulled = hub.resolve_pretrained_path(f"{USER}/branchy", revision="dev")
    assert sha256(pulled / "model.safetensors") == sha256(policy / "model.safetensors")


def test_a_pulled_repo_is_served_from_the_cache_when_offline(loopback_hub, tmp_path, monkeypatch):  # noqa: F811
    from huggingface_hub import constants

    policy = tmp_path / "policy"
    write_policy_files(policy)
    hub.push_policy(policy, f"{USER}/cached")
    online = hub.resolve_pretrained_path(f"{USER}/cached")
    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    before = len(loopback_hub.state.requests)
    assert hub.resolve_pretrained_path(f"{USER}/cached") == online
    assert len(loopback_hub.state.requests) == before  # not a single request


def test_local_folders_pass_through_and_nonsense_is_refused(tmp_path):
    assert hub.resolve_pretrained_path(tmp_path) == tmp_path
    with pytest.raises(FileNotFoundError, match="neither an existing local folder nor a Hub repo id"):
        hub.resolve_pretrained_path(tmp_path / "no" / "such" / "dir")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(FileNotFoundError, match="is a file"):
        hub.resolve_pretrained_path(tmp_path / "file.txt")
    assert repo_ids.is_hub_repo_id("alice/vt-slac_door.v2")
    assert not any(repo_ids.is_hub_repo_id(v) for v in ("alice", "a/b/c", "./a/b", "/abs/x", "alice/..", "../x"))


def test_the_card_train_command_rebuilds_the_same_run_config(tmp_path):
    import shlex

    from vt_robosuite.app.run_config import build_run_config, write_run_config

    overrides = ["schedule.eval_episodes=3", "slac.kl_weight=0.5", "slac.decoder_channels=[32,16,8,8]",
                 "schedule.video=false"]
    config = build_run_config("ToyReach-v0", "concat", 3, "cpu-quick", "cpu", 900, overrides)
    run = tmp_path / "run"
    write_run_config(config, run)
    policy = run / "checkpoints" / "step_000000900" / "pretrained_model"
    write_policy_files(policy)

    words = shlex.split(card_facts.collect_model_card_facts(policy).train_command)
    assert words[:2] == ["vt-slac", "train"]
    flags = dict(zip(words[2::2], words[3::2]))  # every flag takes one value here
    sets = [value for flag, value in zip(words[2::2], words[3::2]) if flag == "--set"]
    assert sorted(sets) == sorted(overrides)
    rebuilt = build_run_config(flags["--task"], flags["--encoder"], int(flags["--seed"]), flags["--preset"],
                               flags["--device"], int(flags["--steps"]), sets)
    assert json.loads(rebuilt.to_json()) == json.loads(config.to_json())


def test_dry_run_prints_the_card_without_touching_the_network(tmp_path, monkeypatch, capsys):
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)  # any request would raise
    policy = write_run(tmp_path / "runs")
    assert cli.main(["push", "--policy.path", str(policy), "--repo-id", REPO, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"would upload to {REPO}: README.md, config.json, {card_facts.CURVE_IMAGE_IN_REPO}, "
                          "model.safetensors, policy_preprocessor.json, ")
    assert "library_name: lerobot" in out and "| Evaluation success | 65% (13/20 episodes)" in out


def test_a_vt_slac_eval_summary_next_to_the_checkpoint_wins(tmp_path):
    policy = write_run(tmp_path / "runs")
    # what `vt-slac eval --policy.path <policy> --episodes 50 --occlusion high --json <policy>/eval_summary.json` writes
    (policy / "eval_summary.json").write_text(json.dumps({
        "policy": str(policy), "policy_dir": str(policy), "task": "DoorOpen-v0", "encoder": "fusion",
        "occlusion": "high", "seed": 1, "episodes": 50, "successes": 41, "success_rate": 0.82,
        "success_ci95": [0.6920, 0.9023], "return_mean": 1.0, "return_std": 0.5, "score": 20.5, "returns": []}))
    facts = card_facts.collect_model_card_facts(policy)
    assert (facts.eval_episodes, facts.eval_successes, facts.eval_ci95) == (50, 41, (0.692, 0.9023))
    text = cards.render_model_card(facts, REPO).text
    assert "82% (41/50 episodes), 95% interval 69% to 90%" in text
    assert f"vt-slac eval --policy.path {REPO} --task DoorOpen-v0 --episodes 50 --seed 1 --occlusion high" in text


def test_a_lerobot_train_checkpoint_reports_its_own_step_and_dataset(tmp_path):
    policy = tmp_path / "outputs" / "checkpoints" / "000500" / "pretrained_model"
    write_policy_files(policy)
    (policy / "train_config.json").write_text(json.dumps(
        {"steps": 2000, "seed": 7, "dataset": {"repo_id": "alice/vt-dooropen-expert"}, "env": {"task": "DoorOpen-v0"}}))
    facts = card_facts.collect_model_card_facts(policy)
    assert (facts.gradient_updates, facts.seed, facts.task) == (500, 7, "DoorOpen-v0")
    card = cards.render_model_card(facts, REPO)
    assert card.data.datasets == ["alice/vt-dooropen-expert"]
    assert "| Training data | alice/vt-dooropen-expert |" in card.text
