"""Render one image per task into docs/images/tasks/<task>.png, and the occlusion levels of one task into
docs/images/tasks/<task>_occlusion.png.

    uv run python benchmarks/render_task_images.py [--out docs/images/tasks] [--seed 0]
                                                   [--occlusion-task DoorOpen-v0] [--occlusion-size 64]

Each task image: left, the 84x84 ``pixels`` observation (default occlusion), enlarged 3x with nearest-neighbour so
its pixels stay visible; right, ``env.render()`` (256x256 video frame from a wider camera: full visual meshes, shadows),
both taken mid-episode while the scripted expert works on the task. The occlusion image: the first ``pixels`` of
episodes on seeds 0-3 (columns) at each occlusion level (rows: none, low, high), at the size the cpu-learn grid
trains that task on, enlarged 3x.
"""

from __future__ import annotations

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse
import pathlib

import imageio.v2 as imageio
import numpy as np

from vt_robosuite.envs.experts import make_expert

# expert steps before the snapshot: the hand at the contact
SNAP_STEP = {"Push-v0": 45, "DoorOpen-v0": 34, "Pick-v0": 30, "PegInsertion-v0": 16}


def render_task(task_id: str, seed: int = 0) -> np.ndarray:
    env = vt_robosuite.make(task_id, render_mode="rgb_array")
    try:
        expert = make_expert(env)
        obs, _ = env.reset(seed=seed)
        expert.reset()
        for _ in range(SNAP_STEP.get(task_id, 20)):
            obs, _, terminated, truncated, _ = env.step(expert.act(obs))
            if terminated or truncated:
                break
        small = np.repeat(np.repeat(obs["pixels"], 3, axis=0), 3, axis=1)  # 252x252
        frame = env.render()[2:254, 2:254]
        gap = np.full((252, 6, 3), 255, dtype=np.uint8)
        return np.concatenate([small, gap, frame], axis=1)
    finally:
        env.close()


def render_occlusion_levels(task_id: str, size: int, seeds=range(4)) -> np.ndarray:
    from vt_robosuite.envs.occluders import OCCLUSION_LEVELS

    rows = []
    for level in OCCLUSION_LEVELS:
        env = vt_robosuite.make(task_id, camera_size=size, occlusion=level)
        try:
            rows.append(np.concatenate([env.reset(seed=seed)[0]["pixels"] for seed in seeds], axis=1))
        finally:
            env.close()
    image = np.concatenate(rows, axis=0)
    return np.repeat(np.repeat(image, 3, axis=0), 3, axis=1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="docs/images/tasks")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--occlusion-task", default="DoorOpen-v0")
    p.add_argument("--occlusion-size", type=int, default=64)
    args = p.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for task_id in vt_robosuite.TASK_IDS:
        path = out / f"{task_id.split('-')[0].lower()}.png"
        imageio.imwrite(path, render_task(task_id, args.seed))
        print(path)
    path = out / f"{args.occlusion_task.split('-')[0].lower()}_occlusion.png"
    imageio.imwrite(path, render_occlusion_levels(args.occlusion_task, args.occlusion_size))
    print(path)


if __name__ == "__main__":
    main()
