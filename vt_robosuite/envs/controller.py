"""The arm's controller: robosuite's OSC_POSITION with the original benchmark's action semantics, and a compiled
copy of its control law for the physics steps within a control step.

* **Action semantics.** 1.0 on an axis is a target ``ACTION_STEP`` = 6 cm from the hand (the task clips it into its
  workspace box), and the step reaches it: robosuite's OSC with stiffness ``OSC_KP`` = 1200 and damping ratio
  ``OSC_DAMPING_RATIO`` = 1.3 moves the hand 5.5-6.5 cm per 0.2 s step (in x and y; about 5.2 cm going down) under a
  constant unit action. robosuite's default (20 Hz, stiffness 150) moves it about 1.2 cm.
* **The compiled copy.** The first physics step of each control step runs robosuite's own goal update
  (``set_goal``, gripper); the other physics steps run ``FastOSC``, the same OSC_POSITION law (robosuite's
  ``orientation_error``/``nullspace_torques``, its operational-space matrices with plain inverses for its
  pseudo-inverses, same gains and goal) without robosuite's per-call bookkeeping. ``tests/test_envs.py`` checks it
  gives the same torques as robosuite's controller.
* **Start poses.** ``place_hand_at`` puts the arm where the hand is at an episode's start point before the first
  step (inverse kinematics, no physics) and restarts robosuite's controller there.
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
from robosuite.controllers import load_part_controller_config
from robosuite.utils.control_utils import nullspace_torques, orientation_error

try:  # robosuite's jitted control utilities warn about non-contiguous inputs from its own controller
    from numba.core.errors import NumbaPerformanceWarning

    warnings.filterwarnings("ignore", category=NumbaPerformanceWarning)
except ImportError:  # pragma: no cover - numba is optional for robosuite
    pass

#: 1.0 on an axis = a target this far from the hand (m), the original benchmark's step
ACTION_STEP = 0.06
#: OSC stiffness and damping ratio (robosuite's defaults: 150 and 1): the hand covers ACTION_STEP within one 0.2 s step
OSC_KP = 1200.0
OSC_DAMPING_RATIO = 1.3  # over-damped a little: the hand carries less speed into the next step


def osc_position_config() -> dict:
    """robosuite's OSC_POSITION part controller (delta xyz in [-1, 1] -> +-ACTION_STEP goal offsets, stiffness
    OSC_KP, damping ratio OSC_DAMPING_RATIO) + Panda gripper."""
    cfg = load_part_controller_config(default_controller="OSC_POSITION")
    cfg["kp"] = OSC_KP
    cfg["damping_ratio"] = OSC_DAMPING_RATIO
    cfg["output_max"] = [ACTION_STEP] * 3
    cfg["output_min"] = [-ACTION_STEP] * 3
    cfg["gripper"] = {"type": "GRIP"}
    return {"type": "BASIC", "body_parts": {"right": cfg}}


def _osc_torques(jacp, jacr, M, qvel, qpos, bias, ref_pos, ref_ori, P, i0, i1):
    """robosuite OSC (uncoupled position/orientation, fixed impedance) torques for the dofs ``i0:i1``.

    robosuite's ``opspace_matrices`` inverts J M^-1 J^T and its two diagonal blocks with SVD pseudo-inverses; here
    they are plain inverses (the same matrices, 1e-14 apart: in the workspace boxes the arm is far from singular,
    and a test compares with robosuite's controller), which halves the cost of the 49 inner physics steps.

    ``P`` packs what is constant within a control step: desired world position (3), desired world orientation (9,
    row-major), kp (6), kd (6), nullspace posture (n), torque limits low (n) and high (n)."""
    n = i1 - i0
    desired_pos = P[0:3]
    desired_ori = np.ascontiguousarray(P[3:12]).reshape(3, 3)
    kp = P[12:18]
    kd = P[18:24]
    initial_joint = np.ascontiguousarray(P[24 : 24 + n])
    lo = P[24 + n : 24 + 2 * n]
    hi = P[24 + 2 * n : 24 + 3 * n]
    J_pos = np.ascontiguousarray(jacp[:, i0:i1])
    J_ori = np.ascontiguousarray(jacr[:, i0:i1])
    J_full = np.vstack((J_pos, J_ori))
    mass = np.ascontiguousarray(M[i0:i1, i0:i1])
    ref_pos_vel = jacp @ qvel
    ref_ori_vel = jacr @ qvel
    ori_error = orientation_error(desired_ori, np.ascontiguousarray(ref_ori).reshape(3, 3))
    desired_force = (desired_pos - ref_pos) * kp[0:3] + (-ref_pos_vel) * kd[0:3]
    desired_torque = ori_error * kp[3:6] + (-ref_ori_vel) * kd[3:6]
    mass_inv = np.linalg.inv(mass)
    lambda_full_inv = J_full @ mass_inv @ J_full.T  # its diagonal blocks are J_pos M^-1 J_pos^T, J_ori M^-1 J_ori^T
    lambda_full = np.linalg.inv(lambda_full_inv)
    lambda_pos = np.linalg.inv(np.ascontiguousarray(lambda_full_inv[:3, :3]))
    lambda_ori = np.linalg.inv(np.ascontiguousarray(lambda_full_inv[3:, 3:]))
    nullspace = np.eye(n) - (mass_inv @ J_full.T @ lambda_full) @ J_full
    wrench = np.concatenate((lambda_pos @ desired_force, lambda_ori @ desired_torque))
    torques = J_full.T @ wrench + bias[i0:i1]
    torques = torques + nullspace_torques(
        mass, nullspace, initial_joint, np.ascontiguousarray(qpos[i0:i1]), np.ascontiguousarray(qvel[i0:i1])
    )
    return np.minimum(np.maximum(torques, lo), hi)


try:  # compile it (robosuite's control utilities are numba-jitted too; same functions, same math)
    import numba

    _osc_torques_jit = numba.njit(cache=True)(_osc_torques)
except ImportError:  # pragma: no cover
    _osc_torques_jit = _osc_torques


class FastOSC:
    """robosuite's OSC_POSITION ``run_controller`` (fixed base, fixed impedance, no interpolator), minus overhead:
    the same control law (robosuite's ``orientation_error``/``nullspace_torques``, its operational-space matrices,
    gains, goal and nullspace posture) compiled into one function. Call ``prepare()`` after each goal change."""

    def __init__(self, env, jit: bool = True):
        robot = env.robots[0]
        self.arm = robot.arms[0]
        self.ctrl = robot.part_controllers[self.arm]
        c = self.ctrl
        assert c.interpolator_pos is None and c.interpolator_ori is None and c.impedance_mode == "fixed"
        assert c.input_ref_frame == "base" and c.uncoupling
        self.m, self.d = env.sim.model._model, env.sim.data._data
        self.site = env.sim.model.site_name2id(c.ref_name)
        qi = np.asarray(c.qvel_index)
        assert np.all(np.diff(qi) == 1), "arm dofs must be contiguous"
        self.i0, self.i1 = int(qi[0]), int(qi[-1]) + 1
        nv = self.m.nv
        self.jacp, self.jacr, self.M = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros((nv, nv))
        self.act = np.asarray(robot._ref_actuators_indexes_dict[self.arm])
        self.act_slice = slice(int(self.act[0]), int(self.act[-1]) + 1) if np.all(np.diff(self.act) == 1) else self.act
        self.lo = np.ascontiguousarray(env.sim.model.actuator_ctrlrange[self.act, 0])
        self.hi = np.ascontiguousarray(env.sim.model.actuator_ctrlrange[self.act, 1])
        self.fn = _osc_torques_jit if jit else _osc_torques
        n = self.i1 - self.i0
        self.P = np.zeros(24 + 3 * n)
        # The robot base is welded to the world: the base-centre velocity robosuite subtracts is identically zero.
        base_site = env.sim.model.site_name2id(f"{c.naming_prefix}{c.part_name}_center")
        jp = np.zeros((3, nv))
        mujoco.mj_jacSite(self.m, self.d, jp, None, base_site)
        assert not jp.any(), "fast OSC assumes a fixed robot base"
        self.prepare()

    def prepare(self) -> None:
        """Pack the controller's current goal, gains and posture (constant until the next ``set_goal``)."""
        c, P, n = self.ctrl, self.P, self.i1 - self.i0
        origin_ori = np.asarray(c.origin_ori, dtype=np.float64)
        P[0:3] = np.asarray(c.origin_pos, dtype=np.float64) + origin_ori @ np.asarray(c.goal_pos, dtype=np.float64)
        P[3:12] = (origin_ori @ np.asarray(c.goal_ori, dtype=np.float64)).reshape(-1)
        P[12:18] = c.kp
        P[18:24] = c.kd
        P[24 : 24 + n] = c.initial_joint
        P[24 + n : 24 + 2 * n] = self.lo
        P[24 + 2 * n :] = self.hi

    def torques(self) -> np.ndarray:
        m, d = self.m, self.d
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        mujoco.mj_fullM(m, self.M, d.qM)
        return self.fn(
            self.jacp, self.jacr, self.M, d.qvel, d.qpos, d.qfrc_bias, d.site_xpos[self.site], d.site_xmat[self.site],
            self.P, self.i0, self.i1,
        )

    def __call__(self) -> None:
        self.d.ctrl[self.act_slice] = self.torques()


def place_hand_at(sim, robot, eef_site: int, arm_qpos, target, iters: int = 100) -> None:
    """Put the arm (kinematically) where the end effector site is at ``target`` with robosuite's start
    orientation, by damped least squares, then restart the robot's controllers there (goal = current pose,
    nullspace posture = it)."""
    m, d = sim.model._model, sim.data._data
    mujoco.mj_kinematics(m, d)
    target_ori = d.site_xmat[eef_site].reshape(3, 3).copy()
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    dofs = np.asarray(robot._ref_joint_vel_indexes)
    lo, hi = m.jnt_range[robot._ref_joint_indexes].T
    for _ in range(iters):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        err_p = np.asarray(target) - d.site_xpos[eef_site]
        err_o = orientation_error(target_ori, d.site_xmat[eef_site].reshape(3, 3).copy())
        if np.linalg.norm(err_p) < 1e-5 and np.linalg.norm(err_o) < 1e-4:
            break
        mujoco.mj_jacSite(m, d, jacp, jacr, eef_site)
        J = np.vstack([jacp[:, dofs], jacr[:, dofs]])
        err = np.concatenate([err_p, err_o])
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
        d.qpos[arm_qpos] = np.clip(d.qpos[arm_qpos] + dq, lo, hi)
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    robot.composite_controller.update_state()
    for controller in robot.part_controllers.values():
        controller.update_initial_joints(np.array(d.qpos[arm_qpos]))  # forced update + OSC resets its goal to here
