"""The LeRobot env type `vt_robosuite`: `--env.type=vt_robosuite --env.task=DoorOpen-v0`.

The `lerobot_env_vt_robosuite` distribution (`lerobot_env/`) is what LeRobot's plugin loader imports; it
re-exports this module, which registers the type. LeRobot makes the env with `gym.make("vt_robosuite/<task>",
**gym_kwargs)` (`package_name` is `vt_robosuite`, whose import registers the ids), turns each observation into
policy inputs with `preprocess_observation`, then runs this type's env preprocessor:

    env observation         LeRobot feature                 shape        names
    pixels                  observation.images.taskview     (3, H, W)    float in [0, 1]
    agent_pos + wrench      observation.state               (10,)        STATE_NAMES
    wrench                  observation.wrench              (6,)         WRENCH_NAMES
    wrench_history          observation.wrench_history      (K, 6)       WRENCH_NAMES (the last axis)
    (action)                action                          (A,)         ACTION_NAMES[:A]

`observation.state` is the end-effector position, the gripper opening and the end-of-step wrench, as real LeRobot
robots put their scalar sensors (F/T included) into the state: a policy that reads only the state and a camera
(ACT, Diffusion) gets touch. SLAC reads the wrench streams under their own keys.

`preprocess_observation` names a single (non-dict) `pixels` image `observation.image` and `agent_pos`
`observation.state` (4 values); the env preprocessor (`get_env_processors`) renames the image to
`observation.images.taskview` (the camera key of `vt-slac record` datasets) and appends the wrench to the state.
`frame_features` does the same to a raw observation for datasets, so recorded frames and evaluation inputs agree.

Shapes come from the task registry (`registration.TASKS`, checked against the built envs by
tests/test_lerobot_env.py): making the config builds no env.

This module imports LeRobot's env config and gymnasium, never the learning core or the policy plugin.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import (
    ObservationProcessorStep,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
)
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_IMAGES, OBS_STATE, OBS_STR

from vt_robosuite.envs.registration import CONTROL_FREQ, NAMESPACE, short_id, task_spec

CAMERA = "taskview"  # LeRobot's name for the task camera (the `pixels` observation)
IMAGE_KEY = f"{OBS_IMAGES}.{CAMERA}"
OBS_WRENCH = f"{OBS_STR}.wrench"
OBS_WRENCH_HISTORY = f"{OBS_STR}.wrench_history"
CONTROL_FPS = CONTROL_FREQ  # every vt_robosuite task steps at this rate

AGENT_POS_NAMES = ("eef_x", "eef_y", "eef_z", "gripper_opening")  # the env's `agent_pos` (m)
WRENCH_NAMES = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")  # N, N m, world axes
STATE_NAMES = AGENT_POS_NAMES + WRENCH_NAMES
ACTION_NAMES = ("delta_x", "delta_y", "delta_z", "gripper")  # a task with A actions uses the first A


def policy_features_for(image_size: int, wrench_history_len: int, action_dim: int) -> dict[str, PolicyFeature]:
    """The LeRobot features of a vt_robosuite task from its shapes: what a policy trained outside LeRobot
    (`vt-slac train`) declares so that `lerobot-eval --env.type=vt_robosuite` accepts it.
    Equals `VTRobosuiteEnv(task=...).policy_features()` for a task of these shapes."""
    if not 1 <= action_dim <= len(ACTION_NAMES):
        raise ValueError(f"action_dim={action_dim}: vt_robosuite tasks have 1 to {len(ACTION_NAMES)} actions")
    return {
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,)),
        IMAGE_KEY: PolicyFeature(type=FeatureType.VISUAL, shape=(3, image_size, image_size)),
        OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),)),
        OBS_WRENCH: PolicyFeature(type=FeatureType.STATE, shape=(len(WRENCH_NAMES),)),
        OBS_WRENCH_HISTORY: PolicyFeature(type=FeatureType.STATE, shape=(wrench_history_len, len(WRENCH_NAMES))),
    }


def dataset_features(image_size: int, wrench_history_len: int, action_dim: int) -> dict[str, dict]:
    """`LeRobotDataset.create` features of a task's observations and action (camera stored as video), with `names`
    on every vector feature (for the wrench history: the names of its last axis)."""
    names = {OBS_STATE: list(STATE_NAMES), OBS_WRENCH: list(WRENCH_NAMES), OBS_WRENCH_HISTORY: list(WRENCH_NAMES),
             ACTION: list(ACTION_NAMES[:action_dim])}
    features = {}
    for key, feature in policy_features_for(image_size, wrench_history_len, action_dim).items():
        if feature.type is FeatureType.VISUAL:
            features[key] = {"dtype": "video", "shape": (image_size, image_size, 3),
                             "names": ["height", "width", "channel"]}
        else:
            features[key] = {"dtype": "float32", "shape": feature.shape, "names": names[key]}
    return features


def frame_features(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """A raw env observation as the dataset/policy features (what `vt-slac record` stores per frame)."""
    return {
        IMAGE_KEY: np.asarray(obs["pixels"]),
        OBS_STATE: np.concatenate([np.asarray(obs["agent_pos"], np.float32), np.asarray(obs["wrench"], np.float32)]),
        OBS_WRENCH: np.asarray(obs["wrench"], np.float32),
        OBS_WRENCH_HISTORY: np.asarray(obs["wrench_history"], np.float32),
    }


@dataclass
@ProcessorStepRegistry.register(name="vt_robosuite_state_with_wrench")
class StateWithWrenchProcessorStep(ObservationProcessorStep):
    """`observation.state` (the env's 4 `agent_pos` values) -> the 10 of STATE_NAMES: `observation.wrench` appended."""

    def observation(self, observation):
        state, wrench = observation[OBS_STATE], observation[OBS_WRENCH]
        if state.shape[-1] != len(AGENT_POS_NAMES):
            raise ValueError(f"{OBS_STATE} has {state.shape[-1]} values, expected the env's {len(AGENT_POS_NAMES)} "
                             f"({', '.join(AGENT_POS_NAMES)}) before the wrench is appended")
        import torch

        observation = dict(observation)
        observation[OBS_STATE] = torch.cat([state, wrench.to(state.dtype)], dim=-1)
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation = dict(features[PipelineFeatureType.OBSERVATION])
        if OBS_STATE in observation:
            observation[OBS_STATE] = PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),))
        return {**features, PipelineFeatureType.OBSERVATION: observation}


@EnvConfig.register_subclass("vt_robosuite")
@dataclass
class VTRobosuiteEnv(EnvConfig):
    """A vt_robosuite task for LeRobot. `None` options keep the task's own default."""

    task: str = "DoorOpen-v0"
    fps: int = CONTROL_FPS
    episode_length: int | None = None  # max steps per episode; None: the task's (200 for the robosuite tasks)
    camera_size: int | None = None  # H = W of `pixels`; None: the task's default (84 for the robosuite tasks)
    occlusion: str | None = None  # "none" | "low" | "high" (robosuite tasks); None: the task's default
    render_mode: str | None = "rgb_array"  # env.render() frames for LeRobot's evaluation videos
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.task = short_id(self.task)  # clear error listing valid names if unknown
        if self.fps != CONTROL_FPS:
            raise ValueError(f"env.fps={self.fps}: vt_robosuite tasks run at {CONTROL_FPS} Hz")
        if self.camera_size is not None and int(self.camera_size) < 8:
            raise ValueError(f"env.camera_size={self.camera_size}: expected >= 8")
        # keyed by LeRobot feature name (features_map is the identity): the state is composed by the preprocessor
        features = policy_features_for(*self.shapes)
        image = features[IMAGE_KEY]
        features[IMAGE_KEY] = PolicyFeature(type=image.type, shape=(*image.shape[1:], image.shape[0]))  # env: HWC
        self.features = features
        self.features_map = {key: key for key in features}

    @property
    def shapes(self) -> tuple[int, int, int]:
        """(camera size, wrench history length K, action dim) of this configuration."""
        size, history, action_dim = task_spec(self.task).shapes
        return (int(self.camera_size) if self.camera_size is not None else size), history, action_dim

    @property
    def task_description(self) -> str:
        """The plain-language instruction (the envs' `task_description`, recorded frames' `task`)."""
        return task_spec(self.task).description

    @property
    def package_name(self) -> str:
        return NAMESPACE  # gym ids are vt_robosuite/<task>; importing vt_robosuite registers them

    @property
    def gym_kwargs(self) -> dict:
        kwargs: dict = {"render_mode": self.render_mode}
        if self.episode_length is not None:
            kwargs["max_episode_steps"] = self.episode_length
        if self.camera_size is not None:
            kwargs["camera_size"] = self.camera_size
        if self.occlusion is not None:
            kwargs["occlusion"] = self.occlusion
        return kwargs

    def get_env_processors(self):
        # preprocess_observation calls a single camera `observation.image`; datasets and policies use the camera name
        rename = RenameObservationsProcessorStep(rename_map={OBS_IMAGE: IMAGE_KEY})
        return PolicyProcessorPipeline(steps=[rename, StateWithWrenchProcessorStep()]), PolicyProcessorPipeline(steps=[])

    def policy_features(self) -> dict[str, PolicyFeature]:
        """The LeRobot features a policy for this task sees (images channel-first), keyed by feature name."""
        from lerobot.envs.utils import env_to_policy_features

        return env_to_policy_features(self)

    def dataset_features(self) -> dict[str, dict]:
        """`LeRobotDataset.create` features of this task's observations and action (see `dataset_features`)."""
        return dataset_features(*self.shapes)


__all__ = ["ACTION_NAMES", "CAMERA", "CONTROL_FPS", "IMAGE_KEY", "STATE_NAMES", "WRENCH_NAMES",
           "StateWithWrenchProcessorStep", "VTRobosuiteEnv", "dataset_features", "frame_features",
           "policy_features_for"]
