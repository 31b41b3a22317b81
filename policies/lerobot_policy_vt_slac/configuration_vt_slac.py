"""`VTSlacConfig`: the LeRobot face of `vt_slac.SlacConfig` (`--policy.type=vt_slac`).

The SLAC hyperparameters are not listed here a second time: `VTSlacConfig` inherits the `SlacConfig` dataclass
next to LeRobot's `PreTrainedConfig`, so every SLAC field is a flat policy field (`--policy.encoder=vtt`,
`--policy.seq_len=4`, ...), is saved in `config.json` and is validated by `SlacConfig.__post_init__`.
"""

from dataclasses import dataclass, field, fields

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION, OBS_STR

from vt_slac.config import SlacConfig

# LeRobot feature keys of the wrist F/T streams: LeRobot's `preprocess_observation` maps the env's `wrench` and
# `wrench_history` observations to these, and `vt-slac record` stores them under the same names.
OBS_WRENCH = f"{OBS_STR}.wrench"
OBS_WRENCH_HISTORY = f"{OBS_STR}.wrench_history"
#: the dataset's per-frame terminal flag (`vt-slac record` writes it): the frame's action ended the episode in a
#: terminal state (success), not at the time limit
TERMINATED = "next.terminated"


@PreTrainedConfig.register_subclass("vt_slac")
@dataclass
class VTSlacConfig(PreTrainedConfig, SlacConfig):
    """SLAC with a visuo-tactile encoder (`encoder`: fusion | vtt | poe | concat) as a LeRobot policy.

    Inputs: one camera (`observation.images.<camera>`, 3 x image_size x image_size), `observation.wrench` (6,) and
    `observation.wrench_history` (K, 6); output: `action` (A,) in [-1, 1]. Offline training (`lerobot-train`) reads
    windows of `seq_len + 1` frames and the `seq_len` actions and rewards between them.
    """

    # SLAC works on raw inputs: images as uint8 (the encoders divide by 255), wrenches scaled by
    # `force_normalization`, actions already in [-1, 1]. LeRobot's normalizer therefore stays the identity.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )
    # `select_action` samples from the actor when the policy is in training mode and takes the mean in eval mode
    # (`lerobot-eval` and `lerobot-train`'s periodic evaluation call `policy.eval()`); set True to sample always.
    stochastic_eval: bool = False

    def __post_init__(self) -> None:
        PreTrainedConfig.__post_init__(self)
        SlacConfig.__post_init__(self)

    # --- the core's own config ---------------------------------------------------------------------------------
    def slac_config(self) -> SlacConfig:
        """The `vt_slac.SlacConfig` these fields describe (what `vt_slac.SLAC` is built from)."""
        return SlacConfig(**{f.name: getattr(self, f.name) for f in fields(SlacConfig)})

    @classmethod
    def from_slac_config(cls, slac_config: SlacConfig, **policy_fields) -> "VTSlacConfig":
        """A policy config carrying `slac_config`'s hyperparameters (plus LeRobot fields such as `device`)."""
        return cls(**{f.name: getattr(slac_config, f.name) for f in fields(SlacConfig)}, **policy_fields)

    # --- SLAC's S + 1 frame windows ----------------------------------------------------------------------------
    # A sample at frame t is the window of frames t-S+1 .. t+1 and the S transitions between them: its last
    # transition is frame t's own (action t, reward t, frame t's next.terminated). Frames before the episode's first
    # are padding (LeRobot marks them `*_is_pad`; the policy zeroes them, as the actor's history pads an episode
    # start); at an episode's last frame the frame after it is padding too, and the window is kept when the
    # episode terminated there (its done flag ends the bootstrap, so the success reward is learned).
    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.seq_len, 2))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(1 - self.seq_len, 1))  # action t leads from frame t to frame t + 1

    @property
    def reward_delta_indices(self) -> list[int]:
        return list(range(1 - self.seq_len, 1))

    @property
    def drop_n_last_frames(self) -> int:
        return 0  # every frame's transition is a window's last, the episode's last one included

    # --- features ----------------------------------------------------------------------------------------------
    @property
    def image_key(self) -> str:
        return next(iter(self.image_features))

    @property
    def wrench_history_len(self) -> int:
        return int(self.input_features[OBS_WRENCH_HISTORY].shape[0])

    @property
    def action_dim(self) -> int:
        return int(self.action_feature.shape[0])

    def validate_features(self) -> None:
        def fail(what: str) -> None:
            raise ValueError(
                f"vt_slac needs one camera image, '{OBS_WRENCH}' (6,), '{OBS_WRENCH_HISTORY}' (K, 6) and "
                f"'{ACTION}' (A,): {what}. Got input_features={self.input_features}, "
                f"output_features={self.output_features}"
            )

        if len(self.image_features) != 1:
            fail(f"expected exactly 1 VISUAL input feature, got {sorted(self.image_features)}")
        expected_image = (3, self.image_size, self.image_size)
        image_shape = tuple(next(iter(self.image_features.values())).shape)
        if image_shape != expected_image:
            fail(f"'{self.image_key}' has shape {image_shape}, expected {expected_image} for image_size={self.image_size} "
                 f"(set --policy.image_size={image_shape[-1]} to match the camera)")
        inputs = self.input_features or {}
        if OBS_WRENCH not in inputs or tuple(inputs[OBS_WRENCH].shape) != (6,):
            fail(f"'{OBS_WRENCH}' missing or not of shape (6,)")
        history = inputs.get(OBS_WRENCH_HISTORY)
        if history is None or len(history.shape) != 2 or history.shape[1] != 6:
            fail(f"'{OBS_WRENCH_HISTORY}' missing or not of shape (K, 6)")
        if self.action_feature is None or len(self.action_feature.shape) != 1:
            fail(f"'{ACTION}' missing or not a vector")

    def set_default_features(self, *, action_dim: int, wrench_history_len: int) -> None:
        """Fill input/output features for a policy built outside LeRobot's factories (e.g. by `vt-slac train`): those
        of the vt_robosuite tasks for these shapes, so that `lerobot-eval --env.type=vt_robosuite` accepts it."""
        from vt_robosuite.lerobot_env import policy_features_for  # the env side owns the observation names

        features = policy_features_for(self.image_size, wrench_history_len, action_dim)
        self.input_features = {key: ft for key, ft in features.items() if ft.type is not FeatureType.ACTION}
        self.output_features = {ACTION: features[ACTION]}

    # --- optimisation presets (lerobot-train) ------------------------------------------------------------------
    def get_optimizer_preset(self) -> AdamConfig:
        # LeRobot's optimizer takes SLAC's model step (`VTSlacPolicy.get_optim_params`: the encoder and latent
        # model at lr_model), as the core's model Adam does: no clipping; `update()` steps the rest.
        return AdamConfig(lr=self.lr_model, grad_clip_norm=0.0)

    def get_scheduler_preset(self) -> None:
        return None
