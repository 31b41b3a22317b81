"""End to end on CPU, offline: `vt-slac record` writes an expert LeRobotDataset of DoorOpen-v0, `lerobot-train
--policy.type=vt_slac` trains on it with periodic evaluation in `--env.type=vt_robosuite`, and `lerobot-eval` runs
its last checkpoint and reports a success rate; LeRobot's own ACT trains on the same dataset (its
`observation.state` holds the wrench) and runs in the env type too; `lerobot-eval` runs parallel (async) envs.
Tiny networks (`--policy.*` flags) and short episodes keep it quick.
"""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vt_robosuite.envs.registration import CONTROL_FREQ

TASK = "DoorOpen-v0"
EPISODES = 2
EPISODE_LENGTH = 10  # evaluation episodes (the expert's recorded episodes run to success, in ~5 steps)
# --policy.<field> flags: SlacConfig fields, small enough for a CPU test
TINY_POLICY_FLAGS = [
    "--policy.seq_len=2", "--policy.feature_dim=16", "--policy.z1_dim=4", "--policy.z2_dim=8",
    "--policy.latent_hidden_dim=16", "--policy.decoder_channels=[8,8,8,8]", "--policy.conv_channels=[4,4,4,4]",
    "--policy.image_feature_dim=16", "--policy.lstm_hidden_dim=4", "--policy.ac_hidden_dim=16",
]

pytestmark = pytest.mark.slow


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def _offline_env(home: Path) -> dict:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(home), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
            "WANDB_MODE": "disabled", "TQDM_DISABLE": "1"}


def _run(command: list[str], env: dict, log: Path, timeout: int = 600) -> str:
    """Run a LeRobot command; past ``timeout`` its whole process group is killed (its env workers hold the output
    pipe too, so killing the command alone would leave the test waiting on them) and the test fails."""
    with subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True) as process:
        try:
            output, _ = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            output, _ = process.communicate()
            log.write_text(output)
            pytest.fail(f"{command[0]} ran past {timeout} s; end of its log:\n{output[-4000:]}")
    log.write_text(output)
    assert process.returncode == 0, f"{command[0]} failed ({process.returncode}); end of its log:\n{output[-4000:]}"
    return output


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("lerobot_cli")


@pytest.fixture(scope="module")
def expert_dataset(workdir) -> Path:
    from vt_robosuite.app.cli import main

    root = workdir / "expert_door"
    assert main(["record", "--task", TASK, "--policy", "expert", "--episodes", str(EPISODES),
                 "--repo-id", "local/expert_door", "--root", str(root), "--no-progress"]) == 0
    return root


@pytest.fixture(scope="module")
def trained(workdir, expert_dataset) -> tuple[Path, str]:
    out = workdir / "train"
    log = _run([_bin("lerobot-train"), "--policy.type=vt_slac", "--dataset.repo_id=local/expert_door",
                f"--dataset.root={expert_dataset}", "--env.type=vt_robosuite", f"--env.task={TASK}",
                f"--env.episode_length={EPISODE_LENGTH}", "--steps=2", "--batch_size=4", "--env_eval_freq=2",
                "--save_freq=2", "--log_freq=1", "--num_workers=0", "--eval.n_episodes=1", "--eval.batch_size=1",
                "--policy.device=cpu", "--policy.push_to_hub=false", *TINY_POLICY_FLAGS, f"--output_dir={out}"],
               _offline_env(workdir / "home"), workdir / "lerobot-train.log")
    return out, log


def test_recorded_dataset_loads_with_lerobot(expert_dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    import vt_robosuite

    dataset = LeRobotDataset("local/expert_door", root=expert_dataset)
    assert dataset.num_episodes == EPISODES and dataset.fps == CONTROL_FREQ
    shapes = {key: tuple(ft["shape"]) for key, ft in dataset.features.items()}
    assert {k: shapes[k] for k in ("observation.images.taskview", "observation.state", "observation.wrench",
                                   "observation.wrench_history", "action", "next.reward", "next.done",
                                   "next.truncated", "next.terminated", "next.success")} == {
        "observation.images.taskview": (84, 84, 3), "observation.state": (10,), "observation.wrench": (6,),
        "observation.wrench_history": (25, 6), "action": (3,), "next.reward": (1,), "next.done": (1,),
        "next.truncated": (1,), "next.terminated": (1,), "next.success": (1,)}
    assert dataset.features["observation.images.taskview"]["dtype"] == "video"
    assert dataset.meta.video_keys == ["observation.images.taskview"]

    from vt_robosuite.envs.registration import task_description
    from vt_robosuite.lerobot_env import STATE_NAMES, WRENCH_NAMES

    assert dataset.features["observation.state"]["names"] == list(STATE_NAMES)
    assert dataset.features["observation.wrench"]["names"] == list(WRENCH_NAMES)
    assert dataset.features["action"]["names"] == ["delta_x", "delta_y", "delta_z"]
    assert list(dataset.meta.tasks.index) == [task_description(TASK)]  # the env's own task string
    frames = dataset.hf_dataset.with_format("numpy")
    state, wrench = np.asarray(frames["observation.state"]), np.asarray(frames["observation.wrench"])
    np.testing.assert_array_equal(state[:, 4:], wrench)  # the state carries the end-of-step wrench
    assert np.abs(wrench).max() > 1.0  # real contact readings, not zeros
    episode = np.asarray(frames["episode_index"]).reshape(-1)
    done = np.asarray(frames["next.done"]).reshape(-1)
    success = np.asarray(frames["next.success"]).reshape(-1)
    assert len(episode) == dataset.num_frames > 2 * EPISODES
    for e in range(EPISODES):
        in_episode = np.flatnonzero(episode == e)
        assert done[in_episode].tolist() == [False] * (len(in_episode) - 1) + [True]  # done exactly at the end
        assert success[in_episode[-1]]  # the scripted expert opens the door
    # the camera stream is the env's: the first decoded frame matches a fresh reset with the same seed
    env = vt_robosuite.make(TASK)
    try:
        reset_pixels = env.reset(seed=0)[0]["pixels"]
    finally:
        env.close()
    first = dataset[0]["observation.images.taskview"].permute(1, 2, 0).numpy() * 255  # (H, W, 3), lossy video
    assert np.abs(first - reset_pixels.astype(np.float32)).mean() < 8.0


def test_lerobot_train_runs_end_to_end(trained):
    out, log = trained
    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json",
                 "train_config.json"):
        assert (pretrained / name).is_file(), name
    config = json.loads((pretrained / "config.json").read_text())
    assert (config["type"], config["seq_len"], config["z2_dim"], config["decoder_channels"]) == ("vt_slac", 2, 8, [8] * 4)
    assert "End of training" in log and "Eval policy at step 2" in log
    assert "model/model_loss" in log and "ac/critic_loss" in log  # the core's losses, logged by lerobot-train
    assert (out / "eval" / "videos_step_000002").is_dir()


def test_lerobot_eval_reports_a_success_rate(trained, workdir):
    out, _ = trained
    eval_dir = workdir / "eval"
    _run([_bin("lerobot-eval"), f"--policy.path={out}/checkpoints/last/pretrained_model", "--env.type=vt_robosuite",
          f"--env.task={TASK}", f"--env.episode_length={EPISODE_LENGTH}", "--eval.n_episodes=2", "--eval.batch_size=1",
          "--policy.device=cpu", f"--output_dir={eval_dir}"], _offline_env(workdir / "home"), workdir / "lerobot-eval.log")
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2 and 0.0 <= overall["pc_success"] <= 100.0


def test_a_vt_slac_train_checkpoint_runs_in_lerobot_eval(workdir):
    """`vt-slac train` stores its policy with `vt_robosuite.app.checkpoint.save_policy`: that folder is a
    VTSlacPolicy for `from_pretrained` and runs in `lerobot-eval` as it is."""
    import torch

    from lerobot_policy_vt_slac import VTSlacPolicy
    from vt_robosuite.app.checkpoint import save_policy
    from vt_slac import SLAC, SlacConfig

    tiny = {flag.split("=")[0].removeprefix("--policy."): json.loads(flag.split("=")[1]) for flag in TINY_POLICY_FLAGS}
    torch.manual_seed(0)
    # DoorOpen's shapes, 64 px images as `vt-slac train --preset cpu-quick` uses
    slac = SLAC(SlacConfig(**tiny, image_size=64), action_dim=3, wrench_history_len=25)
    folder = workdir / "vt_slac_train_checkpoint" / "pretrained_model"
    save_policy(slac, folder)

    loaded = VTSlacPolicy.from_pretrained(folder)
    for key, value in slac.state_dict().items():
        assert torch.equal(loaded.slac.state_dict()[key], value), key

    eval_dir = workdir / "eval_vt_slac_train"
    _run([_bin("lerobot-eval"), f"--policy.path={folder}", "--env.type=vt_robosuite", f"--env.task={TASK}",
          "--env.camera_size=64", "--env.episode_length=5", "--eval.n_episodes=2", "--eval.batch_size=2",
          "--policy.device=cpu", f"--output_dir={eval_dir}"], _offline_env(workdir / "home"),
         workdir / "lerobot-eval-vt-slac-train.log")  # batch_size 2: LeRobot's async vector env (forkserver)
    assert json.loads((eval_dir / "eval_info.json").read_text())["overall"]["n_episodes"] == 2


def test_a_lerobot_train_checkpoint_runs_in_vt_slac_eval(trained, workdir, capsys):
    """The other way round: the app's loader and `vt-slac eval` take lerobot-train's checkpoint."""
    from vt_robosuite.app.checkpoint import load_policy
    from vt_robosuite.app.cli import main

    out, _ = trained
    folder = out / "checkpoints" / "last" / "pretrained_model"
    slac = load_policy(folder)
    assert (slac.config.seq_len, slac.config.z2_dim, slac.action_dim, slac.wrench_history_len) == (2, 8, 3, 25)
    summary = workdir / "vt_slac_eval.json"
    assert main(["eval", f"--policy.path={folder}", "--task", TASK, "--episodes", "1", "--json", str(summary)]) == 0
    result = json.loads(summary.read_text())
    assert result["episodes"] == 1 and 0.0 <= result["success_rate"] <= 1.0


def test_a_lerobot_train_checkpoint_is_fine_tuned_online_with_init(trained, workdir, expert_dataset):
    """Offline then online: `vt-slac train --init` starts from lerobot-train's checkpoint (its model fields, its
    weights) with the recorded demonstrations, and its first update moves the weights it started from."""
    import torch

    from vt_robosuite.app import checkpoint as ckpt
    from vt_robosuite.app.cli import main
    from vt_robosuite.app.policy_io import load_pretrained_policy

    out, _ = trained
    folder = out / "checkpoints" / "last" / "pretrained_model"
    run_dir = workdir / "fine_tune"
    flags = ["initial_random_steps=10", "pretrain_model_updates=0", "model_batch_size=4", "ac_batch_size=8",
             "ac_windows_per_sequence=2", "eval_every_episodes=50", "eval_episodes=1", "baseline_episodes=1",
             "checkpoint_every_steps=1000", "replay_capacity=200", "video=false", "update_every=1"]
    assert main(["train", "--task", TASK, "--init", str(folder), "--demos", str(expert_dataset), "--steps", "14",
                 "--no-progress", "--threads", "1", "--out", str(run_dir),
                 *[arg for item in flags for arg in ("--set", item)]]) == 0
    start, end = load_pretrained_policy(folder), ckpt.load_checkpoint(run_dir).slac
    assert end.config.seq_len == start.config.seq_len == 2 and end.config.z2_dim == 8
    assert int(end.num_updates) == int(start.num_updates) + 4  # 4 update rounds after the 10 random steps
    assert not torch.equal(end.actor.net[0].weight, start.actor.net[0].weight)


# LeRobot's ACT, small: it reads observation.state (with the wrench) and the camera; no download (no ImageNet weights)
TINY_ACT_FLAGS = [
    "--policy.pretrained_backbone_weights=null", "--policy.dim_model=16", "--policy.n_heads=2",
    "--policy.dim_feedforward=32", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
    "--policy.chunk_size=4", "--policy.n_action_steps=4", "--policy.use_vae=false",
]


def test_lerobot_act_trains_on_the_recording_and_runs_in_the_env_type(workdir, expert_dataset):
    out, eval_dir = workdir / "train_act", workdir / "eval_act"
    env = _offline_env(workdir / "home")
    _run([_bin("lerobot-train"), "--policy.type=act", "--dataset.repo_id=local/expert_door",
          f"--dataset.root={expert_dataset}", "--steps=2", "--batch_size=2", "--save_freq=2", "--log_freq=1",
          "--num_workers=0", "--policy.device=cpu", "--policy.push_to_hub=false", *TINY_ACT_FLAGS,
          f"--output_dir={out}"], env, workdir / "lerobot-train-act.log")
    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((pretrained / "config.json").read_text())
    assert config["type"] == "act" and config["input_features"]["observation.state"]["shape"] == [10]
    _run([_bin("lerobot-eval"), f"--policy.path={pretrained}", "--env.type=vt_robosuite", f"--env.task={TASK}",
          f"--env.episode_length={EPISODE_LENGTH}", "--eval.n_episodes=2", "--eval.batch_size=2",
          "--policy.device=cpu", f"--output_dir={eval_dir}"], env, workdir / "lerobot-eval-act.log")
    overall = json.loads((eval_dir / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2 and 0.0 <= overall["pc_success"] <= 100.0
