"""The LeRobot env type `vt_robosuite`: registration through its own plugin distribution, features from the static
table (checked against the built tasks), the state with the wrench, and LeRobot's own evaluation loop driving a
`vt_slac` policy in a task (ToyReach: fast, numpy only), with sync and async vector envs."""

import subprocess
import sys

import draccus
import numpy as np
import pytest
import torch
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import make_pre_post_processors

import lerobot_env_vt_robosuite  # noqa: F401  (what LeRobot's plugin loader imports: registers the env type)
from lerobot_policy_vt_slac import VTSlacConfig, VTSlacPolicy
from vt_robosuite.envs.registration import CONTROL_FREQ, TASKS, task_description
from vt_robosuite.lerobot_env import IMAGE_KEY, STATE_NAMES, VTRobosuiteEnv, policy_features_for

TINY_SLAC = dict(seq_len=2, feature_dim=16, z1_dim=4, z2_dim=8, latent_hidden_dim=16, decoder_channels=(8, 8),
                 conv_channels=(4, 4, 4, 4), image_feature_dim=16, lstm_hidden_dim=4, tactile_feature_dim=4,
                 ac_hidden_dim=16)


def test_env_type_is_registered_and_parses_flags():
    assert EnvConfig.get_choice_class("vt_robosuite") is VTRobosuiteEnv
    config = draccus.parse(VTRobosuiteEnv, args=["--task=ToyReach-v0", "--camera_size=32", "--episode_length=7"])
    assert (config.gym_id, config.fps, config.package_name) == ("vt_robosuite/ToyReach-v0", CONTROL_FREQ, "vt_robosuite")
    assert config.gym_kwargs == {"render_mode": "rgb_array", "max_episode_steps": 7, "camera_size": 32}
    assert config.task_description == task_description("ToyReach-v0")
    with pytest.raises(ValueError, match="DoorOpen-v0"):  # the registration's error lists the valid names
        VTRobosuiteEnv(task="DoorClose-v0")


def test_env_plugin_alone_registers_the_type_without_slac_or_a_simulator():
    """LeRobot imports every installed distribution named `lerobot_env_*`; that import alone registers the type
    (no vt_slac plugin), and making the config builds no env (no robosuite, no MuJoCo)."""
    code = (
        "import importlib.metadata, sys, lerobot_env_vt_robosuite\n"
        "from lerobot.envs.configs import EnvConfig\n"
        "config = EnvConfig.get_choice_class('vt_robosuite')(task='Pick-v0')\n"
        "print(importlib.metadata.distribution('lerobot_env_vt_robosuite').metadata['Name'])\n"
        "print(config.features['observation.state'].shape)\n"
        "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    name, state_shape, modules = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                                text=True).stdout.splitlines()
    assert name.startswith("lerobot_env_") and state_shape == "(10,)"
    loaded = set(modules.split()) & {"vt_slac", "lerobot_policy_vt_slac", "robosuite", "mujoco"}
    assert not loaded, f"importing the env plugin and making a config pulled in {sorted(loaded)}"


@pytest.mark.parametrize("task", list(TASKS))
def test_static_features_match_the_built_task(task):
    import vt_robosuite

    config = VTRobosuiteEnv(task=task)
    env = vt_robosuite.make(task)
    try:
        spaces = env.observation_space.spaces
        assert config.features[IMAGE_KEY].shape == spaces["pixels"].shape
        assert config.features["observation.wrench_history"].shape == spaces["wrench_history"].shape
        assert config.features["action"].shape == env.action_space.shape
        assert spaces["agent_pos"].shape[0] + spaces["wrench"].shape[0] == len(STATE_NAMES)
        assert env.unwrapped.task_description == config.task_description
    finally:
        env.close()
    size, history, action_dim = TASKS[task].shapes
    assert config.policy_features() == policy_features_for(size, history, action_dim)
    dataset = config.dataset_features()
    assert all(ft["names"] is not None and len(ft["names"]) == ft["shape"][-1] for ft in dataset.values())


def test_env_preprocessor_puts_the_wrench_into_the_state():
    config = VTRobosuiteEnv(task="ToyReach-v0", camera_size=32)
    import vt_robosuite

    env = vt_robosuite.make("ToyReach-v0", camera_size=32)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    env_preprocessor, _ = config.get_env_processors()
    batch = env_preprocessor(preprocess_observation({k: np.asarray(v)[None] for k, v in obs.items()}))
    assert batch["observation.state"].shape == (1, len(STATE_NAMES))
    np.testing.assert_array_equal(batch["observation.state"][0, :4].numpy(), obs["agent_pos"])
    np.testing.assert_array_equal(batch["observation.state"][0, 4:].numpy(), obs["wrench"])
    assert batch[IMAGE_KEY].shape == (1, 3, 32, 32)
    assert set(config.policy_features()) - {"action"} <= set(batch)  # every declared input is served


@pytest.mark.parametrize("use_async", [False, True], ids=["sync", "async"])
def test_lerobot_eval_loop_runs_vt_slac_in_the_task(use_async):
    from lerobot.scripts.lerobot_eval import eval_policy_all

    env_config = VTRobosuiteEnv(task="ToyReach-v0", camera_size=32, episode_length=6)
    features = env_config.policy_features()
    config = VTSlacConfig(image_size=32, device="cpu", **TINY_SLAC,
                          input_features={k: v for k, v in features.items() if k != "action"},
                          output_features={"action": features["action"]})
    torch.manual_seed(0)
    policy = VTSlacPolicy(config)
    policy.eval()
    tasks, select_action = [], policy.select_action
    policy.select_action = lambda batch, **kw: tasks.append(batch.get("task")) or select_action(batch, **kw)
    preprocessor, postprocessor = make_pre_post_processors(config)
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_config, config)
    envs = make_env(env_config, n_envs=2, use_async_envs=use_async)  # async: what lerobot-eval uses
    try:
        with torch.no_grad():
            info = eval_policy_all(envs=envs, policy=policy, env_preprocessor=env_preprocessor,
                                   env_postprocessor=env_postprocessor, preprocessor=preprocessor,
                                   postprocessor=postprocessor, n_episodes=2, start_seed=0)
    finally:
        for suite in envs.values():
            for env in suite.values():
                env.close()
    overall = info["overall"]
    assert overall["n_episodes"] == 2 and 0.0 <= overall["pc_success"] <= 100.0
    assert len(policy._histories) == 2  # one history per vectorized env
    assert tasks and all(task == [task_description("ToyReach-v0")] * 2 for task in tasks)  # read from the envs

