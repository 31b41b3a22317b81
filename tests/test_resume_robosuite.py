"""Bit-exact resume on a robosuite task: the episodes after a resume are the ones an uninterrupted run has.

The robosuite task draws its episode (placement, occluders, curriculum angle, F/T noise) from its own generator;
the gym env seeds it from ``np_random`` at every reset, so ``np_random`` (which the trainer saves) is the env's
whole random state. ToyReach draws straight from ``np_random``, so the resume test on it could not see this.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import vt_robosuite
from vt_robosuite.app.cli import main
from vt_robosuite.app.metrics import read_csv


def test_np_random_state_fixes_the_next_robosuite_episode():
    """Two envs built apart (their robosuite generators seeded from OS entropy) given the same np_random state
    start the same episode: curriculum angle, placement, occluders and noisy wrench alike."""
    first = vt_robosuite.make("DoorOpen-v0", curriculum=True, occlusion="high", camera_size=32)
    second = vt_robosuite.make("DoorOpen-v0", curriculum=True, occlusion="high", camera_size=32)
    try:
        first.reset(seed=3)
        state = first.unwrapped.np_random.bit_generator.state
        obs_a, info_a = first.reset()
        second.reset(seed=99)  # a different history before the state is restored
        second.unwrapped.np_random.bit_generator.state = state
        obs_b, info_b = second.reset()
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key], err_msg=key)
        assert info_a["door_angle"] == info_b["door_angle"]
        action = np.array([0.3, -0.5, 0.2], dtype=np.float32)
        for _ in range(3):
            step_a, step_b = first.step(action), second.step(action)
            for key in step_a[0]:
                np.testing.assert_array_equal(step_a[0][key], step_b[0][key], err_msg=key)
    finally:
        first.close()
        second.close()


# Random DoorOpen episodes often succeed before their 200-step limit; with seed 3 the first one runs all 200 steps,
# so the checkpoint at 200 falls between episodes (a resume there replays the run).
SEED = "3"
TINY_DOOR = [
    "camera_size=32", "model_batch_size=4", "ac_batch_size=16", "ac_windows_per_sequence=4", "seq_len=4",
    "feature_dim=16", "z1_dim=8", "z2_dim=16", "latent_hidden_dim=32", "image_feature_dim=32", "ac_hidden_dim=32",
    "conv_channels=4,8,8,8", "decoder_channels=16,8,8,4", "lstm_hidden_dim=8", "tactile_feature_dim=8",
    "initial_random_steps=100", "pretrain_model_updates=5", "update_every=4", "eval_every_episodes=100",
    "eval_episodes=1", "baseline_episodes=1", "checkpoint_every_steps=200", "replay_capacity=1000", "video=false",
]


def _train(*args: str) -> int:
    sets = [arg for item in TINY_DOOR for arg in ("--set", item)]
    return main(["train", "--task", "DoorOpen-v0", "--seed", SEED, "--no-progress", "--threads", "1", *sets, *args])


def _episodes(run_dir) -> list[dict]:
    """Training episode rows (returns, losses) without what depends on the clock or the number of sessions."""
    rows = read_csv(run_dir / "train_episodes.csv")
    return [{k: v for k, v in row.items() if "wall" not in k and k != "sessions"} for row in rows]


@pytest.mark.slow
def test_door_open_resume_is_bit_exact(tmp_path):
    """Resuming a DoorOpen run at step 200 twice gives the training episodes of the uninterrupted 400-step run."""
    first_half = tmp_path / "half"
    assert _train("--out", str(first_half), "--steps", "200") == 0
    straight = tmp_path / "straight"
    assert _train("--out", str(straight), "--steps", "400") == 0
    expected = _episodes(straight)
    assert len(expected) >= 2 and expected[0]["env_steps"] == "200"
    for attempt in ("a", "b"):
        resumed = tmp_path / f"resumed_{attempt}"
        shutil.copytree(first_half, resumed)
        assert main(["train", "--resume", str(resumed), "--steps", "400", "--no-progress", "--threads", "1"]) == 0
        assert _episodes(resumed) == expected, attempt


@pytest.mark.slow
def test_every_periodic_checkpoint_falls_between_episodes_and_resumes_exactly(tmp_path):
    """A step interval that ends mid-episode (the first DoorOpen episode of seed 3 runs 200 steps; the interval is
    150) checkpoints at that episode's end; resuming from it gives the uninterrupted run's episodes."""
    from vt_robosuite.app import checkpoint as ckpt

    straight = tmp_path / "straight"
    assert _train("--out", str(straight), "--steps", "400", "--set", "checkpoint_every_steps=150",
                  "--set", "keep_checkpoints=10") == 0
    root = straight / ckpt.CHECKPOINTS
    periodic = sorted(p for p in root.iterdir() if p.name.startswith("step_")
                      and (ckpt.manifest_meta(p) or {}).get("reason") == "periodic")
    assert periodic, sorted(p.name for p in root.iterdir())
    first = periodic[0]
    assert int(first.name.split("_")[1]) >= 200  # the interval's end (150) was mid-episode: saved at its end
    for path in periodic:
        assert int(ckpt.load_checkpoint(path).replay_state["current_step"]) == -1, path.name  # no episode open
    resumed = tmp_path / "resumed"
    shutil.copytree(straight, resumed)
    for path in (resumed / ckpt.CHECKPOINTS).iterdir():
        if path.name.startswith("step_") and path.name > first.name:
            shutil.rmtree(path)
    (resumed / ckpt.CHECKPOINTS / ckpt.LATEST).write_text(first.name + "\n")
    (resumed / "summary.json").unlink()
    assert main(["train", "--resume", str(resumed), "--steps", "400", "--no-progress", "--threads", "1"]) == 0
    assert _episodes(resumed) == _episodes(straight)
