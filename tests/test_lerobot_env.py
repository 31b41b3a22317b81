"""The LeRobot env type `vt_robosuite`: registration through the plugin, features read from the tasks, and
LeRobot's own evaluation loop driving a `vt_slac` policy in a task (ToyReach: fast, numpy only)."""

import subprocess
import sys

import draccus
import pytest
import torch

import lerobot_policy_vt_slac  # noqa: F401  (what LeRobot's plugin loader imports: registers the env type too)
from lerobot.configs import FeatureType
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.policies.factory import make_pre_post_processors
from lerobot_policy_vt_slac import VTSlacConfig, VTSlacPolicy
from vt_robosuite.lerobot_env import IMAGE_KEY, VTRobosuiteEnv, policy_features_for

TINY_SLAC = dict(seq_len=2, feature_dim=16, z1_dim=4, z2_dim=8, latent_hidden_dim=16, decoder_channels=(8, 8),
                 conv_channels=(4, 4, 4, 4), image_feature_dim=16, lstm_hidden_dim=4, tactile_feature_dim=4,
                 ac_hidden_dim=16, bf16_autocast=False)


def test_env_type_is_registered_and_parses_flags():
    assert EnvConfig.get_choice_class("vt_robosuite") is VTRobosuiteEnv
    config = draccus.parse(VTRobosuiteEnv, args=["--task=ToyReach-v0", "--camera_size=32", "--episode_length=7"])
    assert (config.gym_id, config.fps, config.package_name) == ("vt_robosuite/ToyReach-v0", 20, "vt_robosuite")
    assert config.gym_kwargs == {"render_mode": "rgb_array", "max_episode_steps": 7, "camera_size": 32}
    with pytest.raises(ValueError, match="DoorOpen-v0"):  # the registration's error lists the valid names
        VTRobosuiteEnv(task="DoorClose-v0")


def test_toy_features_come_from_the_task():
    config = VTRobosuiteEnv(task="ToyReach-v0", camera_size=32)
    assert config.features_map == {"action": "action", "pixels": IMAGE_KEY, "agent_pos": "observation.state",
                                   "wrench": "observation.wrench", "wrench_history": "observation.wrench_history"}
    policy = config.policy_features()
    assert policy[IMAGE_KEY].type is FeatureType.VISUAL and policy[IMAGE_KEY].shape == (3, 32, 32)
    assert policy["observation.wrench_history"].shape == (5, 6) and policy["action"].shape == (2,)
    assert config.dataset_features()[IMAGE_KEY]["dtype"] == "video"


def test_door_open_features():
    config = VTRobosuiteEnv(task="DoorOpen-v0")
    shapes = {key: feature.shape for key, feature in config.policy_features().items()}
    assert shapes == {"action": (3,), IMAGE_KEY: (3, 84, 84), "observation.state": (4,),
                      "observation.wrench": (6,), "observation.wrench_history": (25, 6)}
    # what checkpoints trained outside LeRobot declare, from the shapes alone
    assert policy_features_for(84, 25, 3) == config.policy_features()


def test_lerobot_eval_loop_runs_vt_slac_in_the_task(tmp_path):
    from lerobot.scripts.lerobot_eval import eval_policy_all

    env_config = VTRobosuiteEnv(task="ToyReach-v0", camera_size=32, episode_length=6)
    features = env_config.policy_features()
    config = VTSlacConfig(image_size=32, device="cpu", **TINY_SLAC,
                          input_features={k: v for k, v in features.items() if k != "action"},
                          output_features={"action": features["action"]})
    torch.manual_seed(0)
    policy = VTSlacPolicy(config)
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(config)
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_config, config)
    envs = make_env(env_config, n_envs=2)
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


def test_env_type_module_stays_off_the_policy():
    code = "import sys, vt_robosuite.lerobot_env; print(' '.join(sorted(sys.modules)))"
    loaded = {m.split(".")[0] for m in subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                                      text=True).stdout.split()}
    assert not loaded & {"vt_slac", "lerobot_policy_vt_slac", "robosuite"}, loaded & {"vt_slac", "lerobot_policy_vt_slac"}
