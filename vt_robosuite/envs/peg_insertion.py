"""PegInsertion: insert a peg, held in the gripper, into a fixed square hole.

Goal: the episode starts with a square peg (2.5 cm x 2.5 cm x 10 cm, random colour) grasped by its upper part at a
random position above the table (peg bottom 4-9 cm above the hole's top, up to 8 cm off in x and y); insert it into
the fixed square hole (3.1 cm wide, 4 cm deep: 3 mm clearance per side) until the peg's bottom is
``SUCCESS_DEPTH`` = 3 cm below the hole's top.

Action: ``Box(-1, 1, (3,))``, end-effector delta position (x, y, z) through robosuite's OSC_POSITION
(1.0 = 5 cm goal step per 20 Hz control step); the gripper is held closed on the peg (friction grasp: the peg can
slip and tilt in it). Values outside [-1, 1] are clipped.

Reward: ``-10 * xy_error`` (m, peg tip to hole axis) every step, ``+ 10 * depth / SUCCESS_DEPTH`` while aligned
(``xy_error < 1 cm``; depth = how far the peg tip is below the hole's top, >= 0), ``+25`` on success (terminates).

Early termination (``terminated=True``, ``info["failure"]``): the peg tilts more than ``TILT_LIMIT`` = 0.35 rad
(20 deg) from vertical, or it leaves the hand (> 6 cm from the grip point).

info: ``is_success``, ``contact``, ``xy_error`` (m), ``depth`` (m), ``tilt`` (rad), ``failure`` (str, "" if none).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import BoxObject

from vt_robosuite.envs.base import SUCCESS_BONUS, FreeBox, VTManipulationEnv

PEG_HALF = (0.0125, 0.0125, 0.05)
HOLE_HALF_WIDTH = 0.0155
HOLE_DEPTH = 0.04
BLOCK_HALF = 0.06
SUCCESS_DEPTH = 0.03
ALIGNED_XY = 0.01
TILT_LIMIT = 0.35
DROP_DISTANCE = 0.06
GRASP_HEIGHT = 0.035  # the grip point is this far below the peg's top


class VTPegInsertion(VTManipulationEnv):
    """robosuite task ``VTPegInsertion``, gym id ``vt_robosuite/PegInsertion-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    hole_xy = (-0.05, 0.0)
    camera_pos = (0.36, 0.3, 1.25)
    camera_target = (-0.06, 0.0, 0.9)
    camera_fovy = 45.0
    video_camera_pos = (0.45, 0.35, 1.3)
    video_camera_target = (-0.08, 0.0, 0.9)

    def _load_task(self, arena):
        top = self.table_offset[2] + HOLE_DEPTH
        hx, hy = self.hole_xy
        w, b = HOLE_HALF_WIDTH, BLOCK_HALF
        wall = (b - w) / 2  # half thickness of each wall
        block = ET.SubElement(arena.worldbody, "body", name="vt_hole", pos=f"{hx} {hy} {top - HOLE_DEPTH / 2}")
        parts = {  # four walls around the square hole
            "px": (w + wall, 0.0, wall, b), "nx": (-(w + wall), 0.0, wall, b),
            "py": (0.0, w + wall, w, wall), "ny": (0.0, -(w + wall), w, wall),
        }
        for name, (x, y, sx, sy) in parts.items():
            ET.SubElement(block, "geom", name=f"vt_hole_{name}", type="box", pos=f"{x} {y} 0",
                          size=f"{sx} {sy} {HOLE_DEPTH / 2}", rgba="0.5 0.5 0.55 1", group="1",
                          friction="0.3 0.005 0.0001")
        self.peg = BoxObject(name="peg", size=list(PEG_HALF), rgba=[0.9, 0.6, 0.1, 1], density=400,
                             friction=[1.0, 0.005, 0.0001])
        return [self.peg]

    def _setup_references(self):
        super()._setup_references()
        self.peg_box = FreeBox(self.sim, self.peg)
        m = self.sim.model
        self.hole_geoms = [m.geom_name2id(f"vt_hole_{k}") for k in ("px", "nx", "py", "ny")]

    @property
    def hole_top(self) -> np.ndarray:
        return np.array([self.hole_xy[0], self.hole_xy[1], self.table_offset[2] + HOLE_DEPTH])

    def _randomize_episode(self, rng):
        m = self.sim.model._model
        rgb = rng.uniform(0.2, 0.8, size=3)
        for g in self.hole_geoms:
            m.geom_rgba[g, :3] = rgb
        self.peg_box.set_rgb(rng.uniform(0.1, 0.95, size=3))
        # start: peg tip 4-9 cm above the hole's top, up to 8 cm off in x and y
        tip = self.hole_top + np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(0.04, 0.09)])
        grip = tip + np.array([0.0, 0.0, 2 * PEG_HALF[2] - GRASP_HEIGHT])
        self._start_eef = grip
        self.peg_box.set_pose([-1.0, 0.5, 0.9])  # out of the way while the arm is placed

    def _move_eef_to(self, target, iters: int = 100):
        super()._move_eef_to(self._start_eef, iters)

    def _after_robot_placed(self, rng):
        """Put the peg between the (open) fingers and close them on it; settle for a few control steps."""
        d = self.sim.data._data
        grip = self.eef_pos
        center = grip + np.array([0.0, 0.0, GRASP_HEIGHT - PEG_HALF[2]])
        self.peg_box.set_pose(center)
        fq = self._finger_qpos
        d.qpos[fq[0]], d.qpos[fq[1]] = 0.02, -0.02
        gripper = self.robots[0].gripper["right"]
        gripper.current_action = np.array([-1.0, 1.0])  # fully closed command
        self.sim.forward()
        self._settle(6)

    def _settle(self, n):
        """Run ``n`` control steps holding the hand still with the gripper closed, then restart the controller."""
        from vt_robosuite.envs.base import _FastOSC

        self._fast_osc = _FastOSC(self)
        hold = np.array([0.0, 0.0, 0.0, 1.0])
        for _ in range(n):
            self._simulate(hold)
        for c in self.robots[0].part_controllers.values():  # restart the controller at the settled pose
            c.update(force=True)
            c.reset_goal()

    def peg_tip(self) -> np.ndarray:
        return self.peg_box.pos - self.peg_box.xmat[:, 2] * PEG_HALF[2]

    def xy_error(self) -> float:
        return float(np.linalg.norm(self.peg_tip()[:2] - self.hole_top[:2]))

    def depth(self) -> float:
        return max(0.0, float(self.hole_top[2] - self.peg_tip()[2]))

    def tilt(self) -> float:
        return float(np.arccos(np.clip(abs(self.peg_box.xmat[2, 2]), -1.0, 1.0)))

    def _failure(self) -> str:
        if self.tilt() > TILT_LIMIT:
            return "tilt"
        grip_center = self.peg_box.pos + self.peg_box.xmat[:, 2] * (PEG_HALF[2] - GRASP_HEIGHT)
        if np.linalg.norm(grip_center - self.eef_pos) > DROP_DISTANCE:
            return "dropped"
        return ""

    def reward(self, action=None):
        if self._check_success():
            return SUCCESS_BONUS
        xy = self.xy_error()
        r = -10.0 * xy
        if xy < ALIGNED_XY:
            r += 10.0 * self.depth() / SUCCESS_DEPTH
        return r

    def _check_success(self):
        return self.depth() >= SUCCESS_DEPTH and self.xy_error() < HOLE_HALF_WIDTH

    def _check_failure(self):
        return bool(self._failure())

    def _task_info(self):
        return {
            "xy_error": self.xy_error(),
            "depth": self.depth(),
            "tilt": self.tilt(),
            "failure": self._failure(),
        }
