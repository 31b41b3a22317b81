"""How well a trained run's encoder features locate the hand: a linear probe, against an untrained encoder's.

    uv run python benchmarks/feature_probe.py RUN_DIR [--episodes 40] [--steps 100] [--name feature_probe]

SLAC's actor sees only the encoder's features of its last frames. Where a task needs the hand's x-y read from the
image (PegInsertion starts anywhere over the workspace), an actor can only be as precise as those features are.
This plays ``--episodes`` episodes of uniform random actions (seeds apart from training's and evaluation's),
encodes each frame (by itself: an encoder's feature of a frame depends on that frame alone) with the run's latest
checkpoint and with a freshly initialised encoder of the same config, and
fits a ridge regression (standardised features, lambda 1) from each to the hand's position, on the first 70 % of
the episodes; the figures are the remaining episodes' R^2 and RMSE (cm) per axis, beside the position's spread.

Last line: one JSON object; also written to results/<name>.json (with the commit, machine and command).
"""

from __future__ import annotations

import vt_robosuite  # noqa: F401 - first: sets MUJOCO_GL before MuJoCo loads

# isort: split

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from results_file import report, run_dir_parser
from vt_robosuite.app import checkpoint as ckpt
from vt_robosuite.app.run_config import read_run_config
from vt_robosuite.app.tasks import make_env
from vt_slac import constants as C
from vt_slac.algorithm import SLAC

PROBE_SEED = 900_000  # episodes of their own: training and evaluation seeds are far below
TRAIN_FRACTION = 0.7
RIDGE = 1.0


def collect(run_dir: Path, episodes: int, steps: int) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Per frame: each encoder's features of it, the hand's position (m) and the episode's index."""
    config = read_run_config(run_dir)
    trained = ckpt.load_checkpoint(run_dir, with_replay=False).slac.eval()
    torch.manual_seed(0)
    untrained = SLAC(trained.config, trained.action_dim, trained.wrench_history_len, trained.precision).eval()
    encoders = {"trained": trained, "untrained": untrained}
    env = make_env(config.task, camera_size=config.schedule.camera_size)
    hand, rng = env.unwrapped.sim_env, np.random.default_rng(PROBE_SEED)
    features, positions, episode_of = {k: [] for k in encoders}, [], []
    try:
        for i in tqdm(range(episodes), desc="probe episodes", unit="ep"):
            env.reset(seed=PROBE_SEED + i)
            for _ in range(steps):
                action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
                obs, _, terminated, truncated, _ = env.step(action)
                # one frame as a (batch 1, time 1) sequence
                images = torch.from_numpy(np.ascontiguousarray(obs[C.OBS_PIXELS].transpose(2, 0, 1)))[None, None]
                wrench = torch.from_numpy(np.asarray(obs[C.OBS_WRENCH], dtype=np.float32))[None, None]
                history = torch.from_numpy(np.asarray(obs[C.OBS_WRENCH_HISTORY], dtype=np.float32))[None, None]
                with torch.no_grad():
                    for name, slac in encoders.items():
                        features[name].append(slac.encode(images, wrench, history)[0, 0].numpy())
                positions.append(hand.eef_pos.copy())
                episode_of.append(i)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return {k: np.array(v) for k, v in features.items()}, np.array(positions), np.array(episode_of)


def probe(features: np.ndarray, positions: np.ndarray, train: np.ndarray) -> dict:
    mean, std = features[train].mean(0), features[train].std(0) + 1e-6
    x = np.c_[(features - mean) / std, np.ones(len(features))]
    w = np.linalg.solve(x[train].T @ x[train] + RIDGE * np.eye(x.shape[1]), x[train].T @ positions[train])
    error = x[~train] @ w - positions[~train]
    spread = positions[~train] - positions[~train].mean(0)
    r2 = 1.0 - (error ** 2).sum(0) / (spread ** 2).sum(0)
    return {"r2_xyz": [round(float(v), 3) for v in r2],
            "rmse_cm_xyz": [round(float(v), 2) for v in np.sqrt((error ** 2).mean(0)) * 100]}


def main(argv: list[str] | None = None) -> int:
    parser = run_dir_parser(__doc__, episodes=40, name="feature_probe")
    parser.add_argument("--steps", type=int, default=100, help="random steps per episode (fewer if it ends)")
    args = parser.parse_args(argv)
    if args.episodes < 4 or args.steps < 1:
        parser.error("--episodes must be >= 4 (train and test episodes) and --steps >= 1")
    features, positions, episode_of = collect(args.run_dir, args.episodes, args.steps)
    train = episode_of < round(TRAIN_FRACTION * args.episodes)
    test_std = positions[~train].std(0) * 100
    figures = {"run": args.run_dir.name, "frames": len(positions), "test_frames": int((~train).sum()),
               "position_std_cm_xyz": [round(float(v), 2) for v in test_std],
               **{name: probe(f, positions, train) for name, f in features.items()}}
    report(args.name, figures)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
