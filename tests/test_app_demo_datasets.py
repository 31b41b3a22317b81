"""`vt-slac train --demos PATH_OR_REPO_ID`: a dataset recorded by `vt-slac record` (a folder or a Hub repo) seeds the
demo replay with its episodes; a dataset that does not fit the run is refused before any run folder exists."""

from __future__ import annotations

import numpy as np
import pytest
from hub_fixture import USER, loopback_hub  # noqa: F401 - the fixture

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.demos import check_dataset, load_dataset_demos

TINY = ["camera_size=32", "model_batch_size=4", "ac_batch_size=16", "ac_windows_per_sequence=4", "seq_len=4",
        "feature_dim=16", "z1_dim=8", "z2_dim=16", "latent_hidden_dim=32", "image_feature_dim=32",
        "ac_hidden_dim=32", "conv_channels=4,8,8,8", "decoder_channels=16,8,8,4", "lstm_hidden_dim=8",
        "tactile_feature_dim=8", "initial_random_steps=30", "pretrain_model_updates=5", "eval_every_episodes=50",
        "eval_episodes=1", "baseline_episodes=1", "checkpoint_every_steps=1000", "replay_capacity=200",
        "video=false"]
SETS = [arg for item in TINY for arg in ("--set", item)]


def record(root, episodes: int, length: int, camera: int = 32, task: str = "DoorOpen-v0") -> None:
    assert main(["record", "--task", task, "--episodes", str(episodes), "--episode-length", str(length),
                 "--camera-size", str(camera), "--repo-id", "local/demos", "--root", str(root), "--no-progress"]) == 0


def fake_dataset(root, *, task: str = "Hook the door's handle from the side and pull the cabinet door open.",
                 image: int = 32, episodes: int = 1):
    """A LeRobotDataset with vt-slac record's features (images stored as PNG, not video: fast), random values."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vt_robosuite.app.record import dataset_features
    from vt_robosuite.lerobot_env import VTRobosuiteEnv

    features = dataset_features(VTRobosuiteEnv(task="DoorOpen-v0", camera_size=image))
    features = {k: {**v, "dtype": "image"} if v["dtype"] == "video" else v for k, v in features.items()}
    dataset = LeRobotDataset.create("local/fake", fps=5, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for _ in range(episodes):
        for step in range(3):
            frame = {k: rng.standard_normal(v["shape"]).astype(np.float32) for k, v in features.items()
                     if v["dtype"] == "float32"}
            frame["observation.images.taskview"] = rng.integers(0, 255, (image, image, 3), dtype=np.uint8)
            frame.update({"next.done": np.array([step == 2]), "next.terminated": np.array([step == 2]),
                          "next.truncated": np.array([False]),
                          "next.success": np.array([step == 2]), "task": task})
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()


@pytest.mark.parametrize("case, message", [
    ("missing", "neither an existing local folder nor a Hub repo id"),
    ("not_a_dataset", "is not a LeRobotDataset folder"),
    ("other_task", "record demonstrations of DoorOpen-v0"),
    ("other_size", "the dataset's images are 48x48 px, this run's camera is 32x32; record with --camera-size 32"),
    ("empty", "holds no episodes"),
])
def test_a_dataset_that_does_not_fit_is_refused_before_any_run_folder(case, message, tmp_path, capsys):
    root = tmp_path / "demos"
    if case == "not_a_dataset":
        root.mkdir()
        (root / "notes.txt").write_text("mine")
    elif case == "other_task":
        fake_dataset(root, task="Insert the held round peg into the round hole.")
    elif case == "other_size":
        fake_dataset(root, image=48)
    elif case == "empty":
        fake_dataset(root, episodes=0)
    run_dir = tmp_path / "run"
    assert main(["train", "--demos", str(root), "--out", str(run_dir), *SETS]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "TaskSpec(" not in err and f"--demos {root}" in err  # the refusal names what the user typed
    assert not run_dir.exists()


@pytest.mark.slow
def test_recorded_episodes_become_demo_transitions_and_seed_a_run(loopback_hub, tmp_path):  # noqa: F811
    """Expert episodes that open the door keep their terminal step (reward +25, done); episodes cut by the time
    limit lose their last step (no next frame); a run with --demos DIR, and one with the Hub id of the pushed
    dataset, fill their demo replays with exactly those steps."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vt_robosuite.app.hub import push_dataset

    solved, cut = tmp_path / "solved", tmp_path / "cut"
    record(solved, episodes=2, length=40)
    record(cut, episodes=1, length=2)
    assert check_dataset(solved, str(solved), "DoorOpen-v0", 32) == 2

    dataset = LeRobotDataset("local/demos", root=solved, video_backend="pyav")
    demos = load_dataset_demos(solved)
    lengths = [int(n) for n in np.bincount(np.asarray(dataset.hf_dataset["episode_index"]))]
    assert [len(d.steps) for d in demos] == lengths and all(d.success for d in demos)
    for demo in demos:
        action, reward, terminated, _, end = demo.steps[-1]
        assert terminated and end and reward == pytest.approx(25.0)
        assert not any(step[2] or step[4] for step in demo.steps[:-1])
    np.testing.assert_allclose(demos[0].steps[0][0], dataset[0]["action"].numpy())
    np.testing.assert_allclose(demos[0].first["wrench"], dataset[0]["observation.wrench"].numpy())
    np.testing.assert_allclose(demos[0].steps[0][3]["wrench"], dataset[1]["observation.wrench"].numpy())
    pixels = dataset[0]["observation.images.taskview"].permute(1, 2, 0).numpy() * 255
    assert demos[0].first["pixels"].dtype == np.uint8 and np.abs(demos[0].first["pixels"] - pixels).max() < 1

    (truncated,) = load_dataset_demos(cut)
    assert len(truncated.steps) == 1 and truncated.steps[-1][4] and not truncated.steps[-1][2]

    push_dataset(solved, f"{USER}/door-demos", task="DoorOpen-v0", record_command="vt-slac record ...")
    for source in (str(solved), f"{USER}/door-demos"):
        run_dir = tmp_path / f"run-{len(source)}"
        assert main(["train", "--no-progress", "--threads", "1", "--demos", source, "--steps", "40",
                     "--out", str(run_dir), *SETS]) == 0
        replay = ckpt.load_checkpoint(run_dir).trainer_state["demos"]
        padding = replay["start_padding"]
        assert replay["size"] == sum(lengths) + len(lengths) * (1 + padding)
