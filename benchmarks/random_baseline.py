"""The random policy's level on a preset's evaluation episodes, on this machine.

    uv run python benchmarks/random_baseline.py [--preset cpu-learn] [--tasks DoorOpen-v0 PegInsertion-v0]
                                               [--seeds 0 1 2] [--results results/random_baseline.jsonl]

Plays, for each task and seed, exactly what a `vt-slac train --preset P --seed S` run measures before it learns: the
schedule's baseline episodes (evaluation seeds, the schedule's camera size and occlusion) under uniform actions from
the baseline's own generator. The episodes and actions are the same everywhere; only the CPU's floating-point results
differ, and contact can grow that difference into another episode, so this records which machine gave which level.
Last line: one JSON object {task: {seed: {successes, success_rate, return_mean, returns}}}; also appended as a line
of ``--results`` (with the commit, machine, library versions, command and load average), beside the runs on other
machines.
"""

from __future__ import annotations

import vt_robosuite  # noqa: F401 - first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse
import json
from pathlib import Path

import torch
from tqdm import tqdm

from results_file import RESULTS_DIR, append_figures
from vt_robosuite.app.rollout import measure_random_baseline
from vt_robosuite.app.schedule import make_schedule
from vt_robosuite.app.tasks import make_env
from vt_robosuite.envs.registration import TASKS


def measure(task: str, preset: str, seed: int) -> dict:
    schedule = make_schedule(preset, task)
    env = make_env(task, camera_size=schedule.camera_size, occlusion=schedule.occlusion)
    try:
        summary = measure_random_baseline(env, schedule, seed)
    finally:
        env.close()
    return {"successes": summary.successes, "success_rate": summary.success_rate,
            "return_mean": round(summary.return_mean, 2), "returns": summary.returns}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="cpu-learn")
    parser.add_argument("--tasks", nargs="+", default=["DoorOpen-v0", "PegInsertion-v0"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--results", type=Path, default=RESULTS_DIR / "random_baseline.jsonl")
    args = parser.parse_args()
    unknown = sorted(set(args.tasks) - set(TASKS))
    if unknown:
        parser.error(f"unknown tasks {unknown}; valid: {', '.join(TASKS)}")
    torch.set_num_threads(1)  # nothing here is a matmul worth a second thread
    cells = [(task, seed) for task in args.tasks for seed in args.seeds]
    figures: dict = {task: {} for task in args.tasks}
    for task, seed in tqdm(cells, desc="random baselines"):
        figures[task][str(seed)] = measure(task, args.preset, seed)
    path = append_figures("random_baseline", {"preset": args.preset, "levels": figures}, args.results)
    print(f"appended to {path}")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
