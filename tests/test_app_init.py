"""`vt-slac train --init POLICY`: a new run starts from a pretrained policy's weights and model fields, keeps its own
training settings, and refuses flags that contradict the policy before any run folder exists."""

from __future__ import annotations

import json

import pytest
import torch

from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.cli import main
from vt_robosuite.app.policy_io import load_pretrained_policy

MODEL = ["camera_size=32", "seq_len=4", "feature_dim=16", "z1_dim=8", "z2_dim=16", "latent_hidden_dim=32",
         "image_feature_dim=32", "ac_hidden_dim=32", "conv_channels=4,8,8,8", "decoder_channels=16,8,8,4",
         "lstm_hidden_dim=8", "tactile_feature_dim=8"]
TRAINING = ["model_batch_size=4", "ac_batch_size=16", "ac_windows_per_sequence=4", "eval_every_episodes=50",
            "eval_episodes=1", "baseline_episodes=1", "checkpoint_every_steps=1000", "replay_capacity=500",
            "video=false"]


def sets(items):
    return [arg for item in items for arg in ("--set", item)]


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    """A small ToyReach policy after a few updates (so its weights differ from a fresh model's)."""
    run_dir = tmp_path_factory.mktemp("init") / "source"
    assert main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--steps", "80", "--out",
                 str(run_dir), *sets(MODEL + TRAINING + ["initial_random_steps=40", "pretrain_model_updates=5"])]) == 0
    return ckpt.find_checkpoint(run_dir, quiet=True) / "pretrained_model"


def test_a_run_starts_from_the_policy_weights_and_model_fields(policy_dir, tmp_path, capsys):
    run_dir = tmp_path / "fine-tune"
    # no update happens (all steps are random collection, no pre-training): the saved weights are the start's
    assert main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--init", str(policy_dir),
                 "--steps", "20", "--out", str(run_dir),
                 *sets(TRAINING + ["initial_random_steps=20", "pretrain_model_updates=0", "lr_actor=0.001"])]) == 0
    assert f"starting from {policy_dir}" in capsys.readouterr().out
    run = json.loads((run_dir / "run.json").read_text())
    assert run["init"] == str(policy_dir)
    assert run["slac"]["seq_len"] == 4 and run["slac"]["feature_dim"] == 16 and run["schedule"]["camera_size"] == 32
    assert run["slac"]["lr_actor"] == 0.001  # training settings are the run's own
    source = load_pretrained_policy(policy_dir).state_dict()
    started = ckpt.load_checkpoint(run_dir).slac.state_dict()
    assert source.keys() == started.keys()
    assert all(torch.equal(source[k], started[k]) for k in source)
    assert int(source["num_updates"]) > 0


@pytest.mark.parametrize("flags, message", [
    (["--set", "seq_len=6"], "--set seq_len=6 differ from the policy"),
    (["--set", "camera_size=64"], "--set camera_size=64 differ from the policy"),
    (["--encoder", "vtt"], "--encoder vtt differ from the policy"),
    (["--task", "DoorOpen-v0"], "the policy acts in 2 dimensions from 5 wrench samples per step; DoorOpen-v0 has 3"),
    (["--resume", "somewhere"], "--init starts a new run from a policy"),
])
def test_flags_that_contradict_the_policy_are_refused_before_any_run_folder(policy_dir, flags, message, tmp_path,
                                                                          capsys):
    run_dir = tmp_path / "run"
    task = [] if "--task" in flags else ["--task", "ToyReach-v0"]
    out = [] if "--resume" in flags else ["--out", str(run_dir)]
    assert main(["train", *task, "--init", str(policy_dir), *out, *flags]) == 2
    assert message in capsys.readouterr().err
    assert not run_dir.exists()


def test_a_missing_or_broken_policy_is_a_usage_error(tmp_path, capsys):
    assert main(["train", "--init", str(tmp_path / "nowhere"), "--out", str(tmp_path / "run")]) == 2
    assert "neither an existing local folder nor a Hub repo id" in capsys.readouterr().err
    (tmp_path / "broken").mkdir()
    assert main(["train", "--init", str(tmp_path / "broken"), "--out", str(tmp_path / "run")]) == 2
    assert "config.json is missing" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_with_no_random_collection_the_policy_acts_first_and_updates_wait_for_a_transition(policy_dir, tmp_path):
    """initial_random_steps=0: the policy's own first steps fill the replay; pre-training and the update rounds
    start once the replay holds a sequence of S + ac_windows_per_sequence = 8 frames with a window that ends on a
    transition."""
    run_dir = tmp_path / "act-first"
    assert main(["train", "--task", "ToyReach-v0", "--no-progress", "--threads", "1", "--init", str(policy_dir),
                 "--steps", "20", "--out", str(run_dir),
                 *sets(TRAINING + ["initial_random_steps=0", "pretrain_model_updates=3", "update_every=1"])]) == 0
    counters = json.loads((run_dir / "summary.json").read_text())["counters"]
    # the replay's start padding (S + W - 2 = 6 zero frames), the reset frame and the first transition: a sequence
    # of 8 frames whose first window ends on a transition, after the first step
    assert counters["pretrain_updates"] == 3 and counters["actor_critic_updates"] == 20
