"""`vt-slac eval`: a saved policy (run folder, checkpoint, pretrained folder or Hub id) in a vt_robosuite task."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vt_robosuite.app.tasks import UsageError
from vt_robosuite.envs.occluders import OCCLUSION_LEVELS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy.path", dest="policy_path", required=True, metavar="DIR_OR_HUB_ID",
                        help="a run folder, a checkpoint folder, a pretrained_model folder, or a Hub repo id")
    parser.add_argument("--task", help="task name (default: the task the policy was trained on, else DoorOpen-v0)")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--occlusion", choices=OCCLUSION_LEVELS, help="camera occlusion level (default: the task's)")
    parser.add_argument("--video", type=Path, help="also record the first episode (MP4, or GIF when named .gif)")
    parser.add_argument("--seed", type=int, default=0, help="episode i uses env seed seed*100000 + i")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--json", type=Path, help="summary path (default eval-<task>-<occlusion>-s<seed>.json)")
    parser.add_argument("--revision", help="Hub revision (branch, tag or commit) for a Hub id")


def run(args: argparse.Namespace) -> int:
    import torch

    with torch.no_grad():  # scoped: callers in the same process (tests, notebooks) keep autograd
        return _run(args)


def resolve_policy_dir(path_or_id: str, revision: str | None = None) -> tuple[Path, str | None]:
    """(pretrained_model folder, the training task if known). Local folders are verified; Hub ids downloaded."""
    from vt_robosuite.app import checkpoint as ckpt
    from vt_robosuite.app.run_config import RUN_FILE, read_run_config

    path = Path(path_or_id).expanduser()
    if path.exists():
        if (path / "config.json").is_file() and not (path / ckpt.MANIFEST).is_file():
            run_dir = path.parent.parent.parent if path.name == ckpt.POLICY_DIR else None
        else:
            checkpoint = ckpt.find_checkpoint(path)
            ckpt.verify_checkpoint(checkpoint)
            path, run_dir = checkpoint / ckpt.POLICY_DIR, checkpoint.parent.parent
        task = read_run_config(run_dir).task if run_dir is not None and (run_dir / RUN_FILE).is_file() else None
        return path, task
    from vt_robosuite.app.hub import download_policy
    from vt_robosuite.app.repo_ids import check_repo_id

    check_repo_id(path_or_id, "--policy.path", not_a_folder=True)

    downloaded = download_policy(path_or_id, revision=revision)
    # a policy pushed by `vt-slac push` carries its run.json: evaluate in the task it was trained on
    task = read_run_config(downloaded).task if (downloaded / RUN_FILE).is_file() else None
    return downloaded, task


def _run(args: argparse.Namespace) -> int:
    from vt_robosuite.app import report, rollout
    from vt_robosuite.app.policy_io import load_pretrained_policy
    from vt_robosuite.app.tasks import make_env, resolve_task

    if args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    policy_dir, trained_task = resolve_policy_dir(args.policy_path, args.revision)
    task = resolve_task(args.task or trained_task or "DoorOpen-v0")
    out = args.json or Path(f"eval-{task}-{args.occlusion or 'default'}-s{args.seed}.json")
    _check_writable(out)  # before the episodes: a summary that cannot be written should not cost their time
    slac = load_pretrained_policy(policy_dir, args.device)
    slac.eval()
    camera = int(slac.config.image_size)
    env = make_env(task, camera_size=camera, occlusion=args.occlusion)
    action_dim = int(env.action_space.shape[0])
    if slac.action_dim != action_dim:
        raise UsageError(f"the policy in {policy_dir} acts in {slac.action_dim} dimensions, "
                         f"task {task} needs {action_dim}")
    actor = rollout.SlacActor(slac)
    base_seed = args.seed * 100_000
    episodes = []
    try:
        if args.video is not None:
            first, written = rollout.record_episode_video(slac, task, base_seed, args.video, camera_size=camera,
                                                          occlusion=args.occlusion)
            print(f"video: {written}")
            episodes.append(first)
        for i in range(len(episodes), args.episodes):
            episodes.append(rollout.run_episode(env, base_seed + i, actor))
    finally:
        env.close()
    summary = rollout.summarize(episodes)
    low, high = summary.success_ci95
    result = {"policy": str(args.policy_path), "policy_dir": str(policy_dir), "task": task,
              "encoder": slac.config.encoder, "occlusion": args.occlusion or "default", "seed": args.seed,
              **summary.as_dict(), "hardware": report.hardware(args.device)}
    out.write_text(json.dumps(result, indent=2))
    print(f"{task} ({slac.config.encoder}, occlusion {result['occlusion']}): success rate "
          f"{summary.success_rate:.3f} ({summary.successes}/{summary.episodes}), 95% CI [{low:.3f}, {high:.3f}]; "
          f"mean return {summary.return_mean:.2f} ± {summary.return_std:.2f}; summary {out}")
    return 0


def _check_writable(path: Path) -> None:
    from vt_robosuite.app.checkpoint import describe_os_error

    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a"):
            pass
    except OSError as error:
        raise UsageError(f"--json {path}: cannot write the summary there ({describe_os_error(error)})") from None
    if not existed:
        path.unlink()
