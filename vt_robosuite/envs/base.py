"""Shared machinery of the visuo-tactile robosuite tasks.

``VTManipulationEnv`` is a robosuite ``ManipulationEnv`` (one Panda on a table, robosuite's OSC_POSITION controller at
5 Hz, 50 physics steps of 4 ms per control step) that adds what the four tasks share:

* **Action semantics of the original benchmark.** 1.0 on an axis is a target ``ACTION_STEP`` = 6 cm from the hand,
  clipped into the task's workspace box (``_workspace``), and the step reaches it: robosuite's OSC with stiffness
  ``OSC_KP`` = 1200 and damping ratio ``OSC_DAMPING_RATIO`` = 1.3 moves the hand 5.5-6.5 cm per 0.2 s step (in x
  and y; about 5.2 cm going down) under a constant unit action.
  robosuite's default (20 Hz, stiffness 150) moves it about 1.2 cm; at 5 Hz with robosuite's 2 ms physics step the
  step costs 100 physics steps and the env falls under 100 steps/s, so the physics step is 4 ms.
* **Wrist F/T within the step.** ``step`` runs robosuite's physics loop itself and reads the Panda's wrist sensors
  (``gripper0_right_force_ee`` / ``gripper0_right_torque_ee``, site ``gripper0_right_ft_frame``) at every second
  physics step, giving ``wrench_history`` (K = ``WRENCH_SAMPLES`` = 25 rows, 6): row j is the wrench at the start
  of physics step 2j + 1, t = (8 j + 4) ms into the step; ``wrench`` is its last row.
  *Frame and sign:* the wrench is the one the environment exerts on the hand (fingers included), at the sensor site,
  in **world axes** (x forward, y left, z up), with the static weight of the hand and fingers removed: at rest it
  reads ~0; in free motion only inertial terms show; pressing down onto a surface gives Fz > 0. A held object's
  weight shows up, as on a real gravity-compensated sensor. Gaussian noise (``force_noise_std`` N,
  ``torque_noise_std`` N m, default 0: the original's touch is noise-free; 0.5 and 0.02 are the "noisy touch"
  condition) is added to every sample, drawn from the seeded episode generator.
* **Contact flag.** ``info["contact"]``: the force magnitude exceeded ``CONTACT_FORCE_THRESHOLD`` = 15 N in some
  row of ``wrench_history``.
* **Occluders**, see ``occluders.py`` (default none); **fast camera**, see ``rendering.py``.
* **Fast control path.** The first physics step of each control step runs robosuite's own goal update
  (``set_goal``, gripper); the other 49 run ``_FastOSC``, the same OSC_POSITION law (robosuite's
  ``orientation_error``/``nullspace_torques``, its operational-space matrices with plain inverses for its
  pseudo-inverses, same gains and goal) without robosuite's per-call bookkeeping. ``tests/test_envs.py`` checks it
  gives the same torques as robosuite's controller.
* **Fast, seeded resets.** ``hard_reset=False`` (the model is built once; per-episode randomization edits the live
  model), every random draw comes from ``self.rng`` (reseeded by ``reset(seed=...)``), so the same seed and actions
  give byte-identical observations.

Subclasses implement robosuite's hooks: ``_load_task(arena)`` (objects and extra XML, returns MujocoObjects),
``_setup_references``, ``_randomize_episode`` (placement, colours, masses), ``_workspace`` and ``_sample_start``
(box and start pose), ``reward``, ``_check_success``, ``_task_info`` and optionally ``_edit_model``,
``_after_robot_placed``, ``_arm_command`` and ``_check_failure`` (early termination).
"""

from __future__ import annotations

import warnings
from collections import OrderedDict

import mujoco
import numpy as np
from robosuite.controllers import load_part_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.control_utils import nullspace_torques, orientation_error

from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION, Occluders, add_occluders, check_occlusion
from vt_robosuite.envs.rendering import HIDDEN_GROUP, OBS_GROUPS, VIDEO_GROUPS, FastCamera

try:  # robosuite's jitted control utilities warn about non-contiguous inputs from its own controller
    from numba.core.errors import NumbaPerformanceWarning

    warnings.filterwarnings("ignore", category=NumbaPerformanceWarning)
except ImportError:  # pragma: no cover - numba is optional for robosuite
    pass

from vt_robosuite.envs.registration import CONTROL_FREQ  # noqa: E402  (the one home of the control rate)

CONTACT_FORCE_THRESHOLD = 15.0  # N
SUCCESS_BONUS = 25.0  # sparse reward on success, every task (the original benchmark's scale)
#: Control scheme (see the module docstring): 5 Hz control, 4 ms physics steps, 50 physics steps per control step.
PHYSICS_TIMESTEP = 0.004  # s
#: 1.0 on an axis = a target this far from the hand (m), the original benchmark's step
ACTION_STEP = 0.06
#: OSC stiffness and damping ratio (robosuite's defaults: 150 and 1): the hand covers ACTION_STEP within one 0.2 s step
OSC_KP = 1200.0
OSC_DAMPING_RATIO = 1.3  # over-damped a little: the hand carries less speed into the next step
#: wrist wrench samples per control step (``wrench_history`` rows), spread evenly over the physics steps
WRENCH_SAMPLES = 25
TASK_CAMERA = "vt_taskview"
ROBOT_PROXY_GROUP = 2  # robot collision geoms, drawn in observations
ROBOT_VISUAL_GROUP = 3  # robot visual meshes, drawn only in render() frames
OFFVIEW_GROUP = 4  # static scenery outside the task camera's view, drawn only in render() frames

# Colours for the robot's collision meshes when they stand in for the visual meshes in observations.
_PANDA_WHITE = np.array([0.92, 0.92, 0.92, 1.0])
_PANDA_DARK = np.array([0.25, 0.25, 0.27, 1.0])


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


def lookat_quat(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """MuJoCo camera quaternion (w, x, y, z) looking from ``pos`` at ``target`` (camera -z forward, +y up)."""
    pos, target, up = (np.asarray(v, dtype=float) for v in (pos, target, up))
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)
    mat = np.stack([right, cam_up, -fwd], axis=1)  # columns: camera x, y, z in world
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return quat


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


class _FastOSC:
    """robosuite's OSC_POSITION ``run_controller`` (fixed base, fixed impedance, no interpolator), minus overhead:
    the same control law (robosuite's ``orientation_error``/``nullspace_torques``, its operational-space matrices,
    gains, goal and nullspace posture) compiled into one function. Call ``prepare()`` after each goal change."""

    def __init__(self, env: "VTManipulationEnv", jit: bool = True):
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


class VTManipulationEnv(ManipulationEnv):
    """Base of the visuo-tactile tasks (not a task itself). See the module docstring."""

    #: whether the policy commands the gripper (action dim 4) or not (dim 3, the gripper gets ``fixed_gripper``)
    uses_gripper = False
    #: gripper command used when the policy does not command it (+1 closes, -1 opens)
    fixed_gripper = 1.0
    #: table size and top-centre
    table_full_size = (0.8, 0.8, 0.05)
    table_offset = (0.0, 0.0, 0.8)
    #: task camera: position and the point it looks at (world frame); also where occluders are aimed
    camera_pos = (0.55, 0.0, 1.35)
    camera_target = (0.0, 0.0, 0.85)
    camera_fovy = 45.0
    #: render() camera (videos, docs images): ``None`` = the task camera
    video_camera_pos = None
    video_camera_target = None
    #: starting end-effector position: a box (low, high) sampled per episode (world frame); tasks may override
    #: ``_sample_start``
    eef_start_low = (-0.12, -0.05, 0.95)
    eef_start_high = (-0.08, 0.05, 1.0)
    #: workspace box (world frame, end-effector site): every commanded target is clipped into it; tasks may
    #: override ``_workspace`` to place it relative to the episode's objects
    workspace_low = (-0.3, -0.3, 0.82)
    workspace_high = (0.2, 0.3, 1.2)

    def __init__(
        self,
        occlusion: str = DEFAULT_OCCLUSION,
        camera_size: int = 84,
        curriculum: bool = False,
        render_size: int = 256,
        force_noise_std: float = 0.0,
        torque_noise_std: float = 0.0,
        seed: int | None = None,
        lite_physics: bool = True,
        **kwargs,
    ):
        self.occlusion = check_occlusion(occlusion)
        if int(camera_size) < 8:
            raise ValueError(f"camera_size must be >= 8, got {camera_size}")
        self.camera_size = int(camera_size)
        self.render_size = int(render_size)
        self.curriculum = bool(curriculum)
        self.force_noise_std = float(force_noise_std)
        self.torque_noise_std = float(torque_noise_std)
        self._camera = None
        self._video_camera = None
        self.wrench_history = None
        self._contact = False
        # robosuite seeds self.rng at construction; our episode generator is the same object (samplers hold it).
        super().__init__(
            robots="Panda",
            controller_configs=osc_position_config(),
            gripper_types="default",
            initialization_noise=None,
            use_camera_obs=False,
            has_renderer=False,
            has_offscreen_renderer=False,
            render_camera=None,
            control_freq=CONTROL_FREQ,
            lite_physics=lite_physics,
            horizon=10**9,  # episode limits belong to gymnasium's TimeLimit
            ignore_done=True,
            hard_reset=False,
            renderer="mujoco",
            seed=seed,
            **kwargs,
        )

    def initialize_time(self, control_freq):
        super().initialize_time(control_freq)
        self.model_timestep = PHYSICS_TIMESTEP  # robosuite's is a global macro (2 ms); ours is set in the model too

    # ------------------------------------------------------------------ model
    def _load_model(self):
        super()._load_model()
        robot = self.robots[0]
        robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        arena.set_camera(
            camera_name=TASK_CAMERA,
            pos=self.camera_pos,
            quat=lookat_quat(self.camera_pos, self.camera_target),
            camera_attribs={"fovy": str(self.camera_fovy)},
        )
        if self.video_camera_pos is not None:
            arena.set_camera(
                camera_name="vt_videoview",
                pos=self.video_camera_pos,
                quat=lookat_quat(self.video_camera_pos, self.video_camera_target),
                camera_attribs={"fovy": "45"},
            )
        add_occluders(arena.worldbody)
        objects = self._load_task(arena)
        self.model = ManipulationTask(
            mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots], mujoco_objects=objects
        )
        self.model.root.find("option").set("timestep", str(PHYSICS_TIMESTEP))
        self._edit_model(self.model)

    def _edit_model(self, model) -> None:
        """Hook: change the merged task model (e.g. attach a geom to the hand) before it is compiled."""

    def _load_task(self, arena) -> list:
        """Add the task's objects (returned, robosuite MujocoObjects) and any extra XML to ``arena``."""
        return []

    def _initialize_sim(self, xml_string=None):
        super()._initialize_sim(xml_string)
        self._prepare_render_groups()

    def _prepare_render_groups(self):
        """Move the robot's heavy visual meshes to group 3 and show its collision meshes (group 2) instead."""
        m = self.sim.model._model
        robot_bodies = set()
        for b in range(m.nbody):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ""
            if name.startswith(("robot0_", "gripper0_", "mount0_", "fixed_mount0_")):
                robot_bodies.add(b)
        for g in range(m.ngeom):
            if int(m.geom_bodyid[g]) not in robot_bodies:
                continue
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0:
                m.geom_group[g] = ROBOT_VISUAL_GROUP
            else:
                m.geom_group[g] = ROBOT_PROXY_GROUP
                dark = "finger" in name or "pad" in name or "mount0_" in name
                m.geom_rgba[g] = _PANDA_DARK if dark else _PANDA_WHITE
            # No robot self-collision (not needed by the tasks, and the arm's mesh pairs dominate collision
            # detection): robot geoms collide only with geoms whose contype has bit 0 (table, objects).
            if m.geom_contype[g] != 0:
                m.geom_contype[g] = 2
            if m.geom_conaffinity[g] != 0:
                m.geom_conaffinity[g] = 1
        # robosuite's eef-target markers (mocap bodies, visual only) and anything else left in group 2: never drawn.
        for g in range(m.ngeom):
            if m.geom_group[g] == ROBOT_PROXY_GROUP and int(m.geom_bodyid[g]) not in robot_bodies:
                m.geom_group[g] = HIDDEN_GROUP
        self._robot_proxy_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_group[g] == ROBOT_PROXY_GROUP], dtype=np.int64
        )
        # Joint-axis markers etc. are sites (not drawn). Robot links 7/hand are dark on a real Panda.
        for g in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if m.geom_group[g] == ROBOT_PROXY_GROUP and ("link7" in name or "link0" in name):
                m.geom_rgba[g] = _PANDA_DARK if "link7" in name else _PANDA_WHITE

    def _cull_offview_scenery(self):
        """Static visual geoms whose bounding sphere lies outside the task camera's frustum go to OFFVIEW_GROUP:
        they could not appear in ``pixels`` but each still costs a draw call on a software renderer."""
        m, d = self.sim.model._model, self.sim.data._data
        mujoco.mj_kinematics(m, d)
        cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, TASK_CAMERA)
        p, R = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
        t = np.tan(np.deg2rad(m.cam_fovy[cam]) / 2)
        norm = np.sqrt(1 + t * t)
        occ = set(self._occluders.geom_ids.tolist())
        for g in range(m.ngeom):
            if m.geom_group[g] != 1 or g in occ or m.body_weldid[m.geom_bodyid[g]] != 0:
                continue
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                continue
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("table_leg") and p[2] > self.table_offset[2]:
                m.geom_group[g] = OFFVIEW_GROUP  # under the table top, seen from above
                continue
            v = R.T @ (d.geom_xpos[g] - p)
            r = m.geom_rbound[g]
            depth = -v[2]
            out = depth < -r or any((s * v[k] - t * depth) / norm > r for k in (0, 1) for s in (1, -1))
            if out:
                m.geom_group[g] = OFFVIEW_GROUP

    def _setup_references(self):
        super()._setup_references()
        m = self.sim.model
        self._force_adr = m.sensor_adr[m.sensor_name2id("gripper0_right_force_ee")]
        self._torque_adr = m.sensor_adr[m.sensor_name2id("gripper0_right_torque_ee")]
        self._ft_site = m.site_name2id("gripper0_right_ft_frame")
        self._ft_body = int(m.site_bodyid[self._ft_site])
        self._eef_site = self.robots[0].eef_site_id["right"]
        grip_joints = self.robots[0].gripper_joints["right"]
        self._finger_qpos = [m.get_joint_qpos_addr(j) for j in grip_joints]
        self._arm_qpos = np.asarray(self.robots[0]._ref_joint_pos_indexes)
        self._occluders = Occluders(m._model)
        self._n_substeps = int(round(self.control_timestep / self.model_timestep))
        if self._n_substeps % WRENCH_SAMPLES:
            raise ValueError(f"{self._n_substeps} physics steps per control step do not split into {WRENCH_SAMPLES}")
        self._sample_every = self._n_substeps // WRENCH_SAMPLES
        k = WRENCH_SAMPLES
        self._raw_ft, self._raw_rot, self._raw_arm = np.zeros((k, 6)), np.zeros((k, 9)), np.zeros((k, 3))
        self._gravity = np.array(m._model.opt.gravity)
        if not getattr(self, "_culled", False):
            self._cull_offview_scenery()
            self._culled = True

    def _setup_observables(self):
        # Observations are assembled directly in _get_observations; robosuite's observable machinery (updated
        # at every physics step) is not used.
        return OrderedDict()

    # ------------------------------------------------------------------ reset
    def seed_episode(self, seed: int | None) -> None:
        """Reseed the episode generator in place (robosuite's placement samplers hold the same object)."""
        if seed is not None:
            self.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state

    def reset(self, seed: int | None = None):
        self.seed_episode(seed)
        return super().reset()

    def _reset_internal(self):
        super()._reset_internal()  # sim reset, robot to its init pose, controllers reset
        rng = self.rng
        self._randomize_episode(rng)
        low, high = self._workspace()
        self.workspace = (np.asarray(low, dtype=float), np.asarray(high, dtype=float))
        self._move_eef_to(np.clip(self._sample_start(rng), *self.workspace))
        if not self.uses_gripper:  # start with the fingers where the fixed command holds them (no closing transient)
            closed = self.fixed_gripper > 0
            d = self.sim.data._data
            fq = self._finger_qpos
            d.qpos[fq[0]], d.qpos[fq[1]] = (0.0, 0.0) if closed else (0.04, -0.04)
            self.robots[0].gripper["right"].current_action = np.array([-1.0, 1.0]) * (1.0 if closed else -1.0)
        self._occluders.randomize(rng, self.occlusion, self.camera_pos, self.camera_target)
        self._after_robot_placed(rng)
        self.sim.forward()
        self._fast_osc = _FastOSC(self)
        # The reset observation's history: the current (static) reading, repeated.
        d = self.sim.data._data
        self._raw_ft[:, :3] = d.sensordata[self._force_adr : self._force_adr + 3]
        self._raw_ft[:, 3:] = d.sensordata[self._torque_adr : self._torque_adr + 3]
        self._raw_rot[:] = d.site_xmat[self._ft_site]
        self._raw_arm[:] = d.subtree_com[self._ft_body] - d.site_xpos[self._ft_site]
        self.wrench_history = self._wrench_from_raw()
        self._contact = False

    def _randomize_episode(self, rng: np.random.Generator) -> None:
        """Per-episode randomization of the task (object placement, colours, masses): edit the live model."""

    def _workspace(self) -> tuple:
        """This episode's workspace box (low, high), world frame; called after ``_randomize_episode``."""
        return self.workspace_low, self.workspace_high

    def _sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """This episode's start position of the end effector (clipped into the workspace box)."""
        return rng.uniform(np.asarray(self.eef_start_low), np.asarray(self.eef_start_high))

    def _after_robot_placed(self, rng: np.random.Generator) -> None:
        """Hook run after the arm is at its start pose (e.g. put a peg in the hand)."""

    def _move_eef_to(self, target, iters: int = 100) -> None:
        """Put the arm (kinematically) where the end effector is at ``target`` with robosuite's start orientation,
        by damped least squares, then restart the controller there (goal = current pose, nullspace posture = it)."""
        m, d = self.sim.model._model, self.sim.data._data
        qa = self._arm_qpos
        mujoco.mj_kinematics(m, d)
        target_ori = d.site_xmat[self._eef_site].reshape(3, 3).copy()
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        dofs = np.asarray(self.robots[0]._ref_joint_vel_indexes)
        for _ in range(iters):
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            err_p = np.asarray(target) - d.site_xpos[self._eef_site]
            err_o = orientation_error(target_ori, d.site_xmat[self._eef_site].reshape(3, 3).copy())
            if np.linalg.norm(err_p) < 1e-5 and np.linalg.norm(err_o) < 1e-4:
                break
            mujoco.mj_jacSite(m, d, jacp, jacr, self._eef_site)
            J = np.vstack([jacp[:, dofs], jacr[:, dofs]])
            err = np.concatenate([err_p, err_o])
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
            d.qpos[qa] += dq
            lo, hi = m.jnt_range[self.robots[0]._ref_joint_indexes].T
            d.qpos[qa] = np.clip(d.qpos[qa], lo, hi)
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        robot = self.robots[0]
        robot.composite_controller.update_state()
        for c in robot.part_controllers.values():
            c.update_initial_joints(np.array(d.qpos[qa]))  # forced update + OSC resets its goal to here

    # ------------------------------------------------------------------ step
    @property
    def wrench_history_length(self) -> int:
        return WRENCH_SAMPLES

    @property
    def task_action_dim(self) -> int:
        return 4 if self.uses_gripper else 3

    def check_action(self, action) -> np.ndarray:
        """Validate and clip an action; raises ``ValueError`` (nothing touched) when it is malformed."""
        if np.iscomplexobj(action):  # float64 conversion would drop the imaginary part with only a warning
            raise ValueError(f"action of shape ({self.task_action_dim},) must be real, got complex {np.asarray(action).tolist()}")
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"action must be a numeric array of shape ({self.task_action_dim},): {e}") from None
        if a.shape != (self.task_action_dim,):
            raise ValueError(
                f"action must have shape ({self.task_action_dim},) for {type(self).__name__}, got shape {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action of shape ({self.task_action_dim},) contains NaN or inf: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _arm_command(self, a: np.ndarray) -> np.ndarray:
        """Policy action (x, y, z in [-1, 1]) -> the controller's delta command: the target ``eef + ACTION_STEP * a``
        clipped into the workspace box, as an offset in action units (robosuite scales it by ACTION_STEP again)."""
        eef = self.eef_pos
        target = np.clip(eef + ACTION_STEP * a[:3], *self.workspace)
        return (target - eef) / ACTION_STEP

    def _policy_step(self, full_action) -> None:
        """First physics step of a control step: robosuite's goal update for arm and gripper (``set_goal``), the
        gripper's controller, the arm torques. This is ``FixedBaseRobot.control(policy_step=True)`` without its
        proprioception buffers (robosuite observables, not used here)."""
        robot = self.robots[0]
        cc = robot.composite_controller
        for c in cc.part_controllers.values():
            c.new_update = True  # the state changed since the last goal: let set_goal's update() refresh it
        cc.update_state()
        cc.set_goal(full_action)
        for part, c in cc.part_controllers.items():
            if part == self._fast_osc.arm:
                self._fast_osc.prepare()
                self._fast_osc()
                c.new_update = True
            else:
                idx = robot._ref_actuators_indexes_dict[part]
                lo = self.sim.model.actuator_ctrlrange[idx, 0]
                hi = self.sim.model.actuator_ctrlrange[idx, 1]
                self.sim.data.ctrl[idx] = np.clip(c.run_controller(), lo, hi)

    def _simulate(self, full_action) -> None:
        """The physics steps of one control step under one action; every ``_sample_every``-th one records the wrist
        wrench into ``wrench_history`` (WRENCH_SAMPLES rows)."""
        sim, fast, n, every = self.sim, self._fast_osc, self._n_substeps, self._sample_every
        d = sim.data._data
        raw, rot, arm = self._raw_ft, self._raw_rot, self._raw_arm
        fa, ta, site, body = self._force_adr, self._torque_adr, self._ft_site, self._ft_body
        lite = self.lite_physics
        for i in range(n):
            if lite:
                sim.step1()
            else:
                sim.forward()
            if i == 0:
                self._policy_step(full_action)
            else:
                fast()
            if lite:
                sim.step2()
            else:
                sim.step()
            if (i + 1) % every:
                continue
            # the sensors, site frame and hand COM all belong to the state before this step's integration
            j = i // every
            raw[j, :3] = d.sensordata[fa : fa + 3]
            raw[j, 3:] = d.sensordata[ta : ta + 3]
            rot[j] = d.site_xmat[site]
            arm[j] = d.subtree_com[body] - d.site_xpos[site]
        self.wrench_history = self._wrench_from_raw()

    def _wrench_from_raw(self) -> np.ndarray:
        """External wrench on the hand, world axes, at the sensor site, hand weight removed (see module doc).

        MuJoCo's force/torque sensors give the wrench the arm (parent) exerts on the hand (child), in the site frame.
        Static balance of the hand: parent wrench + weight + external wrench = 0."""
        R = self._raw_rot.reshape(-1, 3, 3)
        f = np.einsum("nij,nj->ni", R, self._raw_ft[:, :3])
        t = np.einsum("nij,nj->ni", R, self._raw_ft[:, 3:])
        weight = self.sim.model._model.body_subtreemass[self._ft_body] * self._gravity
        out = np.empty((WRENCH_SAMPLES, 6), dtype=np.float64)
        out[:, :3] = -f - weight
        out[:, 3:] = -t - np.cross(self._raw_arm, weight)
        if self.force_noise_std > 0 or self.torque_noise_std > 0:
            noise = self.rng.standard_normal(out.shape)
            out[:, :3] += noise[:, :3] * self.force_noise_std
            out[:, 3:] += noise[:, 3:] * self.torque_noise_std
        return out.astype(np.float32)

    def step(self, action):
        """One control step (CONTROL_FREQ Hz, ``_n_substeps`` physics steps). Returns robosuite's
        (obs, reward, done, info)."""
        a = self.check_action(action)
        arm = self._arm_command(a)
        full = np.append(arm, a[3] if self.uses_gripper else self.fixed_gripper)
        self.timestep += 1
        self._simulate(full)
        self.cur_time += self.control_timestep
        hist = self.wrench_history
        self._contact = bool(np.max(np.einsum("ij,ij->i", hist[:, :3], hist[:, :3])) > CONTACT_FORCE_THRESHOLD**2)
        reward = float(self.reward(a))
        success = bool(self._check_success())
        failure = bool(self._check_failure())
        self.done = success or failure
        info = self._info(success)
        return self._get_observations(), reward, self.done, info

    def _read_wrench(self) -> np.ndarray:
        """The current external wrench (world axes, hand weight removed, no noise), from the live sensors."""
        d = self.sim.data._data
        R = d.site_xmat[self._ft_site].reshape(3, 3)
        weight = self.sim.model._model.body_subtreemass[self._ft_body] * self._gravity
        arm = d.subtree_com[self._ft_body] - d.site_xpos[self._ft_site]
        out = np.empty(6)
        out[:3] = -(R @ d.sensordata[self._force_adr : self._force_adr + 3]) - weight
        out[3:] = -(R @ d.sensordata[self._torque_adr : self._torque_adr + 3]) - np.cross(arm, weight)
        return out

    def _check_failure(self) -> bool:
        return False

    def _task_info(self) -> dict:
        return {}

    def _info(self, success: bool | None = None) -> dict:
        info = {
            "is_success": bool(self._check_success()) if success is None else success,
            "contact": self._contact,
        }
        info.update(self._task_info())
        return info

    # ------------------------------------------------------------------ observations
    def _get_observations(self, force_update=False):
        if self._camera is None:
            self._camera = FastCamera(
                self.sim.model._model, self.sim.data._data, TASK_CAMERA, self.camera_size, self.camera_size, OBS_GROUPS,
                cull=self._robot_proxy_geoms,
            )
        hist = self.wrench_history if self.wrench_history is not None else np.zeros((WRENCH_SAMPLES, 6), np.float32)
        return OrderedDict(
            pixels=self._camera.render(),
            wrench=hist[-1].copy(),
            wrench_history=hist.copy(),
            agent_pos=self.agent_pos(),
        )

    def agent_pos(self) -> np.ndarray:
        d = self.sim.data._data
        out = np.zeros(4, dtype=np.float32)
        out[:3] = d.site_xpos[self._eef_site]
        if self.uses_gripper:
            out[3] = d.qpos[self._finger_qpos[0]] - d.qpos[self._finger_qpos[1]]
        return out

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.sim.data._data.site_xpos[self._eef_site])

    @property
    def gripper_opening(self) -> float:
        d = self.sim.data._data
        return float(d.qpos[self._finger_qpos[0]] - d.qpos[self._finger_qpos[1]])

    def render_frame(self, size: int | None = None) -> np.ndarray:
        """A larger RGB frame for videos: full visual meshes, shadows and 4x MSAA, from the video camera."""
        if self._video_camera is None:
            cam = "vt_videoview" if self.video_camera_pos is not None else TASK_CAMERA
            s = int(size or self.render_size)
            self._video_camera = FastCamera(
                self.sim.model._model, self.sim.data._data, cam, s, s, VIDEO_GROUPS, msaa=4, shadows=True
            )
        return self._video_camera.render()

    def render_observation_camera(self, size: int) -> np.ndarray:
        """The observation camera's view (same geom groups as ``pixels``) at another resolution."""
        cam = FastCamera(self.sim.model._model, self.sim.data._data, TASK_CAMERA, size, size, OBS_GROUPS)
        try:
            return cam.render()
        finally:
            cam.close()

    def close(self):
        for cam in (self._camera, self._video_camera):
            if cam is not None:
                cam.close()
        self._camera = self._video_camera = None
        super().close()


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
