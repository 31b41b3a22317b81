"""A real `VTSlacPolicy` checkpoint pushed with `vt-slac push` loads from the Hub id through LeRobot's own code
(`VTSlacPolicy.from_pretrained`, `PreTrainedConfig.from_pretrained`, the processors: what `lerobot-eval
--policy.path USER/NAME` calls) in a fresh cache, and acts exactly like the policy that was saved."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from hub_fixture import USER, loopback_hub  # noqa: F401 - the fixture
from test_hub_push_pull import sha256

from vt_robosuite.app import card_facts, cli, hub
from vt_robosuite.envs.registration import CONTROL_FREQ

REPO = f"{USER}/vt-slac-toy"


def small_policy():
    from lerobot_policy_vt_slac import VTSlacConfig, VTSlacPolicy

    config = VTSlacConfig(encoder="concat", image_size=32, seq_len=2, feature_dim=32, z1_dim=4, z2_dim=8,
                          latent_hidden_dim=16, decoder_channels=(16, 8, 8, 8), conv_channels=(8, 8, 8, 8),
                          image_feature_dim=16, tactile_feature_dim=8, ac_hidden_dim=16, device="cpu")
    config.set_default_features(action_dim=3, wrench_history_len=5)
    torch.manual_seed(0)
    return VTSlacPolicy(config)


def observation(step: int) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(step)
    return {"observation.images.taskview": torch.rand(1, 3, 32, 32, generator=generator),
            "observation.wrench": 20 * torch.randn(1, 6, generator=generator),
            "observation.wrench_history": 20 * torch.randn(1, 5, 6, generator=generator)}


def test_vt_slac_policy_from_the_hub_loads_and_acts(loopback_hub, tmp_path, monkeypatch):  # noqa: F811
    from huggingface_hub import ModelCard, constants
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_policy_vt_slac import VTSlacPolicy

    saved = small_policy()
    saved.save_pretrained(tmp_path / "pretrained_model")
    assert cli.main(["push", "--policy.path", str(tmp_path / "pretrained_model"), "--repo-id", REPO]) == 0

    monkeypatch.setattr(constants, "HF_HUB_CACHE", str(tmp_path / "fresh_cache"))
    assert PreTrainedConfig.from_pretrained(REPO).type == "vt_slac"
    loaded = VTSlacPolicy.from_pretrained(REPO)  # LeRobot's hf_hub_download path
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert sha256(hub.resolve_pretrained_path(REPO) / name) == sha256(tmp_path / "pretrained_model" / name)
    preprocessor = PolicyProcessorPipeline.from_pretrained(REPO, config_filename="policy_preprocessor.json")
    card = ModelCard.load(REPO)
    assert f"lerobot-eval --policy.path={REPO} --env.type=vt_robosuite --env.task=<TASK> --env.camera_size=32" in card.text
    assert f'VTSlacPolicy.from_pretrained("{REPO}")' in card.text and card.data.library_name == "lerobot"

    saved.eval()
    saved.reset()
    loaded.reset()
    for step in range(3):  # a few steps, so the per-episode history the policy keeps is exercised too
        batch = preprocessor(observation(step))
        action = loaded.select_action(batch)
        assert action.shape == (1, 3) and torch.all(action.abs() <= 1)
        torch.testing.assert_close(action, saved.select_action(observation(step)))


def test_lerobot_trains_push_to_hub_uploads_our_card(loopback_hub, tmp_path):  # noqa: F811
    """`lerobot-train --policy.push_to_hub` ends in LeRobot's `push_model_to_hub`, which asks the policy for its card:
    vt_slac's is vt-robosuite's (install lines, the exact lerobot-eval command), not LeRobot's generic one."""
    from huggingface_hub import ModelCard
    from lerobot.configs.default import DatasetConfig
    from lerobot.configs.train import TrainPipelineConfig

    from lerobot_env_vt_robosuite import VTRobosuiteEnv

    policy = small_policy()
    policy.config.repo_id = f"{USER}/door-slac"
    cfg = TrainPipelineConfig(dataset=DatasetConfig(repo_id=f"{USER}/door-expert"), policy=policy.config,
                              env=VTRobosuiteEnv(task="DoorOpen-v0", camera_size=32), steps=7, seed=3)
    policy.push_model_to_hub(cfg)  # LeRobot's own code path

    card = ModelCard.load(f"{USER}/door-slac")
    assert card.data.library_name == "lerobot" and card.data.datasets == [f"{USER}/door-expert"]
    assert "DoorOpen-v0" in card.data.tags and "encoder-concat" in card.data.tags
    assert "uv pip install ./policies ./lerobot_env . --overrides overrides.txt" in card.text
    assert (f"lerobot-eval --policy.path={USER}/door-slac --env.type=vt_robosuite --env.task=DoorOpen-v0 "
            "--env.camera_size=32 --eval.n_episodes=50 --eval.batch_size=10 --policy.device=cpu") in card.text
    assert "| Training | not reported environment steps, 7 gradient updates" in card.text and "| Seed | 3 |" in card.text
    assert "lerobot-train --config_path=train_config.json" in card.text
    files = set(__import__("huggingface_hub").HfApi().list_repo_files(f"{USER}/door-slac"))
    assert {"README.md", "config.json", "model.safetensors", "train_config.json"} <= files


@pytest.mark.slow  # a lerobot-eval child process: ~20-45 s, mostly imports
def test_lerobot_eval_takes_a_hub_id_from_the_loopback_endpoint(loopback_hub, tmp_path, monkeypatch):  # noqa: F811
    """`lerobot-eval --policy.path=USER/NAME` in a child process that only knows HF_ENDPOINT / HF_HUB_CACHE."""
    import subprocess

    from lerobot_policy_vt_slac import VTSlacPolicy

    config = small_policy().config
    config.set_default_features(action_dim=2, wrench_history_len=5)  # ToyReach-v0's defaults
    VTSlacPolicy(config).save_pretrained(tmp_path / "pretrained_model")
    hub.push_policy(tmp_path / "pretrained_model", f"{USER}/toy")
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "fresh_cache"))
    result = subprocess.run(
        ["lerobot-eval", f"--policy.path={USER}/toy", "--env.type=vt_robosuite", "--env.task=ToyReach-v0",
         "--env.camera_size=32", "--eval.n_episodes=1", "--eval.batch_size=1", "--policy.device=cpu",
         f"--output_dir={tmp_path / 'eval'}"],
        capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "'pc_success'" in result.stdout + result.stderr and "'n_episodes': 1" in result.stdout + result.stderr
    assert loopback_hub.requests_matching("GET", rf"^/{USER}/toy/resolve/main/model\.safetensors$")
    assert list((tmp_path / "fresh_cache").glob(f"models--{USER}--toy/snapshots/*/model.safetensors"))

    # lerobot-eval's eval_info.json next to config.json becomes the card's evaluation
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    shutil.copy(tmp_path / "eval" / "eval_info.json", tmp_path / "pretrained_model")
    facts = card_facts.collect_model_card_facts(tmp_path / "pretrained_model")
    assert facts.eval_episodes == 1 and facts.eval_success_rate == info["overall"]["pc_success"] / 100
    assert facts.eval_successes == sum(info["per_task"][0]["metrics"]["successes"]) and facts.eval_ci95 is not None


def test_record_from_a_hub_policy_and_push_the_rollouts(loopback_hub, tmp_path):  # noqa: F811
    """`vt-slac record --policy USER/NAME --push-to-hub`: the policy comes from the Hub, the dataset goes back."""
    from huggingface_hub import DatasetCard
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_policy_vt_slac import VTSlacPolicy

    config = small_policy().config
    config.set_default_features(action_dim=2, wrench_history_len=5)  # ToyReach-v0's defaults
    VTSlacPolicy(config).save_pretrained(tmp_path / "pretrained_model")
    hub.push_policy(tmp_path / "pretrained_model", f"{USER}/toy")
    dataset_id = f"{USER}/toy-rollouts"
    assert cli.main(["record", "--task", "ToyReach-v0", "--policy", f"{USER}/toy", "--episodes", "2",
                     "--episode-length", "6", "--camera-size", "32", "--repo-id", dataset_id,
                     "--root", str(tmp_path / "recorded"), "--push-to-hub", "--no-progress"]) == 0

    pulled = LeRobotDataset(dataset_id, root=tmp_path / "pulled")
    assert pulled.num_episodes == 2 and pulled.num_frames == 12 and pulled.fps == CONTROL_FREQ
    card = DatasetCard.load(tmp_path / "pulled" / "README.md")
    assert "ToyReach-v0" in card.data.tags
    assert f"--policy {USER}/toy" in card.text and "| Episodes | 2 |" in card.text
