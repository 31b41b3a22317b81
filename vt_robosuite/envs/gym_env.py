"""Gymnasium face of the robosuite tasks (``vt_robosuite/<Task>-v0``).

Observation ``Dict``: ``pixels`` (H, W, 3) uint8, ``wrench`` (6,) float32, ``wrench_history`` (25, 6) float32,
``agent_pos`` (4,) float32. Action ``Box(-1, 1, (A,), float32)``, A = 3 (delta xyz) or 4 (+ gripper, Pick only);
actions outside [-1, 1] are clipped; a wrong shape or NaN/inf raises ``ValueError`` before the simulation is touched.
``reset(seed=s)`` makes the episode reproducible (same seed + same actions -> byte-identical observations).
See docs/envs.md for each task.

robosuite is imported when an environment is constructed, not when this module is imported.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION, check_occlusion
from vt_robosuite.envs.registration import CONTROL_FREQ, TASKS, load

RENDER_MODES = ("rgb_array",)


def _robosuite_spec(task: str):
    """The registry row of a robosuite task by its name without version ("DoorOpen"); ValueError if unknown."""
    spec = TASKS.get(f"{task}-v0")
    if spec is None or spec.robosuite_class is None:
        valid = [name.removesuffix("-v0") for name, row in TASKS.items() if row.robosuite_class]
        raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(valid)}")
    return spec


class VTRobosuiteEnv(gym.Env):
    """One robosuite task as a gymnasium env. The robosuite env is ``self.sim_env`` (privileged state for experts);
    ``task`` and ``task_description`` are the task's plain-language instruction (LeRobot's evaluation reads them)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": CONTROL_FREQ}

    def __init__(
        self,
        task: str = "DoorOpen",
        occlusion: str = DEFAULT_OCCLUSION,
        camera_size: int = 84,
        curriculum: bool = False,
        render_mode: str | None = None,
        render_size: int = 256,
        **task_kwargs,
    ):
        spec = _robosuite_spec(task)
        check_occlusion(occlusion)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"invalid render_mode {render_mode!r}; valid values: None, {', '.join(RENDER_MODES)}")
        self.task_name = task
        self.task = self.task_description = spec.description
        self.render_mode = render_mode
        self.sim_env = load(spec.robosuite_class)(
            occlusion=occlusion, camera_size=camera_size, curriculum=curriculum, render_size=render_size, **task_kwargs
        )
        n = int(camera_size)
        k = self.sim_env.wrench_history_length
        self.action_space = spaces.Box(-1.0, 1.0, (self.sim_env.task_action_dim,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "pixels": spaces.Box(0, 255, (n, n, 3), dtype=np.uint8),
                "wrench": spaces.Box(-np.inf, np.inf, (6,), dtype=np.float32),
                "wrench_history": spaces.Box(-np.inf, np.inf, (k, 6), dtype=np.float32),
                "agent_pos": spaces.Box(-np.inf, np.inf, (4,), dtype=np.float32),
            }
        )

    def _open_task(self, call: str):
        if self.sim_env is None:
            raise RuntimeError(f"{call}() on a closed {self.task_name} env: make a new one with vt_robosuite.make")
        return self.sim_env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        task = self._open_task("reset")
        super().reset(seed=seed)
        # The task draws the episode (placement, occluders, curriculum, F/T noise) from its own generator. Seeding
        # it from np_random at every reset makes np_random the env's whole random state: a trainer that saves and
        # restores np_random resumes the very same episodes.
        obs = task.reset(seed=int(self.np_random.integers(2**63)))
        return dict(obs), task._info()

    def step(self, action):
        obs, reward, done, info = self._open_task("step").step(action)
        return dict(obs), float(reward), bool(done), False, info

    def render(self):
        task = self._open_task("render")  # a closed env says so whatever the render mode
        return task.render_frame() if self.render_mode == "rgb_array" else None

    def close(self):
        if getattr(self, "sim_env", None) is not None:
            self.sim_env.close()
            self.sim_env = None
