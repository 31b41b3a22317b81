"""What DoorOpen's curriculum (training episodes start partly open, U(0, 0.6) rad) teaches: random actions against
backing away, with and without it.

    uv run python benchmarks/door_curriculum.py [--episodes 40] [--seed 0]

For each start (``closed``: the evaluation's; ``curriculum``: the original's training starts), ``--episodes``
seeded episodes of two policies up to the 200-step time limit:

  * ``random``: uniform random actions (SLAC's initial collection);
  * ``back_away``: the constant action (-1, -1, 0), towards the robot and the hinge side, to the workspace box's
    corner away from the handle (where a SLAC actor trained with the curriculum ended up);

and reports each one's success rate and mean return, and for the random policy the share of episodes whose door
ended more than 0.1 rad more closed than it started (``pushed_shut``). A curriculum under which backing away earns
more than random exploration rewards leaving the door alone, and that never opens a closed one.

Last line: one JSON object; also written to results/door_curriculum.json (with the commit, machine and command).
"""

from __future__ import annotations

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse

import numpy as np
from tqdm import tqdm

from results_file import report

BACK_AWAY = np.array([-1.0, -1.0, 0.0], dtype=np.float32)
PUSHED_SHUT = 0.1  # rad


def run(curriculum: bool, policy: str, episodes: int, seed: int) -> dict:
    env = vt_robosuite.make("DoorOpen-v0", curriculum=curriculum, camera_size=16)  # the image is not used
    rng = np.random.default_rng(seed)
    returns, successes, shut = [], 0, 0
    for ep in tqdm(range(episodes), desc=f"{'curriculum' if curriculum else 'closed'} {policy}", leave=False):
        _, info = env.reset(seed=seed + ep)
        start_angle, episode_return, done = info["door_angle"], 0.0, False
        while not done:
            action = rng.uniform(-1, 1, 3).astype(np.float32) if policy == "random" else BACK_AWAY
            _, reward, terminated, truncated, info = env.step(action)
            episode_return += reward
            done = terminated or truncated
        returns.append(episode_return)
        successes += bool(info["is_success"])
        shut += info["door_angle"] < start_angle - PUSHED_SHUT
    env.close()
    row = {"success": successes / episodes, "return_mean": round(float(np.mean(returns)), 1)}
    if policy == "random":
        row["pushed_shut"] = shut / episodes
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i (the same starts for both policies)")
    args = p.parse_args()
    out = {"episodes": args.episodes}
    for start, curriculum in (("closed", False), ("curriculum", True)):
        out[start] = {policy: run(curriculum, policy, args.episodes, args.seed) for policy in ("random", "back_away")}
        r, b = out[start]["random"], out[start]["back_away"]
        print(f"{start:10s} random: success {r['success']:.2f}, return {r['return_mean']:.1f}, pushed shut "
              f"{r['pushed_shut']:.2f} | back away: success {b['success']:.2f}, return {b['return_mean']:.1f}",
              flush=True)
    report("door_curriculum", out)


if __name__ == "__main__":
    main()
