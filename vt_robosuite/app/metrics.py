"""Run logs: CSV files (the curve's source of truth), TensorBoard, and wandb when asked for."""

from __future__ import annotations

import csv
import os
from pathlib import Path

EVAL_CSV = "metrics.csv"  # one row per evaluation: the learning curve
TRAIN_CSV = "train_episodes.csv"  # one row per training episode, with the latest losses
# an evaluation's row: the deterministic policy (the curve), the sampled one on the same seeds, the training
# episodes since the previous evaluation, the critics' value of the first action against the discounted return
# received, and the learner's state (docs/training.md, "Reading a run's diagnostics")
EVAL_COLUMNS = ("env_steps", "episodes", "model_updates", "actor_critic_updates", "wall_time_s",
                "eval_success_rate", "eval_return_mean", "eval_return_std", "eval_score", "eval_episodes",
                "stochastic_success_rate", "stochastic_return_mean", "stochastic_episodes",
                "train_success_rate", "train_episodes", "start_q", "start_return",
                "alpha", "entropy", "critic_loss", "q", "terminal_fraction")
TRAIN_COLUMNS = ("env_steps", "episodes", "model_updates", "actor_critic_updates", "wall_time_s",
                 "episode_return", "episode_success", "episode_length", "phase",
                 "model_loss", "kl", "image_nll", "reward_nll", "alignment", "contact", "critic_loss", "actor_loss",
                 "alpha", "entropy", "q", "terminal_fraction")


class CsvLog:
    """Append-only CSV with a fixed header; extra keys are ignored, missing ones left empty."""

    def __init__(self, path: Path, columns: tuple[str, ...]):
        self.path, self.columns = Path(path), columns
        if not self.path.exists():
            with open(self.path, "w", newline="") as handle:
                csv.writer(handle).writerow(columns)

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as handle:
            csv.DictWriter(handle, self.columns, extrasaction="ignore").writerow(
                {k: _format(row.get(k)) for k in self.columns})
            handle.flush()
            os.fsync(handle.fileno())

    def truncate_after(self, env_steps: int) -> None:
        """Drop rows logged after a checkpoint (a resume replays those steps; the curve must not count them twice)."""
        rows = read_csv(self.path)
        kept = [r for r in rows if int(float(r["env_steps"])) <= env_steps]
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(kept)
        os.replace(tmp, self.path)


def _format(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


class RunLogger:
    """Fans scalars out to the CSV files, TensorBoard, and optionally wandb."""

    def __init__(self, run_dir: Path, resume_env_steps: int | None, use_wandb: bool = False, run_name: str = "",
                 config: dict | None = None):
        self.eval_csv = CsvLog(run_dir / EVAL_CSV, EVAL_COLUMNS)
        self.train_csv = CsvLog(run_dir / TRAIN_CSV, TRAIN_COLUMNS)
        if resume_env_steps is not None:
            self.eval_csv.truncate_after(resume_env_steps)
            self.train_csv.truncate_after(resume_env_steps)
        from torch.utils.tensorboard import SummaryWriter

        # purge_step hides events a killed run logged after its last checkpoint.
        self.tb = SummaryWriter(str(run_dir / "tb"), purge_step=resume_env_steps)
        self.wandb = None
        if use_wandb:
            import hashlib

            import wandb  # vt-slac train checks it is installed before the run folder is made

            # a stable id per run folder: a resume (after a crash too) continues the same wandb run
            run_id = f"{run_dir.name}-{hashlib.sha1(str(run_dir.resolve()).encode()).hexdigest()[:8]}"
            self.wandb = wandb.init(project="vt-robosuite", name=run_name, id=run_id, config=config, resume="allow",
                                    dir=str(run_dir))

    def scalars(self, prefix: str, values: dict, step: int) -> None:
        numeric = {k: float(v) for k, v in values.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
        for key, value in numeric.items():
            self.tb.add_scalar(f"{prefix}/{key}", value, step)
        if self.wandb is not None:
            self.wandb.log({f"{prefix}/{k}": v for k, v in numeric.items()}, step=step)

    def evaluation(self, counters: dict, evaluation, losses: dict) -> None:
        """One evaluation (a ``rollout.Evaluation``) at ``counters``, with the latest losses: its row of the curve
        and its scalars, flushed at once."""
        shown, sampled = evaluation.deterministic, evaluation.stochastic
        interval = counters.get("interval_episodes", 0)
        row = {**counters, **losses, "eval_success_rate": shown.success_rate, "eval_return_mean": shown.return_mean,
               "eval_return_std": shown.return_std, "eval_score": shown.score, "eval_episodes": shown.episodes,
               "start_q": evaluation.start_q, "start_return": evaluation.start_return, "train_episodes": interval,
               "train_success_rate": counters["interval_successes"] / interval if interval else None}
        if sampled is not None:
            row.update(stochastic_success_rate=sampled.success_rate, stochastic_return_mean=sampled.return_mean,
                       stochastic_episodes=sampled.episodes)
        self.eval_csv.append(row)
        scalars = evaluation.scalars()
        if row["train_success_rate"] is not None:
            scalars["train_success_rate"] = row["train_success_rate"]
        self.scalars("eval", scalars, counters["env_steps"])
        self.flush()

    def episode(self, counters: dict, episode_return: float, success: bool, length: int, phase: str,
                losses: dict) -> None:
        """One training episode at ``counters`` with the latest losses: its row and its scalars."""
        self.train_csv.append({**counters, "episode_return": episode_return, "episode_success": int(success),
                               "episode_length": length, "phase": phase, **losses})
        self.scalars("train", {"episode_return": episode_return, "episode_success": float(success), **losses},
                     counters["env_steps"])

    def flush(self) -> None:
        self.tb.flush()

    def close(self) -> None:
        self.tb.close()
        if self.wandb is not None:
            self.wandb.finish()
