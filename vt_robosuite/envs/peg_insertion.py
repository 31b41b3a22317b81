"""PegInsertion: insert a round peg, fixed in the hand, into a round hole.

Goal: the episode starts with a round peg (25.4 mm diameter, 10 cm long, random colour) fixed in the hand, pointing
down, its tip ``START_HEIGHT`` = 5.35 cm above the top of a fixed round hole (40.6 mm diameter, 4 cm deep: 7.6 mm
radial clearance, the original benchmark's), anywhere over the workspace in x and y; insert it until the tip is
``SUCCESS_DEPTH`` = 3 cm below the hole's top.

The peg is a geom of the hand body (the original's grasp holds it as firmly: it cannot slip or tilt), so every
contact of the peg reaches the wrist F/T sensor.

Action: ``Box(-1, 1, (3,))``, end-effector target offset (x, y, z): 1.0 on an axis = a target 6 cm away, which
the 0.2 s control step reaches (see docs/envs.md); the target is clipped into the workspace box, 25 x 20 cm
around the hole axis in x and y, and from the tip at the hole's bottom to 16 cm above its top in z (the original's
25 x 20 x 20 cm). Values outside [-1, 1] are clipped.

Reward: ``-10 * (xy_error + height_error)`` every step (m; xy_error: peg tip to hole axis; height_error: with the
tip over the hole, its height above the success depth, >= 0; elsewhere its height above the hole's top or twice its
depth below it, plus the 3 cm still to go, so the table beside the block is no shortcut), ``+25`` on success
(terminates).
No step pays more than 0, so succeeding is always worth more than hovering in the hole (the original's pays at
most about 0.14 per step beside its +25: docs/envs.md).

info: ``is_success``, ``contact``, ``xy_error`` (m), ``depth`` (m in the hole; 0 with the tip not over it).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from vt_robosuite.envs.base import SUCCESS_BONUS, VTManipulationEnv

PEG_RADIUS = 0.0127
PEG_HALF_LENGTH = 0.05
HOLE_RADIUS = 0.0203
HOLE_DEPTH = 0.04
HOLE_WALLS = 12  # the round hole is a ring of this many boxes (a regular polygon with HOLE_RADIUS as inradius)
WALL_THICKNESS = 0.04
SUCCESS_DEPTH = 0.03
START_HEIGHT = 0.0535  # peg tip above the hole's top at the start
GRASP_HEIGHT = 0.035  # the grip point (end-effector site) is this far below the peg's top
TIP_BELOW_EEF = 2 * PEG_HALF_LENGTH - GRASP_HEIGHT
WORKSPACE_HALF_XY = (0.125, 0.10)
WORKSPACE_TIP_ABOVE_TOP = 0.16
BELOW_TOP_WEIGHT = 2.0  # away from the hole, a cm below its top costs this many cm above it: the table (4 cm
# below) then costs more than the start (5.35 cm above), so lowering the tip beside the block never pays


class VTPegInsertion(VTManipulationEnv):
    """robosuite task ``VTPegInsertion``, gym id ``vt_robosuite/PegInsertion-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    hole_xy = (-0.05, 0.0)
    # The task camera looks down at about 62 degrees from a metre away (fovy 30): the hand's x-y over the table must
    # be legible in 64-84 px. From the earlier 34 degrees at 0.6 m, an offset along the line of sight barely moved the
    # peg in the image, and a linear probe of the trained encoder's features placed the hand with an RMSE of 5.0
    # and 4.0 cm in x and y (benchmarks/feature_probe.py, docs/training.md); the hole's clearance is 7.6 mm.
    camera_pos = (0.38, 0.16, 1.85)
    camera_target = (-0.10, 0.0, 0.9)
    camera_fovy = 30.0
    video_camera_pos = (0.45, 0.35, 1.3)
    video_camera_target = (-0.08, 0.0, 0.9)

    def _load_task(self, arena):
        top = self.table_offset[2] + HOLE_DEPTH
        hx, hy = self.hole_xy
        block = ET.SubElement(arena.worldbody, "body", name="vt_hole", pos=f"{hx} {hy} {top - HOLE_DEPTH / 2}")
        half_t = WALL_THICKNESS / 2
        half_len = (HOLE_RADIUS + WALL_THICKNESS) * np.tan(np.pi / HOLE_WALLS)  # neighbours overlap: no seams
        for k in range(HOLE_WALLS):
            th = 2 * np.pi * k / HOLE_WALLS
            r = HOLE_RADIUS + half_t
            quat = (np.cos(th / 2), 0.0, 0.0, np.sin(th / 2))
            ET.SubElement(block, "geom", name=f"vt_hole_{k}", type="box", pos=f"{r * np.cos(th)} {r * np.sin(th)} 0",
                          quat=" ".join(map(str, quat)), size=f"{half_t} {half_len} {HOLE_DEPTH / 2}",
                          rgba="0.5 0.5 0.55 1", group="1", friction="0.3 0.005 0.0001")
        return []

    def _edit_model(self, model):
        """The peg: a cylinder geom on the hand body, placed for real at each reset. (Its pose in the XML must
        not be the body's own: MuJoCo would then mark it as sharing the body's frame and ignore later edits.)"""
        hand = model.worldbody.find(".//body[@name='gripper0_right_right_gripper']")
        ET.SubElement(hand, "geom", name="vt_peg", type="cylinder", size=f"{PEG_RADIUS} {PEG_HALF_LENGTH}",
                      pos="0 0 0.11", quat="0 1 0 0",
                      rgba="0.9 0.6 0.1 1", group="1", friction="0.3 0.005 0.0001", density="0")

    def _setup_references(self):
        super()._setup_references()
        m = self.sim.model
        self.hole_geoms = [m.geom_name2id(f"vt_hole_{k}") for k in range(HOLE_WALLS)]
        self.peg_geom = m.geom_name2id("vt_peg")

    @property
    def hole_top(self) -> np.ndarray:
        return np.array([self.hole_xy[0], self.hole_xy[1], self.table_offset[2] + HOLE_DEPTH])

    def _workspace(self):
        c = self.hole_top
        hx, hy = WORKSPACE_HALF_XY
        low = (c[0] - hx, c[1] - hy, c[2] - HOLE_DEPTH + TIP_BELOW_EEF)
        high = (c[0] + hx, c[1] + hy, c[2] + WORKSPACE_TIP_ABOVE_TOP + TIP_BELOW_EEF)
        return low, high

    def _randomize_episode(self, rng):
        m = self.sim.model._model
        rgb = rng.uniform(0.2, 0.8, size=3)
        for g in self.hole_geoms:
            m.geom_rgba[g, :3] = rgb
        m.geom_rgba[self.peg_geom, :3] = rng.uniform(0.1, 0.95, size=3)

    def _sample_start(self, rng):
        low, high = self.workspace
        xy = rng.uniform(low[:2], high[:2])
        return np.array([xy[0], xy[1], self.hole_top[2] + START_HEIGHT + TIP_BELOW_EEF])

    def _after_robot_placed(self, rng):
        """Fix the peg to the hand: vertical, its top GRASP_HEIGHT above the grip point (the start orientation is
        the same every episode and the controller holds it)."""
        m, d = self.sim.model._model, self.sim.data._data
        mujoco.mj_kinematics(m, d)
        body = m.geom_bodyid[self.peg_geom]
        R, p = d.xmat[body].reshape(3, 3), d.xpos[body]
        centre = self.eef_pos + np.array([0.0, 0.0, GRASP_HEIGHT - PEG_HALF_LENGTH])
        m.geom_pos[self.peg_geom] = R.T @ (centre - p)
        mujoco.mju_mat2Quat(m.geom_quat[self.peg_geom], np.ascontiguousarray(R.T).reshape(-1))

    def peg_tip(self) -> np.ndarray:
        d = self.sim.data._data
        axis = d.geom_xmat[self.peg_geom].reshape(3, 3)[:, 2]
        return d.geom_xpos[self.peg_geom] - axis * PEG_HALF_LENGTH

    def xy_error(self) -> float:
        return float(np.linalg.norm(self.peg_tip()[:2] - self.hole_top[:2]))

    def over_hole(self) -> bool:
        """Whether the peg tip is within the hole's radius of its axis (at any height)."""
        return self.xy_error() < HOLE_RADIUS

    def depth(self) -> float:
        """How far the peg tip is inside the hole, below its top: 0 unless the tip is over the hole (on the table
        beside the block the tip is 4 cm below the top, and in no hole)."""
        if not self.over_hole():
            return 0.0
        return max(0.0, float(self.hole_top[2] - self.peg_tip()[2]))

    def height_error(self) -> float:
        """How far the peg tip is from where it should be in z. Over the hole: its height above the success depth (0
        at or below it). Elsewhere: its height above the hole's top, or ``BELOW_TOP_WEIGHT`` times its depth below
        it, plus the success depth still to go, so the tip is led along the hole's top to the axis and then down.
        SLAC found both earlier versions' table shortcut (docs/training.md): the height above the success depth
        everywhere paid the table beside the block as well as the hole's bottom, and the distance from the top,
        above or below alike, still paid the table (4 cm below the top) more than the start (5.35 cm above)."""
        tip_z, top_z = float(self.peg_tip()[2]), float(self.hole_top[2])
        if self.over_hole():
            return max(0.0, tip_z - (top_z - SUCCESS_DEPTH))
        below = max(0.0, top_z - tip_z)
        return max(0.0, tip_z - top_z) + BELOW_TOP_WEIGHT * below + SUCCESS_DEPTH

    def reward(self, action=None):
        if self._check_success():
            return SUCCESS_BONUS
        return -10.0 * (self.xy_error() + self.height_error())

    def _check_success(self):
        return self.depth() >= SUCCESS_DEPTH  # depth counts only over the hole

    def _task_info(self):
        return {"xy_error": self.xy_error(), "depth": self.depth()}
