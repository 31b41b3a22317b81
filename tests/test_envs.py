"""The four robosuite tasks through their gymnasium ids: spaces, determinism, F/T, occluders, bad input, vector envs
(per-task behaviour: test_envs_tasks.py)."""

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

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


def test_a_huge_bad_action_gives_a_short_message_and_bad_settings_are_refused():
    e = vt_robosuite.make("Push-v0", occlusion="none")
    try:
        e.reset(seed=0)
        with pytest.raises(ValueError, match=r"must be real") as error:
            e.unwrapped.step(np.ones(5_000_000, dtype=np.complex64))
        assert len(str(error.value)) < 300 and "shape (5000000,)" in str(error.value)
    finally:
        e.close()
    for kwargs, message in ((dict(curriculum="no"), "curriculum must be True or False, got 'no'"),
                            (dict(force_noise_std=-1.0), "force_noise_std must be a finite number >= 0"),
                            (dict(torque_noise_std=float("nan")), "torque_noise_std must be a finite number >= 0")):
        with pytest.raises(ValueError, match=message):
            vt_robosuite.make("DoorOpen-v0", **kwargs)


def test_a_bad_seed_is_refused_and_the_env_works_on():
    e = vt_robosuite.make("ToyReach-v0")
    try:
        with pytest.raises(Exception, match="Seed must be a python integer"):
            e.reset(seed="0")
        e.reset(seed=0)
        obs, reward, terminated, truncated, info = e.step(np.zeros(e.action_space.shape, dtype=np.float32))
        assert np.isfinite(reward)
    finally:
        e.close()
