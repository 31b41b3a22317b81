"""`vt-slac record`: rollouts of the scripted expert or of a trained policy, written as a LeRobotDataset.

    vt-slac record --task DoorOpen-v0 --policy expert --episodes 20 --repo-id me/vt_door_expert [--root DIR]
    vt-slac record --task DoorOpen-v0 --policy runs/.../pretrained_model --episodes 10 --repo-id me/vt_door_slac
    vt-slac record ... --push-to-hub            # then uploads it with a dataset card (vt_robosuite.app.hub)

One frame per control step (5 fps), in LeRobot's layout: the observation the action was taken from, the action,
and what the step returned:

    observation.images.taskview   video (H, W, 3)   the task camera (`pixels`), encoded by LeRobot's video encoder
    observation.state             float32 (10,)     end-effector xyz, gripper opening (`agent_pos`), end-of-step wrench
    observation.wrench            float32 (6,)      wrist F/T at the end of the control step
    observation.wrench_history    float32 (K, 6)    wrist F/T at K evenly spaced times of the control step
    action                        float32 (A,)
    next.reward                   float32 (1,)
    next.done                     bool (1,)         the episode ended here (task termination or time limit)
    next.terminated               bool (1,)         ended by the task itself (not the time limit)
    next.success                  bool (1,)         info["is_success"] after the step
    task                          string            the task's plain-language instruction (the env's `task`)

The feature names, shapes and per-value `names` come from the LeRobot env type (`vt_robosuite.lerobot_env`), so a
dataset recorded here matches what `lerobot-eval --env.type=vt_robosuite` feeds a policy trained on it (ACT or
Diffusion as well as vt_slac: they read `observation.state`, which holds the wrench).
"""

from __future__ import annotations

import argparse
import shlex
import shutil
from pathlib import Path

import numpy as np

from vt_robosuite.envs.occluders import OCCLUSION_LEVELS

EXPERT = "expert"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, help="task name, e.g. DoorOpen-v0 (ToyReach-v0: the numpy toy)")
    parser.add_argument("--policy", default=EXPERT,
                        help="'expert' (the task's scripted expert, default) or a pretrained LeRobot policy: a local "
                             "folder (config.json + model.safetensors) or a Hub id USER/NAME")
    parser.add_argument("--episodes", type=int, default=10, help="number of episodes (default 10)")
    parser.add_argument("--repo-id", required=True, help="dataset id USER/NAME (also the Hub repo with --push-to-hub)")
    parser.add_argument("--root", type=Path, default=None,
                        help="dataset folder (default: LeRobot's $HF_LEROBOT_HOME/<repo-id>); must not exist, "
                             "unless --overwrite")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing dataset folder (only a LeRobotDataset folder or an empty one)")
    parser.add_argument("--push-to-hub", action="store_true", help="upload the dataset with a dataset card when done")
    parser.add_argument("--private", action="store_true", help="with --push-to-hub: create a private repo")
    parser.add_argument("--seed", type=int, default=0, help="episode i resets with seed + i (default 0)")
    parser.add_argument("--expert-noise", type=float, default=0.0,
                        help="std of Gaussian noise on the expert's actions, for varied demonstrations (default 0)")
    parser.add_argument("--occlusion", choices=OCCLUSION_LEVELS, default=None,
                        help="camera occluders (robosuite tasks; default: the task's)")
    parser.add_argument("--camera-size", type=int, default=None, help="H = W of the camera image (default: the task's)")
    parser.add_argument("--episode-length", type=int, default=None, help="max steps per episode (default: the task's)")
    parser.add_argument("--device", default="cpu", help="device of a --policy checkpoint (default cpu)")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar (for logs)")


def run(args: argparse.Namespace) -> int:
    from vt_robosuite.app.tasks import UsageError

    try:
        return _run(args)
    except (ValueError, FileNotFoundError, FileExistsError) as error:  # bad arguments, checked before any write
        raise UsageError(str(error)) from None


# --- who acts --------------------------------------------------------------------------------------------------------


class ExpertActor:
    """The task's scripted expert (privileged sim state)."""

    def __init__(self, env, noise: float, seed: int):
        from vt_robosuite.envs.experts import make_expert

        self._expert = make_expert(env, noise=noise, seed=seed)

    def reset(self) -> None:
        self._expert.reset()

    def act(self, obs: dict) -> np.ndarray:
        return self._expert.act(obs)


class PolicyActor:
    """A pretrained LeRobot policy, driven exactly as `lerobot-eval` drives it: `preprocess_observation`, the env
    type's processors, the policy's own pre/post-processors (saved with it), `select_action`."""

    def __init__(self, path_or_repo_id: str, env_config, device: str):
        from lerobot.configs import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors
        from lerobot.utils.import_utils import register_third_party_plugins

        from vt_robosuite.app.hub import resolve_pretrained_path

        register_third_party_plugins()  # `vt_slac` and any other installed policy plugin
        path = resolve_pretrained_path(path_or_repo_id)
        config = PreTrainedConfig.from_pretrained(path)
        config.device = device
        self.policy = get_policy_class(config.type).from_pretrained(path, config=config)
        self.policy.eval()
        self.preprocessor, self.postprocessor = make_pre_post_processors(
            config, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": device}}
        )
        self.env_preprocessor, self.env_postprocessor = env_config.get_env_processors()
        self.task = env_config.task_description  # what lerobot-eval passes policies as `task`

    def reset(self) -> None:
        self.policy.reset()

    def act(self, obs: dict) -> np.ndarray:
        import torch
        from lerobot.envs.utils import preprocess_observation
        from lerobot.utils.constants import ACTION

        batch = preprocess_observation({key: np.asarray(value)[None] for key, value in obs.items()})  # a batch of 1
        batch["task"] = [self.task]
        batch = self.preprocessor(self.env_preprocessor(batch))
        with torch.inference_mode():
            action = self.policy.select_action(batch)
        action = self.env_postprocessor({ACTION: self.postprocessor(action)})[ACTION]
        return action[0].cpu().numpy().astype(np.float32)


# --- recording -------------------------------------------------------------------------------------------------------


def dataset_features(env_config) -> dict[str, dict]:
    """The env type's observation/action features plus the per-step outcome flags."""
    flag = {"dtype": "bool", "shape": (1,), "names": None}
    return {
        **env_config.dataset_features(),
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": flag,
        "next.terminated": flag,
        "next.success": flag,
    }


def make_frame(env_config, obs: dict, action: np.ndarray, reward: float, terminated: bool, truncated: bool,
               success: bool) -> dict:
    from vt_robosuite.lerobot_env import frame_features

    frame = frame_features(obs)
    frame["action"] = np.asarray(action, dtype=np.float32)
    frame["next.reward"] = np.array([reward], dtype=np.float32)
    frame["next.done"] = np.array([terminated or truncated])
    frame["next.terminated"] = np.array([terminated])
    frame["next.success"] = np.array([success])
    frame["task"] = env_config.task_description
    return frame


def record_command(args: argparse.Namespace) -> str:
    """The command that reproduces this recording (for the dataset card)."""
    words = ["vt-slac", "record", "--task", args.task, "--policy", str(args.policy), "--episodes", str(args.episodes),
             "--repo-id", args.repo_id, "--seed", str(args.seed)]
    for flag, value in (("--expert-noise", args.expert_noise or None), ("--occlusion", args.occlusion),
                        ("--camera-size", args.camera_size), ("--episode-length", args.episode_length)):
        if value is not None:
            words += [flag, str(value)]
    return shlex.join(words)


def check_replaceable(root: Path) -> None:
    """`--overwrite` replaces only what `record` itself writes: a LeRobotDataset folder (a `meta/info.json` in
    LeRobot's format) or an empty folder. Anything else is refused, untouched."""
    from vt_robosuite.app.dataset_info import read_dataset_info

    if not root.is_dir():
        raise FileExistsError(f"--root {root} is a file, not a dataset folder; --overwrite only replaces a "
                              "LeRobotDataset folder. Nothing was deleted.")
    if not any(root.iterdir()):
        return
    try:
        info = read_dataset_info(root)
    except FileNotFoundError:
        info = None
    if not (isinstance(info, dict) and {"codebase_version", "fps", "features"} <= info.keys()):
        raise FileExistsError(
            f"{root} is not a LeRobotDataset folder (no {root / 'meta' / 'info.json'} in LeRobot's format); "
            "--overwrite only replaces a dataset folder. Nothing was deleted: pick another --root, or remove "
            "the folder yourself if you mean it.")


def _run(args: argparse.Namespace) -> int:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.constants import HF_LEROBOT_HOME
    from tqdm import tqdm

    import vt_robosuite
    from vt_robosuite.app.repo_ids import check_repo_id
    from vt_robosuite.envs.registration import task_spec
    from vt_robosuite.lerobot_env import VTRobosuiteEnv

    # Every argument is checked (the repo id, the task, its expert or the policy) before a folder is touched.
    check_repo_id(args.repo_id)
    if args.episodes < 1:
        raise ValueError(f"--episodes={args.episodes}: expected >= 1")
    env_config = VTRobosuiteEnv(task=args.task, camera_size=args.camera_size, occlusion=args.occlusion,
                                episode_length=args.episode_length)
    root = Path(args.root) if args.root is not None else HF_LEROBOT_HOME / args.repo_id
    if root.exists():
        if not args.overwrite:
            raise FileExistsError(f"dataset folder {root} exists; pass --overwrite to replace it or another --root")
        check_replaceable(root)

    env = vt_robosuite.make(env_config.task, **env_config.gym_kwargs)
    try:
        actor = (ExpertActor(env, args.expert_noise, args.seed) if args.policy == EXPERT
                 else PolicyActor(args.policy, env_config, args.device))
        if root.exists():
            shutil.rmtree(root)
        dataset = LeRobotDataset.create(
            repo_id=args.repo_id, fps=env_config.fps, features=dataset_features(env_config), root=root,
            robot_type="panda" if task_spec(env_config.task).robosuite_class else None, use_videos=True,
            # only the decoder of this (write-only) object; naming it skips LeRobot's torchcodec probe, which prints
            # a long traceback where torchcodec's FFmpeg libraries are missing
            video_backend="pyav",
        )
    except BaseException:
        env.close()
        raise
    successes, frames = [], 0
    try:
        with tqdm(total=args.episodes, unit="episode", desc=f"record {env_config.task}", disable=args.no_progress) as bar:
            for episode in range(args.episodes):
                obs, _ = env.reset(seed=args.seed + episode)
                actor.reset()
                success = False
                while True:
                    action = actor.act(obs)
                    next_obs, reward, terminated, truncated, info = env.step(action)
                    success = success or bool(info.get("is_success", False))
                    dataset.add_frame(make_frame(env_config, obs, action, float(reward), bool(terminated),
                                                 bool(truncated), bool(info.get("is_success", False))))
                    frames += 1
                    obs = next_obs
                    if terminated or truncated:
                        break
                dataset.save_episode()
                successes.append(success)
                bar.update(1)
                bar.set_postfix(success=f"{np.mean(successes):.0%}", frames=frames)
    finally:
        dataset.finalize()
        env.close()

    print(f"recorded {len(successes)} episodes, {frames} frames at {env_config.fps} fps "
          f"(success {sum(successes)}/{len(successes)}) into {root}")
    if args.push_to_hub:
        from vt_robosuite.app.hub import push_dataset

        url = push_dataset(root, args.repo_id, private=args.private or None, task=env_config.task,
                           record_command=record_command(args))
        print(f"pushed to {url}")
    return 0
