"""ToyReach: a tiny visuo-tactile task for learning tests (numpy only, thousands of steps per second).

A point probe moves in the square [-1, 1]^2 (top-down camera), starting at the centre (``random_start=False``)
or anywhere. The goal, a disk at a random place, is seen only in the pixels; touching it is felt in the wrist
wrench: while the probe is on the goal a vertical contact force
of ``contact_force`` N (plus a spring term and sensor noise) appears, above the 15 N contact threshold of the
real tasks. The observation dict has the keys and dtypes of the real tasks (``pixels``, ``wrench``,
``wrench_history``, ``agent_pos``); the reward is dense, ``-distance(probe, goal) + contact_bonus * contact``,
so a random policy scores far below one that goes to the goal and stays. The policy needs both senses: vision for
where the goal is, touch for when it is there (stop).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vt_robosuite.envs.registration import CONTROL_FREQ, task_description

ARENA = 1.0  # the probe and the goal live in [-ARENA, ARENA]^2
BACKGROUND = np.array([30, 30, 40], dtype=np.uint8)
GOAL_COLOR = np.array([40, 220, 60], dtype=np.uint8)
PROBE_COLOR = np.array([230, 50, 40], dtype=np.uint8)


class ToyReachEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_FREQ}  # the robosuite tasks' rate

    def __init__(self, camera_size: int = 64, wrench_history_len: int = 5, action_dim: int = 2,
                 max_episode_steps: int = 50, step_size: float = 0.15, goal_radius: float = 0.2,
                 probe_radius: float = 0.1, contact_force: float = 20.0, contact_bonus: float = 1.0,
                 force_noise: float = 0.5, random_start: bool = False, render_mode: str | None = None):
        if camera_size < 8:
            raise ValueError(f"camera_size={camera_size}: expected >= 8")
        if action_dim not in (2, 3):
            raise ValueError(f"action_dim={action_dim}: expected 2 (dx, dy) or 3 (dx, dy, unused dz)")
        if wrench_history_len < 1:
            raise ValueError(f"wrench_history_len={wrench_history_len}: expected >= 1")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: expected None or 'rgb_array'")
        self.camera_size, self.wrench_history_len = camera_size, wrench_history_len
        self.max_episode_steps, self.step_size = max_episode_steps, step_size
        self.goal_radius, self.probe_radius = goal_radius, probe_radius
        self.contact_force, self.contact_bonus, self.force_noise = contact_force, contact_bonus, force_noise
        self.random_start = random_start
        self.render_mode = render_mode
        self.task = self.task_description = task_description("ToyReach-v0")  # what LeRobot's evaluation reads
        self.action_space = spaces.Box(-1.0, 1.0, (action_dim,), dtype=np.float32)
        self.observation_space = spaces.Dict({
            "pixels": spaces.Box(0, 255, (camera_size, camera_size, 3), dtype=np.uint8),
            "wrench": spaces.Box(-np.inf, np.inf, (6,), dtype=np.float32),
            "wrench_history": spaces.Box(-np.inf, np.inf, (wrench_history_len, 6), dtype=np.float32),
            "agent_pos": spaces.Box(-np.inf, np.inf, (4,), dtype=np.float32),
        })
        # pixel centres in world coordinates (image row 0 = top = +y)
        coords = (np.arange(camera_size) + 0.5) / camera_size * 2 * ARENA - ARENA
        self._px_x, self._px_y = coords[None, :], -coords[:, None]
        self._probe = np.zeros(2)
        self._goal = np.zeros(2)
        self._steps = 0

    # physics --------------------------------------------------------------------------------------------
    def _force(self, probe: np.ndarray) -> float:
        """Vertical contact force (N) while the probe is on the goal, growing towards the goal centre."""
        distance = np.linalg.norm(probe - self._goal)
        if distance >= self.goal_radius:
            return 0.0
        return self.contact_force * (1.0 + 0.5 * (1.0 - distance / self.goal_radius))

    def _sense(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Wrench samples along the K sub-steps of the last control step -> (wrench (6,), history (K, 6))."""
        history = np.zeros((self.wrench_history_len, 6), dtype=np.float32)
        for k, probe in enumerate(path):
            history[k, 2] = self._force(probe)
        history += self.np_random.normal(0.0, self.force_noise, history.shape).astype(np.float32)
        return history[-1].copy(), history

    def _render_pixels(self) -> np.ndarray:
        image = np.empty((self.camera_size, self.camera_size, 3), dtype=np.uint8)
        image[:] = BACKGROUND
        for centre, radius, color in ((self._goal, self.goal_radius, GOAL_COLOR),
                                      (self._probe, self.probe_radius, PROBE_COLOR)):
            mask = (self._px_x - centre[0]) ** 2 + (self._px_y - centre[1]) ** 2 < radius**2
            image[mask] = color
        return image

    def _obs(self, path: np.ndarray) -> dict:
        wrench, history = self._sense(path)
        return {"pixels": self._render_pixels(), "wrench": wrench, "wrench_history": history,
                "agent_pos": np.array([*self._probe, 0.0, 0.0], dtype=np.float32)}

    # gymnasium ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        margin = self.goal_radius
        self._probe = self.np_random.uniform(-ARENA + margin, ARENA - margin, 2) if self.random_start else np.zeros(2)
        while True:  # the goal off the start, so that reaching it takes a few steps
            self._goal = self.np_random.uniform(-ARENA + margin, ARENA - margin, 2)
            if np.linalg.norm(self._probe - self._goal) > 2 * self.goal_radius:
                break
        self._steps = 0
        obs = self._obs(np.repeat(self._probe[None], self.wrench_history_len, axis=0))
        return obs, {"is_success": False, "contact": False, "distance": float(np.linalg.norm(self._probe - self._goal))}

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:2], -1.0, 1.0)
        start = self._probe.copy()
        self._probe = np.clip(start + self.step_size * action, -ARENA, ARENA)
        fractions = np.arange(1, self.wrench_history_len + 1)[:, None] / self.wrench_history_len
        path = start + fractions * (self._probe - start)  # the K physics-rate positions of this step
        obs = self._obs(path)
        self._steps += 1
        distance = float(np.linalg.norm(self._probe - self._goal))
        contact = bool(np.linalg.norm(obs["wrench"][:3]) > 15.0)
        on_goal = distance < self.goal_radius
        reward = -distance + self.contact_bonus * float(on_goal)
        truncated = self._steps >= self.max_episode_steps
        return obs, reward, False, truncated, {"is_success": on_goal, "contact": contact, "distance": distance}

    def render(self):
        return self._render_pixels()
