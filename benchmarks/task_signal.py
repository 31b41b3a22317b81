"""How much learning signal each task gives a random policy, and what its scripted expert achieves.

    uv run python benchmarks/task_signal.py [--episodes 200] [--expert-episodes 50] [--tasks DoorOpen-v0 ...]

For each task: ``--episodes`` training episodes of uniform random actions (with the curriculum where the task has
one: DoorOpen's partly open door), each up to the 200-step time limit, and counts

  * ``contact``: episodes with at least one contact step (``info["contact"]``: wrist force > 15 N);
  * ``half``: episodes that reach half the success criterion at some step: DoorOpen angle > 0.29 rad (half of
    0.58); PegInsertion peg tip within the hole's radius of its axis (over the hole); Push cube moved > 3 cm
    closer to the target; Pick cube lifted > 2.5 cm (half of 5 cm);
  * ``random_success``: episodes that succeed;

and ``expert_success``: the scripted expert's success rate over ``--expert-episodes`` seeded evaluation episodes
(no curriculum). Last line: one JSON object {task: {...}}; also written to results/task_signal.json (with the
commit, machine, library versions and command).
"""

from __future__ import annotations

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse

import numpy as np
from tqdm import tqdm

from results_file import report
from vt_robosuite.envs.experts import make_expert

CURRICULUM_TASKS = {"DoorOpen-v0"}


def _half_criterion(task_id: str):
    """task_id -> (start(task) -> state, reached(task, info, state) -> bool)."""
    if task_id == "DoorOpen-v0":
        from vt_robosuite.envs.door_open import ANGLE_THRESHOLD

        return (lambda t: None), (lambda t, info, s: info["door_angle"] > ANGLE_THRESHOLD / 2)
    if task_id == "PegInsertion-v0":
        from vt_robosuite.envs.peg_insertion import HOLE_RADIUS

        return (lambda t: None), (lambda t, info, s: info["xy_error"] < HOLE_RADIUS)
    if task_id == "Push-v0":
        return (lambda t: t.cube_to_target()), (lambda t, info, s: s - info["cube_to_target"] > 0.03)
    if task_id == "Pick-v0":
        from vt_robosuite.envs.pick import LIFT_THRESHOLD

        return (lambda t: None), (lambda t, info, s: info["lift"] > LIFT_THRESHOLD / 2)
    raise ValueError(f"no half criterion for {task_id!r}")


def random_signal(task_id: str, episodes: int, seed: int) -> dict:
    env = vt_robosuite.make(task_id, curriculum=task_id in CURRICULUM_TASKS)
    task = env.unwrapped.sim_env
    start, reached = _half_criterion(task_id)
    rng = np.random.default_rng(seed)
    contact = half = success = 0
    for ep in tqdm(range(episodes), desc=f"{task_id} random", leave=False):
        _, info = env.reset(seed=seed + ep)
        state = start(task)
        c, h = False, bool(reached(task, info, state))
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            c |= info["contact"]
            h |= reached(task, info, state)
            done = terminated or truncated
        contact += c
        half += h
        success += bool(info["is_success"])
    env.close()
    return {"contact": contact / episodes, "half": half / episodes, "random_success": success / episodes}


def expert_rate(task_id: str, episodes: int, seed: int) -> float:
    env = vt_robosuite.make(task_id)
    expert = make_expert(env)
    wins = 0
    for ep in tqdm(range(episodes), desc=f"{task_id} expert", leave=False):
        obs, info = env.reset(seed=seed + ep)
        expert.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            done = terminated or truncated
        wins += bool(info["is_success"])
    env.close()
    return wins / episodes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=200, help="random-policy training episodes per task")
    p.add_argument("--expert-episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    p.add_argument("--tasks", nargs="*", default=list(vt_robosuite.TASK_IDS))
    args = p.parse_args()
    out = {}
    for task_id in args.tasks:
        row = random_signal(task_id, args.episodes, args.seed)
        row["expert_success"] = expert_rate(task_id, args.expert_episodes, args.seed)
        row["episodes"], row["expert_episodes"] = args.episodes, args.expert_episodes
        row["curriculum"] = task_id in CURRICULUM_TASKS
        out[task_id] = row
        print(f"{task_id:18s} contact {row['contact']:.2f}  half {row['half']:.2f}  random success "
              f"{row['random_success']:.2f}  expert {row['expert_success']:.2f}", flush=True)
    report("task_signal", out)


if __name__ == "__main__":
    main()
