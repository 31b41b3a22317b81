"""Success rate of each scripted expert over seeded episodes (default 50 per task, default occlusion).

    uv run python benchmarks/expert_success.py [--episodes 50] [--occlusion low] [--noise 0.1] [--tasks DoorOpen-v0 ...]

``--noise``: Gaussian action noise (std), as `--demos expert:N` records its demonstrations with (0.1).

Prints one line per task and, last, one JSON object {task: rate}.
"""

from __future__ import annotations

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse
import json
import time

import numpy as np

from vt_robosuite.envs.experts import make_expert
from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--occlusion", default=DEFAULT_OCCLUSION)
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    p.add_argument("--noise", type=float, default=0.0, help="action noise std (the demonstrations': 0.1)")
    p.add_argument("--tasks", nargs="*", default=list(vt_robosuite.TASK_IDS))
    args = p.parse_args()
    rates = {}
    for task_id in args.tasks:
        env = vt_robosuite.make(task_id, occlusion=args.occlusion)
        expert = make_expert(env, noise=args.noise, seed=args.seed)
        wins, lengths, t0 = 0, [], time.perf_counter()
        for ep in range(args.episodes):
            obs, info = env.reset(seed=args.seed + ep)
            expert.reset()
            steps, done = 0, False
            while not done:
                obs, _, terminated, truncated, info = env.step(expert.act(obs))
                steps += 1
                done = terminated or truncated
            wins += bool(info["is_success"])
            lengths.append(steps)
        env.close()
        rates[task_id] = wins / args.episodes
        print(
            f"{task_id:18s} success {wins}/{args.episodes} = {rates[task_id]:.2f}  "
            f"mean episode length {np.mean(lengths):.1f} steps  ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
    print(json.dumps(rates))


if __name__ == "__main__":
    main()
