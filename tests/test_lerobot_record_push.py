"""`vt-slac record --push-to-hub`: the recorded dataset (video included) goes up with its dataset card and comes
back through `LeRobotDataset(repo_id)` from the loopback Hub."""

import pytest
from hub_fixture import USER, loopback_hub  # noqa: F401 - the fixture

from vt_robosuite.envs.registration import CONTROL_FREQ

REPO = f"{USER}/vt-door-record-test"


@pytest.mark.slow
def test_record_push_to_hub_then_pull(loopback_hub, tmp_path, capsys):  # noqa: F811
    from huggingface_hub import DatasetCard
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from vt_robosuite.app.cli import main

    source = tmp_path / "recorded"
    assert main(["record", "--task", "DoorOpen-v0", "--episodes", "1", "--episode-length", "3", "--repo-id", REPO,
                 "--root", str(source), "--push-to-hub", "--no-progress"]) == 0
    assert "pushed to" in capsys.readouterr().out

    pulled = LeRobotDataset(REPO, root=tmp_path / "pulled")
    assert pulled.num_episodes == 1 and pulled.num_frames == 3 and pulled.fps == CONTROL_FREQ
    assert pulled.meta.video_keys == ["observation.images.taskview"]
    assert pulled[2]["observation.images.taskview"].shape == (3, 84, 84)  # the video came along and decodes
    assert pulled[2]["next.done"].item() and not pulled[2]["next.terminated"].item()  # time limit (the expert needs ~5)
    assert pulled[2]["next.truncated"].item() and not pulled[1]["next.truncated"].item()  # LeRobot's own name for it
    card = DatasetCard.load(tmp_path / "pulled" / "README.md")
    assert "DoorOpen-v0" in card.data.tags
    assert "vt-slac record --task DoorOpen-v0 --policy expert --episodes 1" in card.text
