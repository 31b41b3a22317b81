"""DoorOpen: hook a cabinet door's handle sideways and pull the door open past 0.58 rad.

Scene: a low cabinet on the table in front of the robot; its door (hinged on a vertical axis at the door's -y
edge) faces the robot and carries, near its free (+y) edge, an L-shaped handle as tall as the door: a flange
standing out of the panel and a 3 cm lip from the flange's outer end back towards the hinge, leaving a 4.5 cm deep
slot open on the hinge side. The gripper points down (robosuite's OSC_POSITION holds the start orientation): a
sideways (+y) move at handle height slides the closed fingers into the slot, and pulling towards the robot opens
the door.

Start: the hand at handle height, 4-12 cm beside the slot's open end on the hinge side (the side the door opens
towards), in line with the slot.

Goal: open the door until the hinge angle exceeds ``ANGLE_THRESHOLD`` = 0.58 rad (the original's threshold).

Action: ``Box(-1, 1, (3,))``, end-effector target offset (x, y, z): 1.0 on an axis = a target 6 cm away, which
the 0.2 s control step reaches (see docs/envs.md); the target is clipped into the workspace box: 25 cm deep from
the slot's centre line towards the robot, 40 cm wide from the hook point towards the hinge side (the flange bounds it),
3 cm tall at handle height (the original's: 25 x 40 x 5 cm). The gripper is held closed. Values outside [-1, 1]
are clipped.

Reward: ``10 * (angle - 0.58)`` while below the threshold (dense, <= 0), ``+25`` on success (the step that crosses
it, which terminates the episode).

Randomization per episode: cabinet position (+-2 cm in x and y; the box and start move with it), door/handle/
cabinet colours, hinge friction and damping, start position of the hand, occluders. ``curriculum=True`` starts
training episodes partly open (hinge angle uniform in [0, 0.6] rad, the original's curriculum); evaluation uses
``curriculum=False`` (closed door).

info: ``is_success``, ``contact``, ``door_angle`` (rad), ``handle_distance`` (m, hand to the hook point in the
slot).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from vt_robosuite.envs.base import SUCCESS_BONUS, VTManipulationEnv

ANGLE_THRESHOLD = 0.58  # rad
CURRICULUM_MAX_ANGLE = 0.6  # rad, training starts open U(0, this) (the original's curriculum)

# Door geometry, in the door body's frame (origin on the hinge axis at the panel's mid-height, x towards the robot
# is negative): panel spans y in [0, 2 * PANEL_HALF[1]], front face at x = -PANEL_HALF[0]. The handle is an L
# profile as tall as the panel near its free edge: a flange standing out of the panel at y = FLANGE_Y and a lip
# from the flange's outer end back towards the hinge, parallel to the panel, leaving a GAP-deep slot open on the
# hinge side. A hand moving sideways (+y) at handle height slides into the slot; pulling towards the robot then
# opens the door, and the door's rotation presses the fingers into the flange, so they stay hooked.
PANEL_HALF = (0.01, 0.12, 0.07)
FLANGE_Y = 0.215
GAP = 0.045  # panel front to lip back
PLATE_HALF_THICKNESS = 0.004
LIP_WIDTH = 0.03
GAP_X = -PANEL_HALF[0] - GAP / 2  # the slot's centre line
#: top of the door (panel and handle), door frame
TOP_Z = PANEL_HALF[2]
#: where the fingers hook: in the slot behind the lip, against the flange, fingertip below the top
HOOK_LOCAL = np.array([GAP_X, FLANGE_Y - 0.015, TOP_Z - 0.02])
#: end-effector height band (door frame z): the fingertips are inside the handle, the palm (2.9 cm above the
#: fingertips) above it
Z_BAND = (TOP_Z - 0.035, TOP_Z - 0.005)
#: workspace box (relative to the closed door's hook point): 25 cm deep towards the robot from the slot's centre
#: line, 40 cm wide from the hook point towards the hinge side. It ends at the flange: beyond it, sideways pushes on
#: the flange's outer face towards the hinge open the door without any hooking (in a 30-episode check random actions
#: opened the closed door 7 times with 15 cm of box beyond the flange, 3 times without).
WORKSPACE_DEPTH = 0.25
WORKSPACE_WIDTH = 0.40
#: start: this far (m) on the hinge side of the lip's open end
START_BESIDE = (0.04, 0.12)


def _geom(parent, **attrs):
    return ET.SubElement(parent, "geom", **{k: str(v) for k, v in attrs.items()})


class VTDoorOpen(VTManipulationEnv):
    """robosuite task ``VTDoorOpen`` (``robosuite.make("VTDoorOpen")``), gym id ``vt_robosuite/DoorOpen-v0``."""

    uses_gripper = False
    fixed_gripper = 1.0
    # hinge axis position (world), door mid-height: far enough from the robot that the whole workspace box is
    # within easy reach (nearer, the arm could not track the box's near edge)
    hinge_base = (0.16, -0.12, 0.90)
    camera_pos = (-0.25, 0.66, 1.33)
    camera_target = (0.08, 0.03, 0.94)
    camera_fovy = 45.0
    video_camera_pos = (-0.35, 0.75, 1.4)
    video_camera_target = (0.05, 0.0, 0.95)

    def _load_task(self, arena):
        wb = arena.worldbody
        hx, hy, hz = self.hinge_base
        px, py, pz = PANEL_HALF
        cab = ET.SubElement(wb, "body", name="vt_cabinet", pos=f"{hx} {hy} {hz}")
        # carcass behind the door (static), 4 cm lower than the door; it collides with the door only (its stop
        # when closed: contype/conaffinity bit 2), not with the arm, whose wrist passes over it
        _geom(cab, name="vt_cabinet_box", type="box", pos=f"{px + 0.002 + 0.1} {py} {-0.025}",
              size=f"0.1 {py + 0.02} {pz - 0.015}", rgba="0.6 0.6 0.6 1", group=1, friction="1 0.005 0.0001",
              contype=4, conaffinity=4)
        door = ET.SubElement(cab, "body", name="vt_door", pos="0 0 0")
        ET.SubElement(door, "inertial", pos=f"0 {py} 0", mass="0.6", diaginertia="0.004 0.001 0.004")
        ET.SubElement(door, "joint", name="vt_door_hinge", type="hinge", axis="0 0 1", pos="0 0 0",
                      range="0 1.6", limited="true", damping="0.5", frictionloss="0.3", armature="0.002")
        _geom(door, name="vt_door_panel", type="box", pos=f"0 {py} 0", size=f"{px} {py - 0.003} {pz}",
              rgba="0.5 0.3 0.2 1", group=1, friction="1 0.005 0.0001", conaffinity=5)
        t = PLATE_HALF_THICKNESS
        flange_x = 0.5 * (-px - GAP - 2 * t)  # from the panel's front face to the lip's front face
        _geom(door, name="vt_door_flange", type="box", pos=f"{flange_x} {FLANGE_Y} 0",
              size=f"{0.5 * (GAP + 2 * t)} {t} {pz}", rgba="0.8 0.8 0.8 1", group=1, friction="1 0.005 0.0001")
        _geom(door, name="vt_door_lip", type="box", pos=f"{-px - GAP - t} {FLANGE_Y - 0.5 * LIP_WIDTH} 0",
              size=f"{t} {0.5 * LIP_WIDTH} {pz}", rgba="0.8 0.8 0.8 1", group=1, friction="1 0.005 0.0001")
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
        self._handle_geoms = [g("vt_door_flange"), g("vt_door_lip")]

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
        angle = rng.uniform(0.0, CURRICULUM_MAX_ANGLE) if self.curriculum else 0.0
        self.sim.data._data.qpos[self.hinge_qpos_addr] = angle
        self.sim.forward()  # the door body's pose, for the workspace and start below

    def _workspace(self):
        hook = self.door_point(HOOK_LOCAL, angle=0.0)
        z0 = self.hinge_pos[2]
        low = (hook[0] - WORKSPACE_DEPTH, hook[1] - WORKSPACE_WIDTH, z0 + Z_BAND[0])
        high = (hook[0] + (GAP_X - HOOK_LOCAL[0]), hook[1], z0 + Z_BAND[1])
        return low, high

    def _sample_start(self, rng):
        """Beside the handle on the hinge side (where the door opens towards), at handle height, in line with the
        slot: a sideways move of one step hooks it."""
        y = FLANGE_Y - LIP_WIDTH - rng.uniform(*START_BESIDE)
        x = GAP_X + rng.uniform(-0.008, 0.0)
        z = rng.uniform(TOP_Z - 0.028, Z_BAND[1])
        return self.door_point((x, y, z))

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
