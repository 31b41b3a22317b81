"""The LeRobot env type `vt_robosuite`: `--env.type=vt_robosuite --env.task=DoorOpen-v0`.

LeRobot makes the env with `gym.make("vt_robosuite/<task>", **gym_kwargs)` (`package_name` is `vt_robosuite`, whose
import registers the ids) and turns each observation into policy inputs with `preprocess_observation`:

    env observation      LeRobot feature                        shape
    pixels               observation.images.taskview            (3, H, W) float in [0, 1]
    agent_pos            observation.state                      (4,)
    wrench               observation.wrench                     (6,)
    wrench_history       observation.wrench_history             (K, 6)
    (action)             action                                 (A,)

`preprocess_observation` names a single (non-dict) `pixels` image `observation.image`; the env preprocessor
(`get_env_processors`) renames it to `observation.images.taskview`, the camera key datasets recorded by
`vt-slac record` use. The wrench keys pass through `preprocess_observation` unchanged in name.

Shapes (camera size, K, action dim) differ between tasks and options, so they are read from the task's own
spaces: the env is built once per process and configuration, then closed.

This module imports LeRobot's env config and gymnasium, never the learning core or the policy plugin.
"""

from dataclasses import dataclass, field
from functools import cache

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import PolicyProcessorPipeline, RenameObservationsProcessorStep
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_IMAGES, OBS_STATE, OBS_STR

from vt_robosuite.envs.registration import NAMESPACE, full_id

CAMERA = "taskview"  # LeRobot's name for the task camera (the `pixels` observation)
IMAGE_KEY = f"{OBS_IMAGES}.{CAMERA}"
CONTROL_FPS = 20  # every vt_robosuite task steps at 20 Hz

# env observation key -> (LeRobot feature key, feature type)
OBSERVATION_FEATURES: dict[str, tuple[str, FeatureType]] = {
    "pixels": (IMAGE_KEY, FeatureType.VISUAL),
    "agent_pos": (OBS_STATE, FeatureType.STATE),
    "wrench": (f"{OBS_STR}.wrench", FeatureType.STATE),
    "wrench_history": (f"{OBS_STR}.wrench_history", FeatureType.STATE),
}


def policy_features_for(image_size: int, wrench_history_len: int, action_dim: int) -> dict[str, PolicyFeature]:
    """The LeRobot features of a vt_robosuite task from its shapes alone, without building the env: what a policy
    trained outside LeRobot (`vt-slac train`) declares so that `lerobot-eval --env.type=vt_robosuite` accepts it.
    Equals `VTRobosuiteEnv(task=...).policy_features()` for a task of these shapes (tests/test_lerobot_env.py)."""
    return {
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,)),
        IMAGE_KEY: PolicyFeature(type=FeatureType.VISUAL, shape=(3, image_size, image_size)),
        OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(4,)),
        f"{OBS_STR}.wrench": PolicyFeature(type=FeatureType.STATE, shape=(6,)),
        f"{OBS_STR}.wrench_history": PolicyFeature(type=FeatureType.STATE, shape=(wrench_history_len, 6)),
    }


@cache
def _task_shapes(gym_id: str, kwargs: tuple[tuple[str, object], ...]) -> tuple[dict[str, tuple[int, ...]], int]:
    """(observation shapes by env key, action dim) of a task, read from a throwaway instance."""
    import vt_robosuite  # noqa: F401  (registers the gymnasium ids)

    env = gym.make(gym_id, disable_env_checker=True, **dict(kwargs))
    try:
        spaces = env.observation_space.spaces
        missing = [key for key in OBSERVATION_FEATURES if key not in spaces]
        if missing:
            raise ValueError(f"{gym_id} observations lack {missing}; the vt_robosuite contract has {list(OBSERVATION_FEATURES)}")
        shapes = {key: tuple(int(d) for d in spaces[key].shape) for key in OBSERVATION_FEATURES}
        action_shape = env.action_space.shape
        if action_shape is None or len(action_shape) != 1:
            raise ValueError(f"{gym_id} action space {env.action_space} is not a vector Box")
        return shapes, int(action_shape[0])
    finally:
        env.close()


@EnvConfig.register_subclass("vt_robosuite")
@dataclass
class VTRobosuiteEnv(EnvConfig):
    """A vt_robosuite task for LeRobot. `None` options keep the task's own default."""

    task: str = "DoorOpen-v0"
    fps: int = CONTROL_FPS
    episode_length: int | None = None  # max steps per episode; None: the task's (200 for the robosuite tasks)
    camera_size: int | None = None  # H = W of `pixels`; None: the task's default (84 for the robosuite tasks)
    occlusion: str | None = None  # "none" | "low" | "high" (robosuite tasks); None: the task's default
    render_mode: str = "rgb_array"  # env.render() frames for LeRobot's evaluation videos
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.task = full_id(self.task)[len(NAMESPACE) + 1 :]  # clear error listing valid names if unknown
        if self.fps != CONTROL_FPS:
            raise ValueError(f"env.fps={self.fps}: vt_robosuite tasks run at {CONTROL_FPS} Hz")
        # the shapes do not depend on the episode length or the render mode: leave those out of the cache key
        shape_kwargs = {k: v for k, v in self.gym_kwargs.items() if k not in ("max_episode_steps", "render_mode")}
        shapes, action_dim = _task_shapes(self.gym_id, tuple(sorted(shape_kwargs.items())))
        self.features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))}
        self.features_map = {ACTION: ACTION}
        for env_key, (policy_key, feature_type) in OBSERVATION_FEATURES.items():
            self.features[env_key] = PolicyFeature(type=feature_type, shape=shapes[env_key])
            self.features_map[env_key] = policy_key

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
        return PolicyProcessorPipeline(steps=[rename]), PolicyProcessorPipeline(steps=[])

    def policy_features(self) -> dict[str, PolicyFeature]:
        """The LeRobot features a policy for this task sees (images channel-first), keyed by feature name."""
        from lerobot.envs.utils import env_to_policy_features

        return env_to_policy_features(self)

    def dataset_features(self) -> dict[str, dict]:
        """`LeRobotDataset.create` features of this task's observations and actions (camera stored as video)."""
        features = {}
        for env_key, feature in self.features.items():
            name = self.features_map[env_key]
            if feature.type is FeatureType.VISUAL:
                features[name] = {"dtype": "video", "shape": feature.shape, "names": ["height", "width", "channel"]}
            else:
                features[name] = {"dtype": "float32", "shape": feature.shape, "names": None}
        return features


__all__ = ["CAMERA", "CONTROL_FPS", "IMAGE_KEY", "OBSERVATION_FEATURES", "VTRobosuiteEnv", "policy_features_for"]
