"""Each scripted expert solves its task (CI runs a few seeded episodes; benchmarks/expert_success.py runs 50)."""

import vt_robosuite  # first: sets MUJOCO_GL before MuJoCo loads

# isort: split

import os

import pytest

from vt_robosuite.envs.experts import make_expert

EPISODES = int(os.environ.get("VT_EXPERT_EPISODES", "6"))


def run_expert(task_id: str, episodes: int, seed0: int = 10_000, **env_kwargs) -> float:
    env = vt_robosuite.make(task_id, **env_kwargs)
    try:
        expert = make_expert(env)
        wins = 0
        for ep in range(episodes):
            obs, info = env.reset(seed=seed0 + ep)
            expert.reset()
            terminated = truncated = False
            while not (terminated or truncated):
                obs, _, terminated, truncated, info = env.step(expert.act(obs))
            wins += bool(info["is_success"])
        return wins / episodes
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("task_id", vt_robosuite.TASK_IDS)
def test_expert_success_rate(task_id):
    assert run_expert(task_id, EPISODES) >= 0.9


def test_expert_actions_in_space():
    env = vt_robosuite.make("Pick-v0", occlusion="none")
    try:
        expert = make_expert(env, noise=0.3, seed=0)
        obs, _ = env.reset(seed=0)
        expert.reset()
        for _ in range(10):
            a = expert.act(obs)
            assert env.action_space.contains(a)
            obs, *_ = env.step(a)
    finally:
        env.close()


def test_make_expert_rejects_unknown_env():
    class Dummy:
        pass

    with pytest.raises(ValueError, match="VTDoorOpen"):
        make_expert(Dummy())


def test_expert_works_on_the_robosuite_task_too():
    env = vt_robosuite.make("DoorOpen-v0", occlusion="none")
    try:
        task = env.unwrapped.sim_env
        expert = make_expert(task)
        obs = task.reset(seed=1)
        expert.reset()
        for _ in range(200):
            obs, _, done, info = task.step(expert.act(obs))
            if done:
                break
        assert info["is_success"]
    finally:
        env.close()


def test_expert_action_scale_is_the_envs():
    from vt_robosuite.envs import experts
    from vt_robosuite.envs.controller import ACTION_STEP

    assert experts.ACTION_STEP == ACTION_STEP


@pytest.mark.parametrize("task_id", vt_robosuite.TASK_IDS)
def test_no_step_pays_more_than_success(task_id):
    """Every reward short of success is <= 0 and success pays SUCCESS_BONUS and ends the episode: so no policy
    earns more by staying close to success (e.g. hovering in the hole) than by reaching it."""
    import numpy as np

    from vt_robosuite.envs.base import SUCCESS_BONUS

    env = vt_robosuite.make(task_id, occlusion="none")
    try:
        expert, rng = make_expert(env), np.random.default_rng(0)
        for episode, policy in enumerate(("expert", "random")):
            obs, _ = env.reset(seed=10_000 + episode)
            expert.reset()
            rewards, info, terminated, truncated = [], {}, False, False
            while not (terminated or truncated):  # at most the 200-step time limit
                action = expert.act(obs) if policy == "expert" else rng.uniform(-1, 1, env.action_space.shape)
                obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
                rewards.append(reward)
            assert max(rewards[:-1], default=0.0) <= 0.0, (policy, max(rewards[:-1]))
            assert rewards[-1] == SUCCESS_BONUS if info["is_success"] else rewards[-1] <= 0.0
            assert info["is_success"] == terminated and (policy == "random" or info["is_success"])
    finally:
        env.close()
