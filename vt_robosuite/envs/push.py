"""Push: push a cube into a target region on the table.

Goal: the cube (5 cm, mass 0.1-0.5 kg, random colour) spawns on a random side (left or right, 14-18 cm from the
target along y, +-2 cm jitter) of a fixed circular target region (radius 5 cm, drawn on the table); push it until its
centre is within ``SUCCESS_RADIUS`` = 3.5 cm of the target centre.

Action: ``Box(-1, 1, (3,))``, end-effector delta position (x, y, z) through robosuite's OSC_POSITION
(1.0 = 5 cm goal step per 20 Hz control step); the gripper is held closed. Values outside [-1, 1] are clipped.

Reward: dense progress shaping ``-10 * d(cube, target)`` (m) ``- 1 * max(d(hand, cube) - 0.05, 0)`` every step,
``+25`` on success (which terminates the episode).

info: ``is_success``, ``contact``, ``cube_to_target`` (m), ``hand_to_cube`` (m), ``cube_mass`` (kg).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from vt_robosuite.envs.base import SUCCESS_BONUS, FreeBox, VTManipulationEnv

CUBE_HALF = 0.025
TARGET_RADIUS = 0.05
SUCCESS_RADIUS = 0.035


class VTPush(VTManipulationEnv):
    """robosuite task ``VTPush``, gym id ``vt_robosuite/Push-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    target_xy = (-0.05, 0.0)
    camera_pos = (0.42, 0.3, 1.32)
    camera_target = (-0.07, 0.0, 0.88)
    camera_fovy = 45.0
    video_camera_pos = (0.45, 0.35, 1.35)
    video_camera_target = (-0.1, 0.0, 0.85)
    eef_start_low = (-0.14, -0.05, 0.93)
    eef_start_high = (-0.1, 0.05, 0.98)

    def _load_task(self, arena):
        table_top = self.table_offset[2]
        ET.SubElement(
            arena.worldbody, "geom", name="vt_push_target", type="cylinder",
            pos=f"{self.target_xy[0]} {self.target_xy[1]} {table_top + 0.0005}", size=f"{TARGET_RADIUS} 0.0005",
            rgba="0.1 0.8 0.2 1", contype="0", conaffinity="0", group="1",
        )
        self.cube = BoxObject(name="cube", size=[CUBE_HALF] * 3, rgba=[0.8, 0.2, 0.2, 1], friction=[1.0, 0.005, 0.0001])
        return [self.cube]

    def _setup_references(self):
        super()._setup_references()
        self.box = FreeBox(self.sim, self.cube)
        self.target_geom = self.sim.model.geom_name2id("vt_push_target")

    @property
    def target_pos(self) -> np.ndarray:
        return np.array([self.target_xy[0], self.target_xy[1], self.table_offset[2] + CUBE_HALF])

    def _randomize_episode(self, rng):
        side = 1.0 if rng.random() < 0.5 else -1.0
        xy = np.asarray(self.target_xy) + np.array([rng.uniform(-0.02, 0.02), side * rng.uniform(0.14, 0.18)])
        yaw = rng.uniform(-0.3, 0.3)
        self.box.set_pose([xy[0], xy[1], self.table_offset[2] + CUBE_HALF], [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        self.box.set_mass(rng.uniform(0.1, 0.5))
        self.box.set_rgb(rng.uniform(0.1, 0.95, size=3))
        m = self.sim.model._model
        m.geom_rgba[self.target_geom, :3] = rng.uniform(0.1, 0.95, size=3)

    def cube_to_target(self) -> float:
        return float(np.linalg.norm(self.box.pos[:2] - self.target_pos[:2]))

    def reward(self, action=None):
        if self._check_success():
            return SUCCESS_BONUS
        reach = max(float(np.linalg.norm(self.eef_pos - self.box.pos)) - 0.05, 0.0)
        return -10.0 * self.cube_to_target() - reach

    def _check_success(self):
        return self.cube_to_target() < SUCCESS_RADIUS

    def _task_info(self):
        return {
            "cube_to_target": self.cube_to_target(),
            "hand_to_cube": float(np.linalg.norm(self.eef_pos - self.box.pos)),
            "cube_mass": float(self.sim.model._model.body_mass[self.box.body_id]),
        }
