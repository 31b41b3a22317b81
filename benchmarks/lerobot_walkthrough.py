"""The README's LeRobot walkthrough, measured: `vt-slac record` of expert episodes, `lerobot-train --policy.type=vt_slac`
on them offline, `lerobot-eval` of its checkpoint on closed-door episodes; writes results/lerobot_walkthrough.json.

    uv run python benchmarks/lerobot_walkthrough.py [--out runs/lerobot_walkthrough] [--episodes 10]

Each step runs exactly the command the README shows (paths under --out instead of outputs/), offline
(HF_HUB_OFFLINE=1), and is timed from the outside. The result holds each command, its wall clock and the line of its
output the README quotes.
"""

from __future__ import annotations

import argparse
import ast
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_file import ROOT, write_result

BIN = Path(sys.executable).parent


def timed(command: list[str], env: dict, log: Path) -> tuple[float, str]:
    started = time.monotonic()
    result = subprocess.run(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seconds = time.monotonic() - started
    log.write_text(result.stdout)
    if result.returncode != 0:
        raise SystemExit(f"{command[0]} failed ({result.returncode}); see {log}\n{result.stdout[-3000:]}")
    return seconds, result.stdout


def shown(command: list[str]) -> str:
    return "uv run " + " ".join([Path(command[0]).name, *command[1:]])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "lerobot_walkthrough")
    parser.add_argument("--episodes", type=int, default=20, help="expert episodes to record (the README's 20)")
    parser.add_argument("--expert-noise", type=float, default=0.1, help="the README's 0.1")
    parser.add_argument("--steps", type=int, default=200, help="lerobot-train steps (the README's 200)")
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args()
    out = args.out
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    dataset, train_dir, eval_dir = out / "vt_door_expert", out / "vt_slac_door", out / "eval"

    record = [str(BIN / "vt-slac"), "record", "--task", "DoorOpen-v0", "--policy", "expert", "--episodes",
              str(args.episodes), "--expert-noise", str(args.expert_noise), "--repo-id", "local/vt_door_expert", "--root",
              str(dataset), "--no-progress"]
    record_s, text = timed(record, env, out / "record.log")
    recorded = re.search(r"recorded .*", text).group(0)

    train = [str(BIN / "lerobot-train"), "--policy.type=vt_slac", "--dataset.repo_id=local/vt_door_expert",
             f"--dataset.root={dataset}", "--env.type=vt_robosuite", "--env.task=DoorOpen-v0", f"--steps={args.steps}",
             "--batch_size=8", "--log_freq=20", f"--save_freq={args.steps}", f"--env_eval_freq={args.steps}",
             "--eval.n_episodes=2",
             "--eval.batch_size=1", "--num_workers=0", "--policy.device=cpu", "--policy.push_to_hub=false",
             f"--output_dir={train_dir}"]
    train_s, text = timed(train, env, out / "lerobot-train.log")
    train_eval = re.findall(r"'pc_success': [0-9.]+", text)

    evaluate = [str(BIN / "lerobot-eval"), f"--policy.path={train_dir}/checkpoints/last/pretrained_model",
                "--env.type=vt_robosuite", "--env.task=DoorOpen-v0", f"--eval.n_episodes={args.eval_episodes}",
                "--eval.batch_size=2", "--policy.device=cpu", f"--output_dir={eval_dir}"]
    eval_s, text = timed(evaluate, env, out / "lerobot-eval.log")
    overall = ast.literal_eval(re.findall(r"\{'avg_sum_reward'.*?\}", text)[-1])

    figures = {
        "record": {"command": shown(record), "wall_s": round(record_s, 1), "printed": recorded},
        "train": {"command": shown(train), "wall_s": round(train_s, 1),
                  "own_evaluation": train_eval[-1] if train_eval else None},
        "eval": {"command": shown(evaluate), "wall_s": round(eval_s, 1),
                 "overall": {k: overall[k] for k in ("avg_sum_reward", "avg_max_reward", "pc_success", "n_episodes")}},
    }
    path = write_result("lerobot_walkthrough", figures)
    print(f"record {record_s:.0f} s: {recorded}\nlerobot-train {train_s:.0f} s: {figures['train']['own_evaluation']}\n"
          f"lerobot-eval {eval_s:.0f} s: {figures['eval']['overall']}\nwrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
