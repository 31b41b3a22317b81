"""Pick: grasp a cube and lift it above 5 cm.

Goal: a cube (half size 1.8-2.6 cm, mass 0.05-0.3 kg, random colour and yaw) lies at a random place in the
workspace (15 x 15 cm, 5 cm inside the box's walls); the hand starts above it; grasp it and lift its bottom more
than ``LIFT_THRESHOLD`` = 5 cm above the table.

Action: ``Box(-1, 1, (4,))``: end-effector target offset (x, y, z) and the gripper command (> 0 closes, < 0 opens;
robosuite's Panda gripper moves its fingers 20 % of their range per step in the commanded direction). 1.0 on an
axis = a target 6 cm away, which the 0.2 s control step reaches (see docs/envs.md); the target is clipped into the
workspace box, 25 x 25 cm and from 0.5 to 10 cm above the table top. As in the original benchmark's published
code, the hand's x and y stay over the cube's start position (the x and y of the action are ignored);
``xy_control=True`` gives the harder variant in which they move the hand. Values outside [-1, 1] are clipped.

Reward: ``10 * (min(lift, 0.05) - 0.05) - 2 * d(hand, cube)`` (dense, <= 0), ``+25`` on success (which terminates the
episode).

info: ``is_success``, ``contact``, ``lift`` (m, cube bottom above the table), ``hand_to_cube`` (m), ``cube_mass``,
``cube_half_size``.
"""

from __future__ import annotations

import numpy as np
from robosuite.models.objects import BoxObject
from robosuite.utils.placement_samplers import UniformRandomSampler

from vt_robosuite.envs.base import SUCCESS_BONUS, VTManipulationEnv
from vt_robosuite.envs.controller import ACTION_STEP
from vt_robosuite.envs.objects import FreeBox

LIFT_THRESHOLD = 0.05
HALF_RANGE = (0.018, 0.026)
#: workspace box, relative to the table top's centre (x, y) and to the table top (z)
WORKSPACE_HALF_XY = 0.125
WORKSPACE_Z = (0.005, 0.10)
START_Z = (0.06, 0.09)  # end effector above the table top at the start


class VTPick(VTManipulationEnv):
    """robosuite task ``VTPick``, gym id ``vt_robosuite/Pick-v0``."""

    uses_gripper = True
    camera_pos = (0.42, 0.3, 1.32)
    camera_target = (-0.07, 0.0, 0.9)
    camera_fovy = 45.0
    video_camera_pos = (0.45, 0.35, 1.35)
    video_camera_target = (-0.1, 0.0, 0.88)
    workspace_centre = (-0.05, 0.0)

    def __init__(self, xy_control: bool = False, **kwargs):
        self.xy_control = bool(xy_control)
        super().__init__(**kwargs)

    def _load_task(self, arena):
        self.cube = BoxObject(
            name="cube", size=[HALF_RANGE[1]] * 3, rgba=[0.8, 0.2, 0.2, 1], friction=[1.5, 0.005, 0.0001]
        )
        self.sampler = UniformRandomSampler(
            name="PickSampler", mujoco_objects=self.cube,
            x_range=tuple(self.workspace_centre[0] + s * (WORKSPACE_HALF_XY - 0.05) for s in (-1, 1)),
            y_range=tuple(self.workspace_centre[1] + s * (WORKSPACE_HALF_XY - 0.05) for s in (-1, 1)),
            rotation=(-0.3, 0.3), rotation_axis="z", ensure_object_boundary_in_range=False,
            ensure_valid_placement=False, reference_pos=self.table_offset, rng=self.rng,
        )
        return [self.cube]

    def _setup_references(self):
        super()._setup_references()
        self.box = FreeBox(self.sim, self.cube)

    def _randomize_episode(self, rng):
        half = rng.uniform(*HALF_RANGE)
        self.box.set_size(half)
        self.box.set_mass(rng.uniform(0.05, 0.3))
        self.box.set_rgb(rng.uniform(0.1, 0.95, size=3))
        pos, quat, _ = self.sampler.sample()[self.cube.name]
        self.box.set_pose([pos[0], pos[1], self.table_offset[2] + half], quat)

    def _workspace(self):
        (cx, cy), h, top = self.workspace_centre, WORKSPACE_HALF_XY, self.table_offset[2]
        return (cx - h, cy - h, top + WORKSPACE_Z[0]), (cx + h, cy + h, top + WORKSPACE_Z[1])

    def _sample_start(self, rng):
        self.sim.forward()  # the cube's pose, just set
        p = self.box.pos
        return np.array([p[0], p[1], self.table_offset[2] + rng.uniform(*START_Z)])

    def _arm_command(self, a):
        cmd = super()._arm_command(a)
        if not self.xy_control:  # hold x, y over the cube's start position
            cmd[:2] = np.clip((self._start_xy - self.eef_pos[:2]) / ACTION_STEP, -1.0, 1.0)
        return cmd

    def _after_robot_placed(self, rng):
        self._start_xy = self.eef_pos[:2].copy()

    def lift(self) -> float:
        return float(self.box.pos[2] - self.box.half[2] - self.table_offset[2])

    def reward(self, action=None):
        if self._check_success():
            return SUCCESS_BONUS
        reach = float(np.linalg.norm(self.eef_pos - self.box.pos))
        return 10.0 * (min(self.lift(), LIFT_THRESHOLD) - LIFT_THRESHOLD) - 2.0 * reach

    def _check_success(self):
        return self.lift() > LIFT_THRESHOLD

    def _task_info(self):
        return {
            "lift": self.lift(),
            "hand_to_cube": float(np.linalg.norm(self.eef_pos - self.box.pos)),
            "cube_mass": float(self.sim.model._model.body_mass[self.box.body_id]),
            "cube_half_size": float(self.box.half[0]),
        }
