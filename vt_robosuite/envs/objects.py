"""Model pieces the tasks share: the robot's geoms, its self-collision, and handles on free boxes (cubes, the peg).
"""

from __future__ import annotations

import mujoco
import numpy as np

_ROBOT_BODY_PREFIXES = ("robot0_", "gripper0_", "mount0_", "fixed_mount0_")


def robot_geom_ids(model) -> np.ndarray:
    """The geoms of the Panda, its gripper and its mount in a compiled ``MjModel``."""
    bodies = {b for b in range(model.nbody)
              if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith(_ROBOT_BODY_PREFIXES)}
    return np.array([g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in bodies], dtype=np.int64)


def disable_robot_self_collision(model) -> None:
    """Robot geoms collide only with geoms whose contype has bit 0 (the table, the objects), not with each other.

    No task needs the arm to collide with itself, and its mesh pairs dominate collision detection. A colliding robot
    geom gets contype 2 (it is not bit 0, so two robot geoms never match) and conaffinity 1 (so anything of contype 1
    still hits it); visual-only geoms (both 0) stay as they are."""
    for g in robot_geom_ids(model):
        if model.geom_contype[g] != 0:
            model.geom_contype[g] = 2
        if model.geom_conaffinity[g] != 0:
            model.geom_conaffinity[g] = 1


class FreeBox:
    """Handles of a robosuite ``BoxObject`` (free joint) whose size, mass, colour and pose change per episode."""

    def __init__(self, sim, obj):
        m = sim.model
        self.sim, self.obj = sim, obj
        self.body_id = m.body_name2id(obj.root_body)
        self.qpos_addr = m.get_joint_qpos_addr(obj.joints[0])  # (start, end) of the free joint's 7 numbers
        self.qvel_addr = m.get_joint_qvel_addr(obj.joints[0])
        self.geom_ids = [g for g in range(m.ngeom) if m.geom_bodyid[g] == self.body_id]
        self.visual_ids = [g for g in self.geom_ids if m.geom_group[g] == 1]

    def set_size(self, half) -> None:
        m = self.sim.model._model
        half = np.broadcast_to(np.asarray(half, dtype=float), (3,))
        for g in self.geom_ids:
            m.geom_size[g] = half
            m.geom_rbound[g] = float(np.linalg.norm(half))
            m.geom_aabb[g] = np.concatenate([np.zeros(3), half])

    def set_mass(self, mass: float) -> None:
        m = self.sim.model._model
        half = m.geom_size[self.geom_ids[0]]
        m.body_mass[self.body_id] = mass
        full = 2 * half
        m.body_inertia[self.body_id] = mass / 12.0 * np.array(
            [full[1] ** 2 + full[2] ** 2, full[0] ** 2 + full[2] ** 2, full[0] ** 2 + full[1] ** 2]
        )

    def set_rgb(self, rgb) -> None:
        m = self.sim.model._model
        for g in self.visual_ids:
            m.geom_rgba[g, :3] = rgb
            m.geom_matid[g] = -1

    def set_pose(self, pos, quat=(1.0, 0.0, 0.0, 0.0)) -> None:
        d = self.sim.data._data
        a, b = self.qpos_addr
        d.qpos[a:b] = np.concatenate([np.asarray(pos, float), np.asarray(quat, float)])
        a, b = self.qvel_addr
        d.qvel[a:b] = 0.0

    @property
    def half(self) -> np.ndarray:
        return np.array(self.sim.model._model.geom_size[self.geom_ids[0]])

    @property
    def pos(self) -> np.ndarray:
        return np.array(self.sim.data._data.xpos[self.body_id])

    @property
    def xmat(self) -> np.ndarray:
        return np.array(self.sim.data._data.xmat[self.body_id]).reshape(3, 3)
