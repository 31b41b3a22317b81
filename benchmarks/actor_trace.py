"""What a trained run's deterministic actor does, step by step, on its evaluation episodes.

    uv run python benchmarks/actor_trace.py RUN_DIR [--episodes 4] [--every 10] [--name actor_trace]

Loads the run's latest checkpoint and plays ``--episodes`` of its evaluation seeds (the ones every evaluation of
the run used), printing every ``--every``-th step: the action, the hand's position relative to its start, and the
task's info (e.g. PegInsertion's ``xy_error`` and ``depth``, DoorOpen's ``door_angle``). A success curve says how
often the actor succeeds; this says where it goes instead when it does not (a corner, a constant action, an
oscillation).

Last line: one JSON object, each episode's length, success, mean action, the hand's last offset from its
start and the last step's info; also written to results/<name>.json (with the commit, machine and command).
"""

from __future__ import annotations

import vt_robosuite  # noqa: F401 - first: sets MUJOCO_GL before MuJoCo loads

# isort: split

from pathlib import Path

import numpy as np

from results_file import report, run_dir_parser
from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.rollout import SlacActor, eval_seed
from vt_robosuite.app.run_config import read_run_config
from vt_robosuite.app.tasks import make_env


def _scalars(info: dict) -> dict:
    return {k: round(float(v), 4) for k, v in info.items() if np.ndim(v) == 0 and not isinstance(v, str)}


def trace(run_dir: Path, episodes: int, every: int) -> list[dict]:
    config = read_run_config(run_dir)
    slac = ckpt.load_checkpoint(run_dir, with_replay=False).slac
    actor = SlacActor(slac, deterministic=True)
    env = make_env(config.task, camera_size=config.schedule.camera_size)
    hand = env.unwrapped.sim_env
    summaries = []
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=eval_seed(config.seed) + i)
            history = actor.new_history()
            history.reset(obs)
            start, actions = hand.eef_pos.copy(), []
            for t in range(10_000):  # the task's time limit ends it
                action = actor(history)
                obs, _, terminated, truncated, info = env.step(action)
                history.append(action, obs)
                actions.append(action)
                done = terminated or truncated
                if t % every == 0 or done:
                    moved = (hand.eef_pos - start) * 100
                    print(f"episode {i} step {t:3d}  action {np.array2string(action, precision=2, sign='+')}  "
                          f"hand - start [cm] {np.array2string(moved, precision=1, sign='+')}  {_scalars(info)}")
                if done:
                    break
            summaries.append({"seed": eval_seed(config.seed) + i, "steps": t + 1,
                              "success": bool(info.get("is_success", False)),
                              "mean_action": [round(float(a), 2) for a in np.mean(actions, axis=0)],
                              "hand_moved_cm": [round(float(d), 1) for d in (hand.eef_pos - start) * 100],
                              "last_info": _scalars(info)})
    finally:
        env.close()
    return summaries


def main(argv: list[str] | None = None) -> int:
    parser = run_dir_parser(__doc__, episodes=4, name="actor_trace")
    parser.add_argument("--every", type=int, default=10, help="print every N-th step (and the last)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.every < 1:
        parser.error("--episodes and --every must be >= 1")
    report(args.name, {"run": args.run_dir.name, "episodes": trace(args.run_dir, args.episodes, args.every)})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
