"""Environment throughput: steps/s with camera (84x84) and wrist F/T, one process pinned to one core.

    uv run python benchmarks/env_throughput.py [--steps 400] [--core 0]

Measures, in one run:
  * each task (``vt_robosuite/<Task>-v0`` through ``gym.make``, random actions, resets included when episodes end);
  * robosuite's own ``Door`` with its default camera pipeline (``use_camera_obs=True``, ``agentview`` at 84x84,
    default offscreen renderer settings), the same OSC_POSITION controller and the same control rate (5 Hz;
    robosuite's own 2 ms physics step, so 100 physics steps per control step against our 50 of 4 ms);
  * ``gymnasium.vector.AsyncVectorEnv`` of 2 DoorOpen envs, each worker pinned to its own core, against one env;
  * DoorOpen with the compiled OSC copy (``envs/controller.FastOSC``) on the physics steps within a control step,
    against robosuite's own controller there (``robot.control(policy_step=False)``, the plain path it replaces),
    alternating, medians of 3 runs each.
Last line: one JSON object with the figures and the ratios; also appended as a line of results/env_throughput.jsonl
(with the commit, machine, library versions, command and load average), beside the earlier runs.
"""

from __future__ import annotations

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import argparse
import json
import os
import statistics
import time

import gymnasium as gym
import numpy as np

from results_file import append_figures

# The original PyBullet MiniTouch benchmark (as modified for the Visuo-Tactile Transformer), measured on this
# 2-core machine when the issue was filed; quoted, not re-measured here.
PYBULLET_STEPS_PER_S = {"DoorOpen-v0": 33.0, "PegInsertion-v0": 3.0}


def _pin(core: int | None) -> None:
    if core is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})


def bench_task(task_id: str, steps: int, warmup: int = 20, seed: int = 0) -> float:
    env = vt_robosuite.make(task_id)
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    env.reset(seed=seed)

    def run(n):
        for _ in range(n):
            a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

    run(warmup)
    t0 = time.perf_counter()
    run(steps)
    dt = time.perf_counter() - t0
    env.close()
    return steps / dt


def bench_robosuite_door(steps: int, warmup: int = 5, seed: int = 0) -> float:
    import robosuite

    from vt_robosuite.envs.controller import osc_position_config
    from vt_robosuite.envs.registration import CONTROL_FREQ

    env = robosuite.make(
        "Door",
        robots="Panda",
        controller_configs=osc_position_config(),
        use_camera_obs=True,
        camera_names="agentview",
        camera_heights=84,
        camera_widths=84,
        has_renderer=False,
        has_offscreen_renderer=True,
        control_freq=CONTROL_FREQ,
        ignore_done=True,
        seed=seed,
    )
    env.reset()
    rng = np.random.default_rng(seed)
    low, high = env.action_spec
    for _ in range(warmup):
        env.step(rng.uniform(low, high))
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(low, high))
    dt = time.perf_counter() - t0
    assert obs["agentview_image"].shape == (84, 84, 3)
    env.close()
    return steps / dt


class _RobosuiteInnerSteps:
    """Stands in for ``FastOSC``: robosuite's own controller on every physics step (the plain path)."""

    def __init__(self, env):
        self.robot = env.robots[0]
        self.arm = self.robot.arms[0]
        self._action = np.zeros(self.robot.action_dim)  # unused by robosuite when policy_step is False

    def prepare(self) -> None:
        pass

    def __call__(self) -> None:
        self.robot.control(self._action, policy_step=False)


def bench_osc(steps: int, rounds: int = 3) -> tuple[float, float]:
    """DoorOpen steps/s with the compiled OSC copy and with robosuite's controller, alternating; medians."""
    from vt_robosuite.envs import base

    compiled, plain = [], []
    for _ in range(rounds):
        compiled.append(bench_task("DoorOpen-v0", steps))
        base.FastOSC, saved = _RobosuiteInnerSteps, base.FastOSC
        try:
            plain.append(bench_task("DoorOpen-v0", steps))
        finally:
            base.FastOSC = saved
    return statistics.median(compiled), statistics.median(plain)


def _make_pinned(task_id: str, core: int):
    def thunk():
        import vt_robosuite as vr

        _pin(core)
        return vr.make(task_id)

    return thunk


def bench_vector(task_id: str, steps: int, n_envs: int = 2, rounds: int = 3, warmup: int = 50,
                 seed: int = 0) -> list[float]:
    """Env steps per second (all envs together) of an AsyncVectorEnv, worker i pinned to core i % ncpu, over
    ``rounds`` timed runs of ``steps`` vector steps (the first runs of a fresh worker are slower: warm-up first)."""
    ncpu = os.cpu_count() or 1
    fns = [_make_pinned(task_id, i % ncpu) for i in range(n_envs)]
    venv = gym.vector.AsyncVectorEnv(fns, context="spawn")
    rng = np.random.default_rng(seed)
    venv.reset(seed=seed)
    shape = venv.action_space.shape

    def run(n):
        for _ in range(n):
            venv.step(rng.uniform(-1, 1, shape).astype(np.float32))

    run(warmup)
    rates = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        run(steps)
        rates.append(n_envs * steps / (time.perf_counter() - t0))
    venv.close()
    return rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=400, help="measured steps per task")
    p.add_argument("--baseline-steps", type=int, default=60, help="measured steps of robosuite's Door")
    p.add_argument("--core", type=int, default=0, help="core the single-process measurements are pinned to")
    p.add_argument("--tasks", nargs="*", default=list(vt_robosuite.TASK_IDS))
    p.add_argument("--no-vector", action="store_true")
    p.add_argument("--no-osc", action="store_true", help="skip the compiled-OSC against robosuite's controller run")
    args = p.parse_args()

    all_cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    _pin(args.core)
    out: dict[str, float] = {}
    for task_id in args.tasks:
        out[task_id] = round(bench_task(task_id, args.steps), 1)
        print(f"{task_id:18s} {out[task_id]:7.1f} steps/s  (1 core, 84x84 camera + F/T)", flush=True)
    base = bench_robosuite_door(args.baseline_steps)
    out["robosuite_Door_default_camera"] = round(base, 1)
    print(f"{'robosuite Door':18s} {base:7.1f} steps/s  (1 core, default camera pipeline at 84x84)", flush=True)
    for task_id in args.tasks:
        out[f"ratio_{task_id.split('-')[0]}"] = round(out[task_id] / base, 2)
        print(f"ratio {task_id} / robosuite Door: {out[task_id] / base:.2f}x")
    for task_id, pb in PYBULLET_STEPS_PER_S.items():
        if task_id in out:
            print(f"{task_id} vs the original PyBullet benchmark ({pb:g} steps/s, quoted): {out[task_id] / pb:.1f}x")
    if not args.no_vector:
        # One env again, in the same minutes as the vector env, so both see the same machine load; medians of
        # three runs each, since a single short run on a shared machine can be off by 30 %.
        single = statistics.median(bench_task("DoorOpen-v0", args.steps) for _ in range(3))
        if all_cores is not None:
            os.sched_setaffinity(0, all_cores)  # the workers pin themselves; the parent only waits on pipes
        vec = statistics.median(bench_vector("DoorOpen-v0", args.steps))
        out["vector_baseline_single"] = round(single, 1)
        out["vector2_steps_per_s"] = round(vec, 1)
        out["vector2_speedup"] = round(vec / single, 2)
        print(f"AsyncVectorEnv(2) DoorOpen-v0: {vec:.1f} env steps/s = {out['vector2_speedup']:.2f}x one env "
              "(medians of 3 runs)", flush=True)
    if not args.no_osc:
        _pin(args.core)
        compiled, plain = bench_osc(args.steps)
        out["osc_compiled_steps_per_s"] = round(compiled, 1)
        out["osc_robosuite_steps_per_s"] = round(plain, 1)
        out["osc_compiled_speedup"] = round(compiled / plain, 2)
        print(f"DoorOpen-v0 with the compiled OSC copy: {compiled:.1f} steps/s, with robosuite's controller on "
              f"every physics step: {plain:.1f} ({out['osc_compiled_speedup']:.2f}x, medians of 3)", flush=True)
    print(f"appended to {append_figures('env_throughput', out)}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
