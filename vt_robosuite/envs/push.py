"""Push: push a cube into a target region on the table.

Goal: the cube (5 cm, mass 0.1-0.5 kg, random colour and yaw) and a target region (drawn on the table) are placed
at random in the workspace, the target 10-20 cm from the cube in a random direction; the hand starts 12-14 cm
behind the cube on the line away from the target, at the cube's mid-height (the original benchmark's start). Push
the cube until its centre is within ``SUCCESS_RADIUS`` = 7.7 cm of the target centre (the original's threshold;
the drawn disc has that radius).

Action: ``Box(-1, 1, (3,))``, end-effector target offset (x, y, z): 1.0 on an axis = a target 6 cm away, which
the 0.2 s control step reaches (see docs/envs.md); the target is clipped into the workspace box, 45 x 45 cm on
the table and 1-3.5 cm above it (planar, as the original's); the gripper is held closed. Values outside [-1, 1]
are clipped.

Reward: sparse, ``+25`` on success (which terminates the episode), 0 otherwise (the original's).

info: ``is_success``, ``contact``, ``cube_to_target`` (m), ``hand_to_cube`` (m), ``cube_mass`` (kg).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from vt_robosuite.envs.base import SUCCESS_BONUS, VTManipulationEnv
from vt_robosuite.envs.objects import FreeBox

CUBE_HALF = 0.025
SUCCESS_RADIUS = 0.077
TARGET_DISTANCE = (0.10, 0.20)  # cube to target at the start
HAND_BEHIND = (0.12, 0.14)  # hand to cube at the start, on the far side from the target
#: workspace box (world): 45 x 45 cm of table, end effector 1-3.5 cm above the table top
WORKSPACE_XY_LOW = (-0.25, -0.225)
WORKSPACE_XY_HIGH = (0.20, 0.225)
WORKSPACE_Z = (0.01, 0.035)


class VTPush(VTManipulationEnv):
    """robosuite task ``VTPush``, gym id ``vt_robosuite/Push-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    camera_pos = (0.42, 0.3, 1.32)
    camera_target = (-0.07, 0.0, 0.88)
    camera_fovy = 45.0
    video_camera_pos = (0.45, 0.35, 1.35)
    video_camera_target = (-0.1, 0.0, 0.85)

    def _load_task(self, arena):
        table_top = self.table_offset[2]
        ET.SubElement(
            arena.worldbody, "geom", name="vt_push_target", type="cylinder",
            pos=f"-0.025 0 {table_top + 0.0005}", size=f"{SUCCESS_RADIUS} 0.0005",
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
        return np.array([self._target_xy[0], self._target_xy[1], self.table_offset[2] + CUBE_HALF])

    def _randomize_episode(self, rng):
        """Cube, target and hand start as the original: the cube inside the box (5 cm from its walls), the target
        10-20 cm away in a random direction (redrawn until it lies 5 cm inside the box), the hand behind."""
        lo, hi = np.asarray(WORKSPACE_XY_LOW), np.asarray(WORKSPACE_XY_HIGH)
        for _ in range(1000):
            cube = rng.uniform(lo + 0.05, hi - 0.05)
            ang = rng.uniform(0.0, 2 * np.pi)
            u = np.array([np.cos(ang), np.sin(ang)])
            target = cube + rng.uniform(*TARGET_DISTANCE) * u
            hand = cube - rng.uniform(*HAND_BEHIND) * u
            target_inside = np.all(target >= lo + 0.05) and np.all(target <= hi - 0.05)
            if target_inside and np.all(hand >= lo) and np.all(hand <= hi):
                break
        self._target_xy = target
        self._start_xy = hand
        top = self.table_offset[2]
        yaw = rng.uniform(-0.3, 0.3)
        self.box.set_pose([cube[0], cube[1], top + CUBE_HALF], [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        self.box.set_mass(rng.uniform(0.1, 0.5))
        self.box.set_rgb(rng.uniform(0.1, 0.95, size=3))
        m = self.sim.model._model
        m.geom_pos[self.target_geom, :2] = target
        m.geom_rgba[self.target_geom, :3] = rng.uniform(0.1, 0.95, size=3)

    def _workspace(self):
        top = self.table_offset[2]
        return (*WORKSPACE_XY_LOW, top + WORKSPACE_Z[0]), (*WORKSPACE_XY_HIGH, top + WORKSPACE_Z[1])

    def _sample_start(self, rng):
        return np.array([self._start_xy[0], self._start_xy[1], self.table_offset[2] + CUBE_HALF])

    def cube_to_target(self) -> float:
        return float(np.linalg.norm(self.box.pos[:2] - self.target_pos[:2]))

    def reward(self, action=None):
        return SUCCESS_BONUS if self._check_success() else 0.0

    def _check_success(self):
        return self.cube_to_target() < SUCCESS_RADIUS

    def _task_info(self):
        return {
            "cube_to_target": self.cube_to_target(),
            "hand_to_cube": float(np.linalg.norm(self.eef_pos - self.box.pos)),
            "cube_mass": float(self.sim.model._model.body_mass[self.box.body_id]),
        }
