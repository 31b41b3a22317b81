"""A LeRobotDataset pushed with its dataset card and pulled back with `LeRobotDataset(repo_id)` (loopback Hub)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from hub_fixture import USER, loopback_hub  # noqa: F401 - the fixture

from vt_robosuite.app import hub

REPO = f"{USER}/vt-dooropen-expert"
FEATURES = {
    "observation.images.agentview": {"dtype": "image", "shape": (16, 16, 3), "names": ["height", "width", "channels"]},
    "observation.state": {"dtype": "float32", "shape": (4,), "names": ["eef_x", "eef_y", "eef_z", "gripper_opening"]},
    "observation.wrench": {"dtype": "float32", "shape": (6,), "names": None},
    "action": {"dtype": "float32", "shape": (3,), "names": None},
    "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
}


def make_dataset(root: Path, episodes: int = 2, frames: int = 4):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rng = np.random.default_rng(0)
    dataset = LeRobotDataset.create(REPO, fps=20, features=FEATURES, root=root, use_videos=False)
    for _ in range(episodes):
        for _ in range(frames):
            dataset.add_frame({
                "observation.images.agentview": rng.integers(0, 255, (16, 16, 3), dtype=np.uint8),
                "observation.state": rng.standard_normal(4).astype(np.float32),
                "observation.wrench": rng.standard_normal(6).astype(np.float32),
                "action": rng.uniform(-1, 1, 3).astype(np.float32),
                "next.reward": np.zeros(1, np.float32),
                "task": "open the door",
            })
        dataset.save_episode()
    dataset.finalize()
    return dataset


def test_dataset_push_and_pull(loopback_hub, tmp_path):  # noqa: F811
    from huggingface_hub import DatasetCard, HfApi
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = tmp_path / "recorded"
    original = make_dataset(source)
    command = "vt-slac record --task DoorOpen-v0 --policy expert --episodes 2 --repo-id " + REPO
    hub.push_dataset(source, REPO, task="DoorOpen-v0", record_command=command)

    refs = HfApi().list_repo_refs(REPO, repo_type="dataset")
    assert [t.name for t in refs.tags] == ["v3.0"]  # what LeRobotDataset looks for when it downloads

    pulled = LeRobotDataset(REPO, root=tmp_path / "pulled")
    assert pulled.fps == 20 and pulled.num_episodes == 2 and pulled.num_frames == 8
    assert {k: tuple(v["shape"]) for k, v in FEATURES.items()} == {
        k: tuple(pulled.features[k]["shape"]) for k in FEATURES}
    np.testing.assert_array_equal(pulled[5]["observation.wrench"].numpy(), original[5]["observation.wrench"].numpy())
    for path in sorted(source.rglob("*.parquet")):
        copy = tmp_path / "pulled" / path.relative_to(source)
        assert hashlib.sha256(copy.read_bytes()).digest() == hashlib.sha256(path.read_bytes()).digest(), path

    card = DatasetCard.load(tmp_path / "pulled" / "README.md")
    assert {"robotics", "visuo-tactile", "slac", "LeRobot", "DoorOpen-v0"} <= set(card.data.tags)
    assert card.data.license == "apache-2.0" and card.data.task_categories == ["robotics"]
    assert "| Control rate | 20 fps |" in card.text and "| Episodes | 2 |" in card.text
    assert "| `observation.wrench` | float32 | [6] |  |" in card.text
    assert "| `observation.state` | float32 | [4] | eef_x, eef_y, eef_z, gripper_opening |" in card.text
    assert f"https://huggingface.co/spaces/lerobot/visualize_dataset?path={REPO}" in card.text
    assert "| Instruction (`task`) | open the door |" in card.text
    assert command in card.text
