"""`vt-slac train`: online SLAC in a vt_robosuite task. No flags = the README's main job (DoorOpen-v0, fusion, cpu-quick)."""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
from pathlib import Path

from vt_robosuite.app.schedule import PRESETS
from vt_robosuite.app.tasks import UsageError, valid_encoders

DEFAULTS = {"task": "DoorOpen-v0", "encoder": "fusion", "seed": 0, "preset": "cpu-quick"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # Defaults are None so that --resume can tell which flags the user actually gave.
    parser.add_argument("--task", help=f"task name (default {DEFAULTS['task']}; ToyReach-v0 is a fast numpy toy)")
    parser.add_argument("--encoder", help=f"one of {', '.join(valid_encoders())} (default {DEFAULTS['encoder']})")
    parser.add_argument("--seed", type=int, help="seed (default 0)")
    parser.add_argument("--steps", type=int, help="total env steps (default: the preset's)")
    parser.add_argument("--preset", help=f"one of {', '.join(PRESETS)} (default {DEFAULTS['preset']})")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<task>-<encoder>-s<seed>-<time>/)")
    parser.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: cpu, or the resumed run's)")
    parser.add_argument("--resume", type=Path, metavar="DIR",
                        help="continue a run: its folder (latest checkpoint) or one checkpoint folder")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a schedule or SlacConfig field, e.g. --set eval_episodes=20 "
                             "--set slac.ac_batch_size=64 (repeatable)")
    parser.add_argument("--demos", metavar="SOURCE",
                        help="demonstrations mixed into every batch: expert:N (N scripted-expert episodes), a dataset "
                             "recorded with `vt-slac record` (its folder or Hub id USER/NAME) or none (the paper's "
                             "SLAC); default: the preset's (cpu-quick: expert:20, others: none)")
    parser.add_argument("--init", metavar="POLICY",
                        help="start from a pretrained vt_slac policy (a folder with config.json + model.safetensors, "
                             "e.g. from lerobot-train, or a Hub id USER/NAME): its weights, and its model fields "
                             "(encoder, sizes, image size); training settings stay the run's")
    parser.add_argument("--wandb", action="store_true", help="also log to Weights & Biases (if installed)")
    parser.add_argument("--threads", type=int, help="torch CPU threads (default: the idle cores, by load average; oversubscribed OpenMP "
                        "threads slow updates down by an order of magnitude)")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar (for logs)")


class StoppedDuringSetup(KeyboardInterrupt):
    """SIGTERM before the trainer's own handler is in place (imports, env creation, loading): stop as Ctrl-C does."""


def _stop_during_setup(signum, frame) -> None:
    raise StoppedDuringSetup(signal.Signals(signum).name)


def run(args: argparse.Namespace) -> int:
    from vt_robosuite.app.report import mark_command_start

    mark_command_start()  # the time budget counts from here (imports and env creation included)
    # from the first moment: a SIGTERM during set-up unwinds (a fresh run's folder is then cleared), and the
    # trainer's own handler, once installed, saves a checkpoint instead
    previous = signal.signal(signal.SIGTERM, _stop_during_setup)
    try:
        return _run(args)  # usage, checkpoint and Hub errors become exit codes in cli.main
    except StoppedDuringSetup as stop:
        print(f"vt-slac train: stopped by {stop} during set-up, before any checkpoint", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    import torch

    from vt_robosuite.app import checkpoint as ckpt
    from vt_robosuite.app.run_config import RUN_FILE, build_run_config, default_run_dir, write_run_config
    from vt_robosuite.app.run_lock import run_lock
    from vt_robosuite.app.trainer import Trainer

    if args.demos is not None:  # the same as --set schedule.demos=SOURCE (so --resume checks it like one)
        args.overrides = [*args.overrides, f"schedule.demos={args.demos}"]
    if args.threads is not None and args.threads < 1:
        raise UsageError(f"--threads must be >= 1, got {args.threads}")
    torch.set_num_threads(args.threads or auto_threads())
    if args.resume is not None and args.init is not None:
        raise UsageError("--init starts a new run from a policy; --resume continues a run from its checkpoint: "
                         "use one of them")
    if args.resume is not None:
        # Checked read-only first (a refusal writes nothing), then again under the run folder's lock: another
        # process may have moved the run on in between.
        checkpoint, config = _resume_target(args, quiet=False)
        run_dir = checkpoint.parent.parent
        with run_lock(run_dir, "--resume"):
            checkpoint, config = _resume_target(args, quiet=True)
            loaded = ckpt.load_checkpoint(checkpoint, device=config.device)
            write_run_config(config, run_dir)
            trainer = Trainer(config, run_dir, resume=loaded, progress=not args.no_progress)
            print(f"resuming {run_dir} from {checkpoint.name} at {trainer.counters.env_steps} env steps")
            return trainer.train()

    init = _load_init(args.init) if args.init is not None else None
    encoder = args.encoder or (init.config.encoder if init is not None else DEFAULTS["encoder"])
    config = build_run_config(
        args.task or DEFAULTS["task"], encoder,
        DEFAULTS["seed"] if args.seed is None else args.seed, args.preset or DEFAULTS["preset"],
        args.device or "cpu", args.steps, args.overrides, args.wandb,
        init=None if init is None else (args.init, init.config.to_dict()),
    )
    _check_device(config.device)
    _check_wandb(config.wandb)
    _check_demo_dataset(config)
    if init is not None:
        _check_init_fits(args.init, init, config.task)
    run_dir = args.out or default_run_dir(config)
    if (run_dir / RUN_FILE).exists():
        raise UsageError(f"{run_dir} already holds a run; continue it with --resume {run_dir} or pick another --out")
    with run_lock(run_dir, "--out"):
        if (run_dir / RUN_FILE).exists():  # made by another process since the check above
            raise UsageError(f"{run_dir} already holds a run; continue it with --resume {run_dir} or pick another --out")
        before = {path.name for path in run_dir.iterdir()}
        status = 1
        try:
            try:
                write_run_config(config, run_dir)
            except OSError as error:
                raise UsageError(f"--out {run_dir}: cannot write the run folder: "
                                 f"{ckpt.describe_os_error(error)}") from None
            print(f"run folder: {run_dir}")
            if init is not None:
                print(f"starting from {args.init} ({init.config.encoder}, {int(init.num_updates)} updates)")
            status = Trainer(config, run_dir, init=init, progress=not args.no_progress).train()
            return status
        finally:
            if status != 0:
                _clear_if_nothing_saved(run_dir, before)


def _clear_if_nothing_saved(run_dir: Path, before: set[str]) -> None:
    """A run that failed or was stopped before its first checkpoint leaves nothing to resume: what it wrote is
    removed (what the folder held before stays), so that the same --out starts it again."""
    from vt_robosuite.app import checkpoint as ckpt
    from vt_robosuite.app.run_lock import LOCK_FILE

    try:
        ckpt.find_checkpoint(run_dir, quiet=True)
        return  # resumable: --resume takes it over
    except ckpt.CheckpointError:
        pass
    for path in run_dir.iterdir():
        if path.name not in before and path.name != LOCK_FILE:
            shutil.rmtree(path, ignore_errors=True) if path.is_dir() and not path.is_symlink() else path.unlink()
    print(f"vt-slac train: nothing of this run was checkpointed; cleared what it wrote in {run_dir}, so the same "
          "--out starts it again", file=sys.stderr)


def _resume_target(args: argparse.Namespace, quiet: bool):
    """(checkpoint folder, run config with --steps / --device applied) for `--resume`, every flag checked."""
    from vt_robosuite.app import checkpoint as ckpt
    from vt_robosuite.app.run_config import check_resume_flags, read_run_config

    if args.out is not None:
        raise UsageError("--resume continues a run in its own folder; --out cannot be combined with it")
    if not args.resume.is_dir():
        raise UsageError(f"--resume {args.resume}: no such folder")
    checkpoint = ckpt.find_checkpoint(args.resume, quiet=quiet)
    config = read_run_config(checkpoint.parent.parent)
    check_resume_flags(config, task=args.task, encoder=args.encoder, seed=args.seed, preset=args.preset,
                       overrides=args.overrides)
    done = (ckpt.manifest_meta(checkpoint) or {}).get("env_steps")
    if args.steps is not None:
        if isinstance(done, int) and args.steps < done:
            raise UsageError(f"--steps {args.steps}: the run is already at {done} env steps ({checkpoint.name}); "
                             f"pass --steps {done} or more to continue it. Nothing was written.")
        config.schedule.total_env_steps = args.steps
    if args.device is not None:
        config.device = args.device
    _check_device(config.device)
    _check_wandb(config.wandb)
    return checkpoint, config


def auto_threads() -> int:
    """All cores on an idle machine, fewer when others are busy: torch's OpenMP threads spin-wait, and on
    oversubscribed cores an update gets ~10-50x slower than with a single thread."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, round(cores - os.getloadavg()[0])))


def _load_init(source: str):
    """The SLAC module of the `--init` policy: a local folder, or a Hub model repo (downloaded)."""
    from vt_robosuite.app.hub import resolve_pretrained_path
    from vt_robosuite.app.policy_io import load_pretrained_policy

    try:
        path = resolve_pretrained_path(source)
    except FileNotFoundError as error:
        raise UsageError(f"--init {source}: {error}") from None
    return load_pretrained_policy(path)  # a CheckpointError (exit 2) names what is wrong with the folder


def _check_init_fits(source: str, policy, task: str) -> None:
    from vt_robosuite.envs.registration import task_spec

    _, history_len, action_dim = task_spec(task).shapes
    if (policy.action_dim, policy.wrench_history_len) != (action_dim, history_len):
        raise UsageError(f"--init {source}: the policy acts in {policy.action_dim} dimensions from "
                         f"{policy.wrench_history_len} wrench samples per step; {task} has {action_dim} and "
                         f"{history_len}")


def _check_demo_dataset(config) -> None:
    """Before the run folder exists: a `--demos` dataset is found (downloaded from the Hub if need be) and fits
    the run (task, image size, shapes)."""
    from vt_robosuite.app.demos import DATASET, check_dataset, parse_demos, resolve_dataset

    source = parse_demos(config.schedule.demos, config.task)
    if source.kind == DATASET:
        root = resolve_dataset(source.dataset)
        check_dataset(root, source.dataset, config.task, config.schedule.camera_size)
        from vt_robosuite.app.demos import load_dataset_demos

        try:  # read end to end, videos decoded: a damaged file is refused here, not after the run folder exists
            load_dataset_demos(root)
        except Exception as error:  # noqa: BLE001 - parquet, video and datasets errors alike
            raise UsageError(f"--demos {source.dataset}: the dataset at {root} could not be read "
                             f"({type(error).__name__}: {error})") from None


def _check_wandb(wanted: bool) -> None:
    """Before the run folder exists: a missing wandb is a usage error, not a traceback after set-up."""
    import importlib.util

    if wanted and importlib.util.find_spec("wandb") is None:
        raise UsageError("--wandb: wandb is not installed in this environment (uv sync --extra wandb, or "
                         "uv run --with wandb vt-slac train ...)")


def _check_device(device: str) -> None:
    import torch

    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UsageError(f"--device {device}: CUDA is not available on this machine (use --device cpu)")
    if not (device == "cpu" or device.startswith("cuda")):
        raise UsageError(f"--device {device}: expected cpu, cuda or cuda:N")
