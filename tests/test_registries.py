"""A new task or encoder is one registry row plus its own module: every list in the project reads the registry.

Shown with test doubles: a second toy task (a ToyReach of another camera size and episode length) and a copy of the concat
encoder, each added as one row, then found by gymnasium, the LeRobot env type, the app and the learning core."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import vt_robosuite
from vt_robosuite.envs import registration
from vt_robosuite.envs.registration import TaskSpec
from vt_robosuite.envs.toy_reach import ToyReachEnv

NEW_TASK = "ToyReachSmall-v0"


class SmallToyReach(ToyReachEnv):
    """The new task's own module: its env, which reads its instruction from its row."""

    def __init__(self, camera_size: int = 24, render_mode: str | None = None):
        super().__init__(camera_size=camera_size, render_mode=render_mode)
        self.task = self.task_description = registration.task_description(NEW_TASK)


@pytest.fixture
def new_task(monkeypatch):
    spec = TaskSpec(entry_point=f"{__name__}:SmallToyReach", description="Reach, in fewer pixels.",
                    action_dim=2, camera_size=24, wrench_history_len=5, max_episode_steps=9)
    monkeypatch.setitem(registration.TASKS, NEW_TASK, spec)  # the one line a new task adds
    yield spec
    gym.registry.pop(registration.full_id(NEW_TASK), None)


def test_a_new_task_is_one_registry_row(new_task):
    from vt_robosuite.app.tasks import make_env, resolve_task, valid_tasks
    from vt_robosuite.lerobot_env import VTRobosuiteEnv

    env = vt_robosuite.make(NEW_TASK)  # gymnasium registers it from the row
    try:
        obs, _ = env.reset(seed=0)
        assert obs["pixels"].shape == (24, 24, 3) and env.spec.max_episode_steps == 9
        assert env.unwrapped.task_description == registration.task_description(NEW_TASK)
    finally:
        env.close()
    assert NEW_TASK in valid_tasks() and resolve_task(f"vt_robosuite/{NEW_TASK}") == NEW_TASK
    app_env = make_env(NEW_TASK, camera_size=24, curriculum=True)  # toy-like: no curriculum or occlusion argument
    app_env.close()
    config = VTRobosuiteEnv(task=NEW_TASK)  # the LeRobot env type: shapes and instruction from the row
    assert config.shapes == (24, 5, 2) and config.task_description == new_task.description


def test_a_new_encoder_is_one_registry_row(monkeypatch):
    from vt_robosuite.app.tasks import resolve_encoder
    from vt_slac import SLAC
    from vt_slac.encoders import REGISTRY
    from vt_slac.encoders.concat import ConcatEncoder
    from vt_slac.synthetic import random_replay, tiny_config

    class CopyOfConcat(ConcatEncoder):
        pass

    with pytest.raises(ValueError, match="concat_copy"):  # not yet registered: the config refuses it
        tiny_config(encoder="concat_copy")
    monkeypatch.setitem(REGISTRY, "concat_copy", CopyOfConcat)  # the one line a new encoder adds
    assert resolve_encoder("concat_copy") == "concat_copy"
    config = tiny_config(encoder="concat_copy")
    torch.manual_seed(0)
    slac = SLAC(config, action_dim=2, wrench_history_len=3)
    assert isinstance(slac.encoder, CopyOfConcat)
    metrics = slac.update(random_replay(config, 2, 3, episodes=2, steps=12), torch.Generator().manual_seed(0))
    assert np.isfinite(list(metrics.values())).all()
