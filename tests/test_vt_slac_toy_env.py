"""ToyReachEnv: the observation contract of the real tasks, seeded resets, contact in the wrench, speed."""

import time

import gymnasium as gym
import numpy as np
import pytest

from vt_robosuite.envs.toy_reach import ToyReachEnv


def test_observation_contract_and_spaces():
    env = ToyReachEnv(camera_size=48, wrench_history_len=5)
    obs, info = env.reset(seed=0)
    assert obs["pixels"].shape == (48, 48, 3) and obs["pixels"].dtype == np.uint8
    assert obs["wrench"].shape == (6,) and obs["wrench"].dtype == np.float32
    assert obs["wrench_history"].shape == (5, 6) and obs["wrench_history"].dtype == np.float32
    assert obs["agent_pos"].shape == (4,) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space.contains(obs)
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert set(info) >= {"is_success", "contact"}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and isinstance(reward, float)
    assert not terminated and not truncated and set(info) >= {"is_success", "contact"}


def test_seeded_reset_is_reproducible():
    a, b = ToyReachEnv(), ToyReachEnv()
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    other, _ = b.reset(seed=4)
    assert not np.array_equal(obs_a["pixels"], other["pixels"])


def test_contact_is_felt_on_the_goal_only_and_goal_is_seen():
    env = ToyReachEnv(force_noise=0.0)
    obs, info = env.reset(seed=1)
    assert not info["contact"] and np.abs(obs["wrench"]).max() == 0.0
    assert (obs["pixels"][..., 1] > 200).any(), "the green goal is visible"
    for _ in range(50):  # go straight to the goal
        obs, reward, _, truncated, info = env.step(np.clip((env._goal - env._probe) / env.step_size, -1, 1))
        if info["contact"]:
            break
    assert info["contact"] and info["is_success"]
    assert np.linalg.norm(obs["wrench"][:3]) > 15.0 and obs["wrench_history"][-1, 2] == obs["wrench"][2]
    assert reward > 0.5


def test_episode_truncates_at_max_steps():
    env = ToyReachEnv(max_episode_steps=7)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, np.float32))[3] for _ in range(7)]
    assert flags == [False] * 6 + [True]


def test_oracle_clearly_beats_random_and_steps_are_fast():
    env = ToyReachEnv()
    rng = np.random.default_rng(0)

    def run(policy, episodes=10):
        returns = []
        for episode in range(episodes):
            env.reset(seed=episode)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(policy())
                total, done = total + reward, terminated or truncated
            returns.append(total)
        return np.mean(returns)

    start = time.perf_counter()
    random_return = run(lambda: rng.uniform(-1, 1, 2).astype(np.float32))
    steps_per_s = 500 / (time.perf_counter() - start)
    oracle_return = run(lambda: np.clip((env._goal - env._probe) / env.step_size, -1, 1))
    assert oracle_return > random_return + 50
    assert steps_per_s > 1000


def test_bad_arguments():
    with pytest.raises(ValueError, match="camera_size"):
        ToyReachEnv(camera_size=4)
    with pytest.raises(ValueError, match="action_dim"):
        ToyReachEnv(action_dim=4)
