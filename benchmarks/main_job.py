"""The README's main job, measured: `vt-slac train` on its defaults, then `vt-slac eval` of its checkpoint on 20
closed-door episodes; writes results/main_job.json and redraws the README's figures from the run.

    uv run python benchmarks/main_job.py                      # run the main job into runs/main_job, then report
    uv run python benchmarks/main_job.py --run runs/main_job  # report a finished run (no training)

``results/main_job.json`` holds the run's own summary (wall clock of the whole process, set-up included; env
steps; the final evaluation and the random baseline of the same run), the 20-episode evaluation with its 95 %
Wilson interval, and the commit, machine and versions. The run's curve, a frame of its evaluation video and the
video go to docs/images/training/.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_file import ROOT, write_result

IMAGES = ROOT / "docs" / "images" / "training"
EVAL_EPISODES = 20


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "vt_robosuite.app.cli", *args]


def video_frame(video: Path, out: Path, index: int) -> None:
    import av
    from PIL import Image

    with av.open(str(video)) as container:
        for i, frame in enumerate(container.decode(video=0)):
            if i == index:
                Image.fromarray(frame.to_ndarray(format="rgb24")).save(out)
                return
    raise ValueError(f"{video} has fewer than {index + 1} frames")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, help="a finished main-job run folder to report (default: run one)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "main_job", help="run folder when running")
    parser.add_argument("--frame", type=int, default=4, help="which video frame the README shows")
    parser.add_argument("--no-figures", action="store_true", help="do not copy the figures into docs/")
    args = parser.parse_args()

    run_dir = args.run
    if run_dir is None:
        run_dir = args.out
        started = time.monotonic()
        subprocess.run(cli("train", "--out", str(run_dir), "--no-progress"), check=True)
        print(f"main job: {time.monotonic() - started:.0f} s")
    summary = json.loads((run_dir / "summary.json").read_text())
    run = json.loads((run_dir / "run.json").read_text())
    eval_json = run_dir / f"eval-{EVAL_EPISODES}.json"
    subprocess.run(cli("eval", "--policy.path", str(run_dir), "--episodes", str(EVAL_EPISODES), "--json",
                       str(eval_json)), check=True)
    evaluation = json.loads(eval_json.read_text())
    figures = {
        "train_command": "uv run vt-slac train",
        "eval_command": f"uv run vt-slac eval --policy.path RUN --episodes {EVAL_EPISODES}",
        "task": summary["task"], "encoder": summary["encoder"], "preset": run["preset"],
        "demos": run["schedule"]["demos"],
        "process_wall_time_s": summary["process_wall_time_s"],
        "stopped_by_time_budget": summary["stopped_by_time_budget"],
        "counters": summary["counters"], "target_env_steps": summary["target_env_steps"],
        "final_eval": summary["final_eval"], "random_baseline": summary["random_baseline"],
        "eval_20": evaluation, "hardware": summary["hardware"],
        # the code that trained (with --run, a run made earlier: the file's own commit is the report's)
        "run_commit": summary.get("commit"),
    }
    path = write_result("main_job", figures)
    print(f"wrote {path}")
    if not args.no_figures:
        IMAGES.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run_dir / "curve.png", IMAGES / "main_job_curve.png")
        video = run_dir / "eval_episode.mp4"
        if video.is_file():
            shutil.copyfile(video, IMAGES / "main_job_episode.mp4")
            video_frame(video, IMAGES / "main_job_episode_frame.png", args.frame)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
