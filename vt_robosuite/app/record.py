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
    next.truncated                bool (1,)         ended by the time limit (LeRobot's name; done = terminated or truncated)
    next.terminated               bool (1,)         ended by the task itself (what `--demos` bootstraps on)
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
import signal
from pathlib import Path

import numpy as np

from vt_robosuite.app.dataset_info import JOURNAL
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
    parser.add_argument("--resume", action="store_true",
                        help="continue a recording in --root (one that was stopped or killed) up to --episodes")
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
        "next.truncated": flag,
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
    frame["next.truncated"] = np.array([truncated and not terminated])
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


def _snapshot(root: Path) -> None:
    """Before an episode is written: the list of the dataset's files and a copy of its metadata, so that a write
    that fails (a full disk) or is killed halfway can be rolled back to the episodes before it."""
    journal = root / JOURNAL
    shutil.rmtree(journal, ignore_errors=True)
    (journal / "meta").mkdir(parents=True)
    for path in (root / "meta").rglob("*"):
        if path.is_file():
            target = journal / "meta" / path.relative_to(root / "meta")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and JOURNAL not in p.parts)
    (journal / "files.txt").write_text("\n".join(files))
    (journal / "complete").write_text("")  # the journal itself is whole: a rollback may use it


def roll_back_unfinished_episode(root: Path) -> bool:
    """Undo an episode write that did not finish (its journal is still there): remove the files it added and put
    the metadata back. Returns whether there was one. `record --resume` and `train --demos` call it first."""
    journal = root / JOURNAL
    if not (journal / "complete").is_file():
        shutil.rmtree(journal, ignore_errors=True)  # killed while writing the journal: nothing was touched yet
        return False
    kept = set((journal / "files.txt").read_text().splitlines())
    for path in sorted(root.rglob("*"), reverse=True):
        if JOURNAL in path.relative_to(root).parts:
            continue
        relative = str(path.relative_to(root))
        if path.is_file() and relative not in kept and not relative.startswith("meta/"):
            path.unlink()
    shutil.rmtree(root / "meta", ignore_errors=True)
    shutil.copytree(journal / "meta", root / "meta")
    shutil.rmtree(journal)
    return True


class _StopRequest:
    """SIGINT / SIGTERM while recording: the episode in progress is dropped and the dataset closed."""

    def __init__(self):
        self.signal: str | None = None

    def __call__(self, signum, frame) -> None:
        self.signal = signal.Signals(signum).name


def _run(args: argparse.Namespace) -> int:
    from lerobot.utils.constants import HF_LEROBOT_HOME

    from vt_robosuite.app.repo_ids import check_repo_id
    from vt_robosuite.app.run_lock import file_lock
    from vt_robosuite.lerobot_env import VTRobosuiteEnv

    # Every argument is checked (the repo id, the task, its expert or the policy) before a folder is touched.
    check_repo_id(args.repo_id)
    if args.episodes < 1:
        raise ValueError(f"--episodes={args.episodes}: expected >= 1")
    if args.resume and args.overwrite:
        raise ValueError("--resume continues the recording in --root, --overwrite replaces it: use one of them")
    env_config = VTRobosuiteEnv(task=args.task, camera_size=args.camera_size, occlusion=args.occlusion,
                                episode_length=args.episode_length)
    root = Path(args.root) if args.root is not None else HF_LEROBOT_HOME / args.repo_id
    try:
        root.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--root {root}: cannot create its parent folder ({error})") from None
    # one writer per dataset folder: the lock sits beside it, since --overwrite removes the folder itself
    with file_lock(root.parent / f".{root.name}.record-lock", f"--root {root}",
                   lambda holder: f"{root} is being recorded by another vt-slac record ({holder}); wait for it "
                                  "to finish or stop it, then try again"):
        return _record(args, env_config, root)


def _record(args: argparse.Namespace, env_config, root: Path) -> int:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    import vt_robosuite
    from vt_robosuite.envs.registration import task_spec

    done = 0
    if args.resume:
        if not root.is_dir():
            raise FileNotFoundError(f"--resume: no dataset folder {root} to continue; leave --resume out to start one")
        check_replaceable(root)
        if roll_back_unfinished_episode(root):
            print(f"rolled back an episode whose write did not finish in {root}")
        done = int(read_dataset_info_or_none(root).get("total_episodes") or 0)
        if done >= args.episodes:
            print(f"{root} already holds {done} episodes (--episodes {args.episodes}): nothing to record")
            return 0
    elif root.exists():
        if not args.overwrite:
            raise FileExistsError(f"dataset folder {root} exists; pass --overwrite to replace it, --resume to "
                                  "continue it, or another --root")
        check_replaceable(root)

    env = vt_robosuite.make(env_config.task, **env_config.gym_kwargs)
    # only the decoder of these (write-only) objects; naming it skips LeRobot's torchcodec probe, which prints a long
    # traceback where torchcodec's FFmpeg libraries are missing
    reopen = lambda: LeRobotDataset.resume(args.repo_id, root=root, video_backend="pyav")  # noqa: E731
    try:
        actor = (ExpertActor(env, args.expert_noise, args.seed) if args.policy == EXPERT
                 else PolicyActor(args.policy, env_config, args.device))
        if args.resume:
            dataset = reopen()
        else:
            if root.exists():
                shutil.rmtree(root)
            dataset = LeRobotDataset.create(
                repo_id=args.repo_id, fps=env_config.fps, features=dataset_features(env_config), root=root,
                robot_type="panda" if task_spec(env_config.task).robosuite_class else None, use_videos=True,
                video_backend="pyav")
            dataset.finalize()  # an empty dataset on disk from the start: every later state of it loads
            dataset = reopen()
    except BaseException:
        env.close()
        raise
    stop = _StopRequest()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    successes, frames, dropped = [], 0, False
    try:
        with tqdm(total=args.episodes, initial=done, unit="episode", desc=f"record {env_config.task}",
                  disable=args.no_progress) as bar:
            for episode in range(done, args.episodes):
                if stop.signal:
                    break
                obs, _ = env.reset(seed=args.seed + episode)
                actor.reset()
                success, length = False, 0
                while stop.signal is None:
                    action = actor.act(obs)
                    next_obs, reward, terminated, truncated, info = env.step(action)
                    success = success or bool(info.get("is_success", False))
                    dataset.add_frame(make_frame(env_config, obs, action, float(reward), bool(terminated),
                                                 bool(truncated), bool(info.get("is_success", False))))
                    length += 1
                    obs = next_obs
                    if terminated or truncated:
                        break
                if stop.signal is not None and not (terminated or truncated):
                    dropped = length > 0  # an episode cut short is not a demonstration: it is dropped
                    break
                # durable episode by episode: the dataset is closed (parquet footers, metadata) after each one and
                # reopened for the next, so a kill loses at most the episode in progress; a write that fails is
                # rolled back to the episodes before it
                try:
                    _snapshot(root)
                    dataset.save_episode()
                    dataset.finalize()
                except BaseException:
                    _close_quietly(dataset)  # before the roll-back: nothing may write after it
                    roll_back_unfinished_episode(root)
                    raise
                shutil.rmtree(root / JOURNAL)
                frames += length
                successes.append(success)
                bar.update(1)
                bar.set_postfix(success=f"{np.mean(successes):.0%}", frames=frames)
                if episode + 1 < args.episodes and stop.signal is None:
                    dataset = reopen()
    except OSError as error:
        from vt_robosuite.app.checkpoint import describe_os_error

        kept = done + len(successes)
        raise ValueError(f"recording into {root} failed: {describe_os_error(error)}; the dataset keeps its first "
                         f"{kept} episodes (vt-slac record --resume ... continues it once the cause is fixed)") from None
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _close_quietly(dataset)
        env.close()

    kept = done + len(successes)
    if stop.signal is not None:
        print(f"stopped by {stop.signal}: the dataset in {root} keeps {kept} complete episodes"
              f"{' (the one in progress was dropped)' if dropped else ''}; vt-slac record --resume with the same "
              "arguments continues it")
        return 0
    print(f"recorded {len(successes)} episodes, {frames} frames at {env_config.fps} fps "
          f"(success {sum(successes)}/{len(successes)}) into {root}" + (f" ({kept} in all)" if done else ""))
    if args.push_to_hub:
        from vt_robosuite.app.hub import push_dataset

        url = push_dataset(root, args.repo_id, private=args.private or None, task=env_config.task,
                           record_command=record_command(args))
        print(f"pushed to {url}")
    return 0


def _close_quietly(dataset) -> None:
    """Drop an unsaved episode's frames and close the writer; a second failure here (the disk still full) must not
    hide the first."""
    try:
        if dataset.has_pending_frames():
            dataset.clear_episode_buffer()
        dataset.finalize()
    except Exception:  # noqa: BLE001 - the error being handled is the one to report
        pass


def read_dataset_info_or_none(root: Path) -> dict:
    from vt_robosuite.app.dataset_info import read_dataset_info

    try:
        return read_dataset_info(root) or {}
    except FileNotFoundError:
        return {}
