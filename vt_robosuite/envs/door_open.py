"""DoorOpen: pull a hinged cabinet door open past 0.58 rad.

Scene: a low cabinet on the table in front of the robot; its door (hinged on a vertical axis at the door's -y
edge) faces the robot and carries a horizontal handle bar on two posts near its free (+y) edge. The gripper points
down (robosuite's OSC_POSITION holds the start orientation), so the door is low enough for the hand to pass over
its top edge: the closed fingers dip into the gap between the bar and the panel and pull the bar along its arc.

Goal: open the door until the hinge angle exceeds ``ANGLE_THRESHOLD`` = 0.58 rad (the original MiniTouch "Opening"
threshold).

Action: ``Box(-1, 1, (3,))``, end-effector delta position (x, y, z) through robosuite's OSC_POSITION
(1.0 = 5 cm goal step per 20 Hz control step); the gripper is held closed. Values outside [-1, 1] are clipped.

Reward: ``10 * (angle - 0.58)`` while below the threshold (dense, <= 0), ``+25`` on success (the step that crosses
it, which terminates the episode).

Randomization per episode: cabinet position (+-2 cm in x and y), door/handle/cabinet colours, hinge friction and
damping, start position of the hand, occluders. ``curriculum=True`` starts training episodes partly open (hinge
angle uniform in [0, 0.45] rad); evaluation uses ``curriculum=False`` (closed door).

info: ``is_success``, ``contact``, ``door_angle`` (rad), ``handle_distance`` (m, hand to the hook point behind the
handle bar).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from vt_robosuite.envs.base import SUCCESS_BONUS, VTManipulationEnv

ANGLE_THRESHOLD = 0.58  # rad

# Door geometry, in the door body's frame (origin on the hinge axis at the panel's mid-height, x towards the robot
# is negative): panel spans y in [0, 2 * PANEL_HALF[1]], front face at x = -PANEL_HALF[0].
PANEL_HALF = (0.01, 0.12, 0.07)
BAR_X = -0.065  # bar centre (gap between bar's back and panel front: 0.065 - 0.008 - 0.01 = 4.7 cm)
BAR_Z = 0.055
BAR_Y = (0.15, 0.23)
BAR_R = 0.008
#: where the fingers hook: in the gap behind the bar, at its middle
HOOK_LOCAL = np.array([-0.035, 0.19, BAR_Z])


def _geom(parent, **attrs):
    return ET.SubElement(parent, "geom", **{k: str(v) for k, v in attrs.items()})


class VTDoorOpen(VTManipulationEnv):
    """robosuite task ``VTDoorOpen`` (``robosuite.make("VTDoorOpen")``), gym id ``vt_robosuite/DoorOpen-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    hinge_base = (0.06, -0.12, 0.90)  # hinge axis position (world), door mid-height
    camera_pos = (-0.35, 0.66, 1.33)
    camera_target = (-0.02, 0.03, 0.94)
    camera_fovy = 45.0
    video_camera_pos = (-0.45, 0.75, 1.4)
    video_camera_target = (-0.05, 0.0, 0.95)
    eef_start_low = (-0.2, -0.08, 1.0)
    eef_start_high = (-0.12, 0.08, 1.08)

    def _load_task(self, arena):
        wb = arena.worldbody
        hx, hy, hz = self.hinge_base
        px, py, pz = PANEL_HALF
        cab = ET.SubElement(wb, "body", name="vt_cabinet", pos=f"{hx} {hy} {hz}")
        # carcass behind the door (static)
        _geom(cab, name="vt_cabinet_box", type="box", pos=f"{px + 0.002 + 0.1} {py} {-0.005}",
              size=f"0.1 {py + 0.02} {pz + 0.005}", rgba="0.6 0.6 0.6 1", group=1, friction="1 0.005 0.0001")
        door = ET.SubElement(cab, "body", name="vt_door", pos="0 0 0")
        ET.SubElement(door, "inertial", pos=f"0 {py} 0", mass="0.6", diaginertia="0.004 0.001 0.004")
        ET.SubElement(door, "joint", name="vt_door_hinge", type="hinge", axis="0 0 1", pos="0 0 0",
                      range="0 1.6", limited="true", damping="0.5", frictionloss="0.3", armature="0.002")
        _geom(door, name="vt_door_panel", type="box", pos=f"0 {py} 0", size=f"{px} {py - 0.003} {pz}",
              rgba="0.5 0.3 0.2 1", group=1, friction="1 0.005 0.0001")
        ym = 0.5 * (BAR_Y[0] + BAR_Y[1])
        _geom(door, name="vt_door_handle", type="capsule", fromto=f"{BAR_X} {BAR_Y[0]} {BAR_Z} {BAR_X} {BAR_Y[1]} {BAR_Z}",
              size=BAR_R, rgba="0.8 0.8 0.8 1", group=1, friction="1 0.005 0.0001")
        for k, y in enumerate(BAR_Y):
            _geom(door, name=f"vt_door_post{k}", type="capsule", fromto=f"{-px} {y} {BAR_Z} {BAR_X} {y} {BAR_Z}",
                  size=0.006, rgba="0.8 0.8 0.8 1", group=1)
        del ym
        return []

    def _setup_references(self):
        super()._setup_references()
        m = self.sim.model
        self.cabinet_id = m.body_name2id("vt_cabinet")
        self.door_body_id = m.body_name2id("vt_door")
        self.hinge_qpos_addr = m.get_joint_qpos_addr("vt_door_hinge")
        self.hinge_dof = m.get_joint_qvel_addr("vt_door_hinge")
        g = m.geom_name2id
        self._panel_geom = g("vt_door_panel")
        self._cabinet_geom = g("vt_cabinet_box")
        self._handle_geoms = [g("vt_door_handle"), g("vt_door_post0"), g("vt_door_post1")]

    def _randomize_episode(self, rng):
        m = self.sim.model._model
        pos = np.asarray(self.hinge_base) + np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.0])
        m.body_pos[self.cabinet_id] = pos
        m.dof_frictionloss[self.hinge_dof] = rng.uniform(0.15, 0.45)
        m.dof_damping[self.hinge_dof] = rng.uniform(0.3, 0.8)
        m.geom_rgba[self._panel_geom, :3] = rng.uniform(0.15, 0.85, size=3)
        m.geom_rgba[self._cabinet_geom, :3] = rng.uniform(0.3, 0.9, size=3)
        metal = rng.uniform(0.4, 1.0, size=3)
        for gid in self._handle_geoms:
            m.geom_rgba[gid, :3] = metal
        angle = rng.uniform(0.0, 0.45) if self.curriculum else 0.0
        self.sim.data._data.qpos[self.hinge_qpos_addr] = angle

    @property
    def door_angle(self) -> float:
        return float(self.sim.data._data.qpos[self.hinge_qpos_addr])

    @property
    def hinge_pos(self) -> np.ndarray:
        return np.array(self.sim.data._data.xpos[self.door_body_id])

    def door_point(self, local, angle=None) -> np.ndarray:
        """World position of a point given in the door frame, with the door at ``angle`` (default: current)."""
        a = self.door_angle if angle is None else angle
        c, s = np.cos(a), np.sin(a)
        x, y, z = local
        return self.hinge_pos + np.array([c * x - s * y, s * x + c * y, z])

    @property
    def hook_pos(self) -> np.ndarray:
        return self.door_point(HOOK_LOCAL)

    def reward(self, action=None):
        if self._check_success():
            return SUCCESS_BONUS
        return 10.0 * (self.door_angle - ANGLE_THRESHOLD)

    def _check_success(self):
        return self.door_angle > ANGLE_THRESHOLD

    def _task_info(self):
        return {
            "door_angle": self.door_angle,
            "handle_distance": float(np.linalg.norm(self.hook_pos - self.eef_pos)),
        }
