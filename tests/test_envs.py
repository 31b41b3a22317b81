"""The four robosuite tasks through their gymnasium ids: spaces, determinism, F/T, occluders, bad input."""

import vt_robosuite  # noqa: I001 - first: sets MUJOCO_GL before MuJoCo loads

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from vt_robosuite.envs.base import CONTACT_FORCE_THRESHOLD
from vt_robosuite.envs.occluders import OCCLUSION_LEVELS

TASKS = list(vt_robosuite.TASK_IDS)
ACTION_DIMS = {"Push-v0": 3, "DoorOpen-v0": 3, "Pick-v0": 4, "PegInsertion-v0": 3}
TASK_INFO_KEYS = {
    "Push-v0": {"cube_to_target", "hand_to_cube"},
    "DoorOpen-v0": {"door_angle", "handle_distance"},
    "Pick-v0": {"lift", "hand_to_cube"},
    "PegInsertion-v0": {"xy_error", "depth"},
}


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    e = vt_robosuite.make(request.param, render_mode="rgb_array")
    e.task_id = request.param
    yield e
    e.close()


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    frames = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        frames.append(obs)
    return frames


# ---------------------------------------------------------------- registration


def test_task_ids_and_registry():
    assert vt_robosuite.TASK_IDS == ("Push-v0", "DoorOpen-v0", "Pick-v0", "PegInsertion-v0")
    for name in vt_robosuite.TASK_IDS:
        spec = gym.spec(f"vt_robosuite/{name}")
        assert spec.max_episode_steps == 200
        assert spec.entry_point == "vt_robosuite.envs.gym_env:VTRobosuiteEnv"
    toy = gym.spec("vt_robosuite/ToyReach-v0")
    assert toy.entry_point == "vt_robosuite.envs.toy_reach:ToyReachEnv" and toy.max_episode_steps == 50


def test_unknown_name_lists_valid_ones():
    with pytest.raises(ValueError) as e:
        vt_robosuite.make("Door-v0")
    msg = str(e.value)
    for name in vt_robosuite.TASK_IDS + ("ToyReach-v0",):
        assert name in msg


def test_make_accepts_full_id_and_kwargs():
    e = vt_robosuite.make("vt_robosuite/DoorOpen-v0", occlusion="none", camera_size=64)
    try:
        obs, _ = e.reset(seed=0)
        assert obs["pixels"].shape == (64, 64, 3)
        assert e.unwrapped.sim_env.occlusion == "none"
    finally:
        e.close()


def test_invalid_occlusion_lists_valid_values():
    with pytest.raises(ValueError) as e:
        vt_robosuite.make("Push-v0", occlusion="medium")
    for level in OCCLUSION_LEVELS:
        assert repr(level) in str(e.value)


def test_robosuite_registration():
    import robosuite

    import vt_robosuite.envs.tasks  # noqa: F401 - registers the classes with robosuite

    e = robosuite.make("VTDoorOpen", occlusion="none")
    try:
        obs = e.reset()
        assert set(obs) == {"pixels", "wrench", "wrench_history", "agent_pos"}
    finally:
        e.close()


# ---------------------------------------------------------------- spaces and API


def test_check_env(env):
    check_env(env.unwrapped, skip_render_check=False)


def test_observation_keys_shapes_dtypes(env):
    obs, info = env.reset(seed=1)
    assert set(obs) == {"pixels", "wrench", "wrench_history", "agent_pos"}
    assert obs["pixels"].shape == (84, 84, 3) and obs["pixels"].dtype == np.uint8
    assert obs["wrench"].shape == (6,) and obs["wrench"].dtype == np.float32
    assert obs["wrench_history"].shape == (25, 6) and obs["wrench_history"].dtype == np.float32
    assert obs["agent_pos"].shape == (4,) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == (ACTION_DIMS[env.task_id],) and env.action_space.dtype == np.float32
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert isinstance(reward, float) and isinstance(terminated, bool) and truncated is False
    assert {"is_success", "contact"} <= set(info) and TASK_INFO_KEYS[env.task_id] <= set(info)
    assert np.array_equal(obs["wrench"], obs["wrench_history"][-1])
    assert obs["pixels"].std() > 5  # an actual picture
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8


def test_agent_pos_is_eef_and_gripper(env):
    obs, _ = env.reset(seed=2)
    task = env.unwrapped.sim_env
    np.testing.assert_allclose(obs["agent_pos"][:3], task.eef_pos, atol=1e-6)
    if ACTION_DIMS[env.task_id] == 4:
        assert 0.0 < obs["agent_pos"][3] <= 0.081
    else:
        assert obs["agent_pos"][3] == 0.0


def test_time_limit_is_200_steps():
    e = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    try:
        e.reset(seed=0)
        for t in range(200):
            _, _, terminated, truncated, _ = e.step(np.zeros(3, dtype=np.float32))
            assert not terminated
            assert truncated == (t == 199)
    finally:
        e.close()


# ---------------------------------------------------------------- determinism


def test_same_seed_same_actions_byte_identical(env):
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(12, ACTION_DIMS[env.task_id])).astype(np.float32)
    first = _rollout(env, 7, actions)
    _rollout(env, 8, actions[:5])  # a different episode in between: nothing may leak through the soft reset
    second = _rollout(env, 7, actions)
    for a, b in zip(first, second):
        for k in a:
            assert a[k].tobytes() == b[k].tobytes(), k
    other = _rollout(env, 9, actions[:1])
    assert other[0]["pixels"].tobytes() != first[0]["pixels"].tobytes()


def test_reset_without_seed_varies(env):
    env.reset(seed=3)
    a, _ = env.reset()
    b, _ = env.reset()
    assert a["pixels"].tobytes() != b["pixels"].tobytes()


# ---------------------------------------------------------------- wrist F/T


def test_wrench_reacts_to_contact_and_not_to_free_motion():
    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=0)
        # free motion in the air, the peg well above the hole block: speed up, reverse, stop
        free = []
        moves = [(0, 0, 1)] * 2 + [(1, 0, 0)] * 3 + [(-1, 0, 0)] * 3 + [(0, 1, 0)] * 3 + [(0, -1, 0)] * 3 + [(0, 0, 0)] * 3
        for a in moves:
            obs, _, _, _, info = e.step(np.array(a, dtype=np.float32))
            free.append(np.linalg.norm(obs["wrench_history"][:, :3], axis=1).max())
            assert not info["contact"]
        assert max(free) < CONTACT_FORCE_THRESHOLD
        # press the peg down onto the top of the hole block, beside the hole
        above = task.hole_top + np.array([0.04, 0.0, 0.03])
        for _ in range(6):
            e.step(np.clip((above - task.peg_tip()) / 0.06, -1, 1).astype(np.float32))
        forces, contacts = [], []
        for _ in range(3):  # a target 1.8 cm below the block's top
            obs, _, _, _, info = e.step(np.array([0, 0, -0.3], dtype=np.float32))
            forces.append(obs["wrench"][2])
            contacts.append(info["contact"])
        assert abs(task.peg_tip()[2] - task.hole_top[2]) < 0.005  # actually on the block
        assert max(forces) > CONTACT_FORCE_THRESHOLD  # the block pushes up: +Fz in world axes
        assert contacts[-1]
    finally:
        e.close()


def test_wrench_history_is_per_physics_step():
    e = vt_robosuite.make("Push-v0", occlusion="none", force_noise_std=0.0, torque_noise_std=0.0)
    try:
        e.reset(seed=0)
        obs, *_ = e.step(np.array([1, 0, 0], dtype=np.float32))
        hist = obs["wrench_history"]
        assert hist.shape == (25, 6)
        assert len(np.unique(hist[:, 0])) > 10  # a different reading at each of the 25 sample times
        np.testing.assert_allclose(hist[-1], e.unwrapped.sim_env._read_wrench(), atol=1e-5)
    finally:
        e.close()


def test_static_reading_is_gravity_compensated():
    e = vt_robosuite.make("DoorOpen-v0", occlusion="none", force_noise_std=0.0, torque_noise_std=0.0)
    try:
        obs, _ = e.reset(seed=0)
        for _ in range(15):
            obs, *_ = e.step(np.zeros(3, dtype=np.float32))
        assert np.linalg.norm(obs["wrench"][:3]) < 1.0
        assert np.linalg.norm(obs["wrench"][3:]) < 0.2
    finally:
        e.close()


# ---------------------------------------------------------------- occluders


@pytest.mark.parametrize("level, expected", [("none", (0, 0)), ("low", (1, 2)), ("high", (3, 4))])
def test_occluders_never_collide(level, expected):
    import mujoco

    e = vt_robosuite.make("Pick-v0", occlusion=level)
    try:
        task = e.unwrapped.sim_env
        m, d = task.sim.model._model, task.sim.data._data
        ids = set(task._occluders.geom_ids.tolist())
        for g in ids:
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
        rng = np.random.default_rng(0)
        plain = None
        for seed in range(3):
            obs, _ = e.reset(seed=seed)
            assert expected[0] <= task._occluders.active <= expected[1]
            for _ in range(25):
                e.step(rng.uniform(-1, 1, 4).astype(np.float32))
                for c in d.contact[: d.ncon]:
                    assert c.geom1 not in ids and c.geom2 not in ids
            # occluders are visible in the camera (they change the picture) and only visual
            if level != "none":
                e.reset(seed=seed)
                with_occ = task._cameras.observation()
                saved = m.geom_pos[list(ids)].copy()
                m.geom_pos[list(ids)] = [0, 0, -5]
                mujoco.mj_forward(m, d)
                plain = task._cameras.observation()
                m.geom_pos[list(ids)] = saved
                mujoco.mj_forward(m, d)
                assert np.mean(np.any(with_occ != plain, axis=-1)) > 0.005
    finally:
        e.close()


# ---------------------------------------------------------------- bad input


def _state(task):
    d = task.sim.data._data
    return d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), float(d.time), task.timestep


@pytest.mark.parametrize(
    "bad",
    [np.zeros(2), np.zeros(5), np.zeros((1, 3)), np.array([0.0, np.nan, 0.0]), np.array([np.inf, 0.0, 0.0]), "abc",
     np.array([0.5 + 1j, 0.0, 0.0])],
)
def test_bad_actions_raise_and_leave_state(bad):
    e = vt_robosuite.make("Push-v0", occlusion="none")
    try:
        e.reset(seed=0)
        e.step(np.array([0.3, 0.0, 0.0], dtype=np.float32))
        task = e.unwrapped.sim_env
        before = _state(task)
        with pytest.raises(ValueError, match=r"\(3,\)"):
            e.unwrapped.step(bad)
        after = _state(task)
        for x, y in zip(before, after):
            assert np.array_equal(x, y)
    finally:
        e.close()


def test_closed_env_says_so():
    e = vt_robosuite.make("Push-v0", occlusion="none")
    e.reset(seed=0)
    e.close()
    for call in (lambda: e.step(np.zeros(3, dtype=np.float32)), lambda: e.reset(seed=0), e.render):
        with pytest.raises(RuntimeError, match="closed Push env"):
            call()
    e.close()  # closing twice is harmless


def test_out_of_range_actions_are_clipped():
    e = vt_robosuite.make("Pick-v0", occlusion="none")
    try:
        big = _rollout(e, 4, [np.array([5.0, -3.0, 2.0, 9.0])] * 4)
        unit = _rollout(e, 4, [np.array([1.0, -1.0, 1.0, 1.0])] * 4)
        for a, b in zip(big, unit):
            assert a["pixels"].tobytes() == b["pixels"].tobytes()
            assert a["agent_pos"].tobytes() == b["agent_pos"].tobytes()
    finally:
        e.close()


def test_defaults_follow_gymnasium_and_tasks_are_described():
    """render_mode defaults to None (gymnasium's default): render() draws nothing. `task` and `task_description`
    are the same plain-language string, which LeRobot's evaluation passes language-conditioned policies."""
    from vt_robosuite.envs.registration import TASKS, task_description

    e = vt_robosuite.make("Push-v0")
    try:
        e.reset(seed=0)
        assert e.render_mode is None and e.render() is None
        assert e.unwrapped.task == e.unwrapped.task_description == task_description("Push-v0")
        assert e.get_wrapper_attr("task_description") == task_description("Push-v0")  # what a vector env's call() reads
    finally:
        e.close()
    assert len({spec.description for spec in TASKS.values()}) == len(TASKS)


def test_invalid_render_mode_and_task():
    from vt_robosuite.envs.gym_env import VTRobosuiteEnv

    with pytest.raises(ValueError, match="rgb_array"):
        VTRobosuiteEnv(task="Push", render_mode="human")
    with pytest.raises(ValueError, match="DoorOpen"):
        VTRobosuiteEnv(task="Door")


# ---------------------------------------------------------------- task specifics


def test_door_curriculum_starts_partly_open():
    closed = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    opened = vt_robosuite.make("DoorOpen-v0", occlusion="none", curriculum=True)
    try:
        angles = []
        for s in range(5):
            _, info = closed.reset(seed=s)
            assert info["door_angle"] == 0.0
            _, info = opened.reset(seed=s)
            angles.append(info["door_angle"])
        assert max(angles) > 0.05 and max(angles) < 0.6
    finally:
        closed.close()
        opened.close()


def test_peg_starts_in_hand():
    from vt_robosuite.envs.peg_insertion import START_HEIGHT

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        for s in range(3):
            _, info = e.reset(seed=s)
            assert info["depth"] == 0.0
            assert abs(task.peg_tip()[2] - task.hole_top[2] - START_HEIGHT) < 0.002
            offset = task.peg_tip() - task.eef_pos
            for a in [(1, 0, 0), (0, -1, 0), (0, 0, 0)]:  # the peg moves with the hand, stays vertical
                e.step(np.array(a, dtype=np.float32))
                np.testing.assert_allclose(task.peg_tip() - task.eef_pos, offset, atol=1e-3)  # orientation held
    finally:
        e.close()


def test_peg_lowered_onto_the_table_beside_the_block_earns_less_than_at_the_start():
    """Outside the hole the tip's target height is the hole's top: lowering it past the top onto the table costs
    more than staying at the start height, so the table is no shortcut to the reward of depth (which only the hole
    gives). SLAC found each weaker version of this: docs/training.md."""
    from vt_robosuite.envs.peg_insertion import HOLE_DEPTH, START_HEIGHT, SUCCESS_DEPTH

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        seed = next(s for s in range(100) if e.reset(seed=s)[1]["xy_error"] > 0.09)  # clear of the block (6 cm)
        e.reset(seed=seed)
        heights, rewards = [], []
        for _ in range(6):  # straight down: 6 cm per step, the start is 5.35 cm above the top, the table 4 cm below
            _, reward, _, _, info = e.step(np.array([0, 0, -1], dtype=np.float32))
            heights.append(task.peg_tip()[2] - task.hole_top[2])
            rewards.append(reward)
        assert info["xy_error"] > 0.08 and heights[-1] < -HOLE_DEPTH + 0.005  # on the table beside the block
        at_start = -10 * (info["xy_error"] + START_HEIGHT + SUCCESS_DEPTH)
        assert rewards[-1] < at_start - 0.2  # 9.35 cm down from the start loses...
        assert rewards[-1] < max(rewards) - 0.3  # ...and less than the way down past the hole's top height
    finally:
        e.close()


# ---------------------------------------------------------------- action semantics, workspace boxes


def _drive(e, action, steps):
    task = e.unwrapped.sim_env
    moved = []
    for _ in range(steps):
        p0 = task.eef_pos
        e.step(np.asarray(action, dtype=np.float32))
        moved.append(float(np.linalg.norm(task.eef_pos - p0)))
    return moved


def _inside(task, tol=0.005):
    low, high = task.workspace
    return bool(np.all(task.eef_pos >= low - tol) and np.all(task.eef_pos <= high + tol))


@pytest.mark.parametrize(
    "task_id, corner, moves",
    [
        ("DoorOpen-v0", (1, -1, 0), [((-1, 0, 0), 4), ((0, 1, 0), 6)]),  # 25 cm deep, 40 cm wide
        ("PegInsertion-v0", (-1, -1, 1), [((1, 0, 0), 4), ((0, 1, 0), 3)]),  # 25 x 20 cm
    ],
)
def test_unit_action_moves_six_cm_and_stays_in_the_box(task_id, corner, moves):
    from vt_robosuite.envs.controller import ACTION_STEP

    e = vt_robosuite.make(task_id, occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=0)
        _drive(e, corner, 6)  # into a corner of the box: the clipped target holds it there
        assert _inside(task)
        for action, full in moves:
            moved = _drive(e, action, full + 3)
            # after the first step (from rest), each full step moves the hand 5.5-6.5 cm (the original's 6 cm)
            assert all(0.055 <= m <= 0.065 for m in moved[1:full]), (action, moved)
            assert max(moved[full + 1 :]) < 0.01  # then the box stops it (what is left is settling)
            assert _inside(task)
        assert ACTION_STEP == 0.06
    finally:
        e.close()


def test_box_clips_the_commanded_target():
    from vt_robosuite.envs.controller import ACTION_STEP

    e = vt_robosuite.make("PegInsertion-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=1)
        low, high = task.workspace
        for a in ([1, 1, 1], [-1, -1, -1], [0.5, -0.2, 0.1]):
            a = np.array(a, dtype=float)
            target = task.eef_pos + ACTION_STEP * task._arm_command(a)
            np.testing.assert_allclose(target, np.clip(task.eef_pos + ACTION_STEP * a, low, high), atol=1e-12)
        # under a random policy the hand stays at the box: fast diagonal moves that reverse can overshoot a clipped
        # target by up to ~2.5 cm (the arm's torque limits couple the axes), never more than 3 cm
        rng = np.random.default_rng(0)
        for _ in range(30):
            e.step(rng.uniform(-1, 1, 3).astype(np.float32))
            assert _inside(task, tol=0.03)
    finally:
        e.close()


def test_fast_controller_matches_robosuite():
    """The inner physics steps (all but the first of each control step) use a compiled copy of robosuite's OSC:
    same torques as robosuite's controller."""
    from vt_robosuite.envs.controller import FastOSC

    e = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    try:
        task = e.unwrapped.sim_env
        e.reset(seed=0)
        robot = task.robots[0]
        fast = FastOSC(task)
        rng = np.random.default_rng(0)
        for _ in range(20):
            e.step(rng.uniform(-1, 1, 3).astype(np.float32))
            task.sim.step1()
            robot.control(np.append(rng.uniform(-1, 1, 3), 1.0), policy_step=True)  # robosuite's own path
            reference = np.array(task.sim.data.ctrl[fast.act])
            fast.prepare()
            np.testing.assert_allclose(fast.torques(), reference, rtol=1e-9, atol=1e-9)
            task.sim.step2()
    finally:
        e.close()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_async_vector_env_fork_after_parent_rendered():
    """AsyncVectorEnv with the default start method works even when the parent already rendered an env."""
    import functools

    parent = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    parent.reset(seed=0)
    venv = gym.vector.AsyncVectorEnv([functools.partial(vt_robosuite.make, "DoorOpen-v0")] * 2)
    try:
        obs, _ = venv.reset(seed=[1, 2])
        for _ in range(3):
            obs, *_ = venv.step(np.zeros((2, 3), dtype=np.float32))
        assert obs["pixels"].shape == (2, 84, 84, 3) and obs["wrench_history"].shape == (2, 25, 6)
        assert obs["pixels"].std() > 5
    finally:
        venv.close()
        parent.close()
