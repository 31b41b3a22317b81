"""The base of the visuo-tactile robosuite tasks: it owns stepping.

``VTManipulationEnv`` is a robosuite ``ManipulationEnv`` (one Panda on a table, robosuite's OSC_POSITION controller at
5 Hz, 50 physics steps of 4 ms per control step) that adds what the four tasks share:

* **Action semantics of the original benchmark** (``controller.py``): 1.0 on an axis is a target ``ACTION_STEP`` =
  6 cm from the hand, clipped into the task's workspace box (``_workspace``), and the step reaches it. At 5 Hz with
  robosuite's 2 ms physics step a control step would cost 100 physics steps and the env would fall under 100
  steps/s, so the physics step is 4 ms.
* **Wrist F/T within the step** (``wrench.py``): ``step`` runs robosuite's physics loop itself and samples the wrist
  sensors at every second physics step, giving ``wrench_history`` (K = ``WRENCH_SAMPLES`` = 25 rows, 6): row j is
  the wrench at the start of physics step 2j + 1, t = (8 j + 4) ms into the step; ``wrench`` is its last row. It is
  the external wrench on the hand in world axes, its weight removed; Gaussian noise (``force_noise_std`` N,
  ``torque_noise_std`` N m, default 0: the original's touch is noise-free; 0.5 and 0.02 are the "noisy touch"
  condition) is drawn from the seeded episode generator.
* **Contact flag.** ``info["contact"]``: the force magnitude exceeded ``CONTACT_FORCE_THRESHOLD`` = 15 N in some
  row of ``wrench_history``.
* **Occluders** (``occluders.py``, default none); **fast camera** (``rendering.py``); no robot self-collision
  (``objects.disable_robot_self_collision``).
* **Fast, seeded resets.** ``hard_reset=False`` (the model is built once; per-episode randomization edits the live
  model), every random draw comes from ``self.rng`` (reseeded by ``reset(seed=...)``), so the same seed and actions
  give byte-identical observations.

Subclasses implement robosuite's hooks: ``_load_task(arena)`` (objects and extra XML, returns MujocoObjects),
``_setup_references``, ``_randomize_episode`` (placement, colours, masses), ``_workspace`` and ``_sample_start``
(box and start pose), ``reward``, ``_check_success``, ``_task_info`` and optionally ``_edit_model``,
``_after_robot_placed``, ``_arm_command`` and ``_check_failure`` (early termination).
"""

from __future__ import annotations

import numbers
from collections import OrderedDict

import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask

from vt_robosuite.envs.controller import ACTION_STEP, FastOSC, osc_position_config, place_hand_at
from vt_robosuite.envs.objects import disable_robot_self_collision, robot_geom_ids
from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION, Occluders, add_occluders, check_occlusion

# the one home of the control rate and of K, which the registry's shapes read without importing robosuite
from vt_robosuite.envs.registration import CONTROL_FREQ, WRENCH_SAMPLES
from vt_robosuite.envs.rendering import TaskCameras, cull_offview_scenery, lookat_quat, show_light_robot
from vt_robosuite.envs.wrench import WristSensor

CONTACT_FORCE_THRESHOLD = 15.0  # N
SUCCESS_BONUS = 25.0  # sparse reward on success, every task (the original benchmark's scale)
#: Control scheme (see the module docstring): 5 Hz control, 4 ms physics steps, 50 physics steps per control step.
PHYSICS_TIMESTEP = 0.004  # s
TASK_CAMERA = "vt_taskview"


def _short(values: np.ndarray, shown: int = 8) -> str:
    """An array for an error message: its first values and its shape, whatever its size."""
    flat = values.reshape(-1)
    head = ", ".join(str(v) for v in flat[:shown].tolist())
    return f"[{head}{', ...' if flat.size > shown else ''}] (shape {values.shape})"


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
        if not isinstance(curriculum, (bool, np.bool_)):  # bool("no") would switch it on
            raise ValueError(f"curriculum must be True or False, got {curriculum!r}")
        self.curriculum = bool(curriculum)
        for name, value in (("force_noise_std", force_noise_std), ("torque_noise_std", torque_noise_std)):
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (value >= 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0 (the noise's standard deviation), got {value!r}")
        self.force_noise_std = float(force_noise_std)
        self.torque_noise_std = float(torque_noise_std)
        self._cameras = None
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
        m = self.sim.model._model
        robot = robot_geom_ids(m)
        disable_robot_self_collision(m)
        if self._cameras is not None:  # a rebuilt simulation: the old cameras render the old model
            self._cameras.close()
        video = "vt_videoview" if self.video_camera_pos is not None else TASK_CAMERA
        self._cameras = TaskCameras(m, self.sim.data._data, TASK_CAMERA, video, camera_size=self.camera_size,
                                    render_size=self.render_size, cull=show_light_robot(m, robot))

    def _setup_references(self):
        super()._setup_references()
        m = self.sim.model
        self._wrist = WristSensor(self.sim, WRENCH_SAMPLES)
        self._eef_site = self.robots[0].eef_site_id["right"]
        grip_joints = self.robots[0].gripper_joints["right"]
        self._finger_qpos = [m.get_joint_qpos_addr(j) for j in grip_joints]
        self._arm_qpos = np.asarray(self.robots[0]._ref_joint_pos_indexes)
        self._occluders = Occluders(m._model)
        self._n_substeps = int(round(self.control_timestep / self.model_timestep))
        if self._n_substeps % WRENCH_SAMPLES:
            raise ValueError(f"{self._n_substeps} physics steps per control step do not split into {WRENCH_SAMPLES}")
        self._sample_every = self._n_substeps // WRENCH_SAMPLES
        if not getattr(self, "_culled", False):
            cull_offview_scenery(m._model, self.sim.data._data, TASK_CAMERA, keep=self._occluders.geom_ids,
                                 table_top_z=self.table_offset[2])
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
        place_hand_at(self.sim, self.robots[0], self._eef_site, self._arm_qpos,
                      np.clip(self._sample_start(rng), *self.workspace))
        if not self.uses_gripper:  # start with the fingers where the fixed command holds them (no closing transient)
            closed = self.fixed_gripper > 0
            d = self.sim.data._data
            fq = self._finger_qpos
            d.qpos[fq[0]], d.qpos[fq[1]] = (0.0, 0.0) if closed else (0.04, -0.04)
            self.robots[0].gripper["right"].current_action = np.array([-1.0, 1.0]) * (1.0 if closed else -1.0)
        self._occluders.randomize(rng, self.occlusion, self.camera_pos, self.camera_target)
        self._after_robot_placed(rng)
        self.sim.forward()
        self._fast_osc = FastOSC(self)
        self._wrist.hold()  # the reset observation's history: the current (static) reading, repeated
        self.wrench_history = self._wrench_history()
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
            raise ValueError(f"action of shape ({self.task_action_dim},) must be real, got complex "
                             f"{_short(np.asarray(action))}")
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
        sim, fast, n, every, wrist = self.sim, self._fast_osc, self._n_substeps, self._sample_every, self._wrist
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
            if (i + 1) % every == 0:
                wrist.record(i // every)  # sensors, site frame and hand COM: the state before this integration
        self.wrench_history = self._wrench_history()

    def _wrench_history(self) -> np.ndarray:
        """This step's K wrist samples as the external wrench on the hand, with the configured sensor noise."""
        return self._wrist.history(self.rng, self.force_noise_std, self.torque_noise_std)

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
        return self._wrist.read()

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
        hist = self.wrench_history if self.wrench_history is not None else np.zeros((WRENCH_SAMPLES, 6), np.float32)
        return OrderedDict(
            pixels=self._cameras.observation(),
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
        return self._cameras.video_frame(size)

    def render_observation_camera(self, size: int) -> np.ndarray:
        """The observation camera's view (same geom groups as ``pixels``) at another resolution."""
        return self._cameras.observation_at(size)

    def close(self):
        if self._cameras is not None:
            self._cameras.close()
        super().close()
