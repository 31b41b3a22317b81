"""`VTSlacPolicy`: the learning core's `vt_slac.SLAC` as a LeRobot `PreTrainedPolicy`.

Nothing of SLAC is re-implemented here. The policy only translates:

* LeRobot batches (`observation.images.<camera>` float in [0, 1], `observation.wrench`, `observation.wrench_history`,
  `action`, `next.reward`, windows of S + 1 frames) <-> the core's batch (`vt_slac.constants`);
* LeRobot's training loop (`policy.forward(batch)`, `loss.backward()`, one optimizer's `step()`, then
  `policy.update()`) <-> the core's update, step by step as `vt-slac train` takes it (`SLAC.update`): `forward`
  returns the model loss (`SLAC.model_losses`), LeRobot's optimizer (the core's model parameter group and
  learning rate, `get_optim_params`) takes the model step, and `update()` takes the core's actor-critic step
  (`SLAC.update_actor_critic`: critic, actor, temperature, target critics) on the same windows with the features
  the encoder gave them before the model step. One update rule for both trainers.
* the per-episode observation / action history for acting: `vt_slac.ObservationHistory`, one per environment.
"""

from pathlib import Path

import numpy as np
import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, REWARD
from lerobot.utils.device_utils import resolve_safetensors_device
from safetensors.torch import load_file
from torch import Tensor

from lerobot_policy_vt_slac.configuration_vt_slac import OBS_WRENCH, OBS_WRENCH_HISTORY, TERMINATED, VTSlacConfig
from vt_slac import constants as C
from vt_slac.algorithm import SLAC
from vt_slac.checks import check_finite
from vt_slac.history import ObservationHistory


class CheckpointMismatchError(RuntimeError):
    """The weights file does not fit the model its config describes (missing, unexpected or reshaped tensors)."""


def compare_state_dict(model: torch.nn.Module, stored: dict[str, tuple[int, ...]]) -> tuple[list, list, list]:
    """Tensors of `model` absent from `stored` (name -> shape), stored names `model` lacks, and shape mismatches.
    A tensor the model holds under several names (tied weights; safetensors keeps one name) is present when any
    of its names is stored."""
    state = model.state_dict()
    aliases: dict = {}
    for name, tensor in state.items():
        aliases.setdefault((tensor.data_ptr(), tuple(tensor.shape)) if tensor.numel() else name, []).append(name)
    missing = sorted(names[0] for names in aliases.values() if not any(n in stored for n in names))
    unexpected = sorted(set(stored) - set(state))
    reshaped = sorted(n for n in set(stored) & set(state) if tuple(state[n].shape) != tuple(stored[n]))
    return missing, unexpected, reshaped


def to_uint8_images(images: Tensor) -> Tensor:
    """LeRobot images (float in [0, 1], from the env or decoded video) -> the core's raw uint8 pixels."""
    if images.dtype == torch.uint8:
        return images
    return images.mul(255.0).round_().clamp_(0, 255).to(torch.uint8)


class VTSlacPolicy(PreTrainedPolicy):
    config_class = VTSlacConfig
    name = "vt_slac"

    def __init__(self, config: VTSlacConfig, slac: SLAC | None = None, **kwargs):
        """`slac`: an existing core module to hold instead of building a fresh one (see `from_slac`).
        make_policy also passes dataset_stats / dataset_meta: SLAC needs neither (identity normalization)."""
        super().__init__(config)
        config.validate_features()
        self.config: VTSlacConfig = config
        self.slac = slac if slac is not None else SLAC(config.slac_config(), config.action_dim, config.wrench_history_len)
        self._actor_critic_inputs: tuple[dict, Tensor | None] | None = None  # forward -> update (training)
        self._actor_critic_metrics: dict[str, float] = {}
        self.reset()

    @classmethod
    def from_slac(cls, slac: SLAC, input_features: dict | None = None, output_features: dict | None = None,
                  **policy_fields) -> "VTSlacPolicy":
        """Wrap an existing core module (e.g. the one `vt-slac train` trains) without copying its weights.

        Features default to those of the vt_robosuite tasks for the module's shapes (`set_default_features`), so
        `VTSlacPolicy.from_slac(slac).save_pretrained(dir)` writes a checkpoint that `lerobot-eval
        --env.type=vt_robosuite` and `VTSlacPolicy.from_pretrained` load.
        """
        policy_fields.setdefault("device", str(slac.device))
        config = VTSlacConfig.from_slac_config(slac.config, **policy_fields)
        if input_features is None or output_features is None:
            config.set_default_features(action_dim=slac.action_dim, wrench_history_len=slac.wrench_history_len)
        if input_features is not None:
            config.input_features = input_features
        if output_features is not None:
            config.output_features = output_features
        if (slac.action_dim, slac.wrench_history_len) != (config.action_dim, config.wrench_history_len):
            raise ValueError(
                f"slac was built for action_dim={slac.action_dim}, wrench_history_len={slac.wrench_history_len}; "
                f"the features say action_dim={config.action_dim}, wrench_history_len={config.wrench_history_len}"
            )
        return cls(config, slac=slac)  # the caller's module itself: no second set of weights is built

    # --- saving: a checkpoint is complete on its own ------------------------------------------------------------
    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """config.json + model.safetensors, plus the (stateless) processors, so that `lerobot-eval` and
        `make_pre_post_processors(pretrained_path=...)` accept any saved policy, not only lerobot-train's."""
        super()._save_pretrained(save_directory, state_dict=state_dict)
        from lerobot_policy_vt_slac.processor_vt_slac import make_vt_slac_pre_post_processors

        for pipeline in make_vt_slac_pre_post_processors(self.config):
            pipeline.save_pretrained(save_directory)

    @classmethod
    def _load_as_safetensor(cls, model, model_file: str, map_location: str, strict: bool):
        """Always strict, whatever `strict` says (LeRobot's `from_pretrained` and lerobot-eval pass False): a
        checkpoint of another encoder or size must not half-load. Raises `CheckpointMismatchError` naming the
        missing, unexpected and reshaped tensors."""
        # read the tensors first, so that a mismatch is reported whole before anything is copied into the model
        state = load_file(model_file, device=resolve_safetensors_device(map_location))
        missing, unexpected, reshaped = compare_state_dict(model, {k: tuple(v.shape) for k, v in state.items()})
        if missing or unexpected or reshaped:
            def listed(names: list[str]) -> str:
                return ", ".join(names[:6]) + (f", ... ({len(names) - 6} more)" if len(names) > 6 else "")

            problems = [f"{len(missing)} tensors missing ({listed(missing)})" if missing else "",
                        f"{len(unexpected)} unexpected ({listed(unexpected)})" if unexpected else "",
                        f"{len(reshaped)} of another shape ({listed(reshaped)})" if reshaped else ""]
            raise CheckpointMismatchError(
                f"{model_file} does not match the vt_slac model its config.json describes (encoder "
                f"{model.config.encoder!r}): {'; '.join(p for p in problems if p)}. The weights belong to another "
                "encoder or size: pass the config.json saved with them.")
        model.load_state_dict(state, strict=False)  # checked above; a tied tensor's other names share its storage
        return model

    # --- the model card of `lerobot-train --policy.push_to_hub` ----------------------------------------------------
    def generate_model_card(self, dataset_repo_id: str, model_type: str, license: str | None,
                            tags: list[str] | None, cfg=None, dataset_meta=None):
        """vt-robosuite's card (install lines, the exact lerobot-eval command, what trained it) instead of
        LeRobot's generic one; LeRobot's where the vt-robosuite app that renders it is not installed."""
        try:
            from vt_robosuite.app.cards import lerobot_train_model_card
        except ImportError:
            return super().generate_model_card(dataset_repo_id, model_type, license, tags, cfg=cfg,
                                               dataset_meta=dataset_meta)
        return lerobot_train_model_card(self.config, dataset_repo_id, license=license, tags=tags, cfg=cfg,
                                        dataset_meta=dataset_meta)

    # --- acting -------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Start new episodes: forget every environment's frames and actions."""
        self._histories: list[ObservationHistory] | None = None
        self._last_actions: np.ndarray | None = None

    def _raw_observations(self, batch: dict[str, Tensor]) -> list[dict[str, np.ndarray]]:
        images = to_uint8_images(batch[self.config.image_key])
        wrench, history = batch[OBS_WRENCH], batch[OBS_WRENCH_HISTORY]
        if images.ndim == 3:  # unbatched
            images, wrench, history = images[None], wrench[None], history[None]
        if wrench.ndim == 1:
            wrench = wrench[None]
        if history.ndim == 2:
            history = history[None]
        size = self.config.image_size
        if tuple(images.shape[1:]) != (3, size, size):
            raise ValueError(
                f"{self.config.image_key} has shape {tuple(images.shape[1:])}, but this policy was trained on "
                f"(3, {size}, {size}) images: run the env with that camera size (lerobot-eval: --env.camera_size={size})"
            )
        images = images.permute(0, 2, 3, 1).cpu().numpy()  # the env's (H, W, 3) layout
        wrench = wrench.float().cpu().numpy()
        history = history.float().cpu().numpy()
        return [
            {C.OBS_PIXELS: images[i], C.OBS_WRENCH: wrench[i], C.OBS_WRENCH_HISTORY: history[i]}
            for i in range(images.shape[0])
        ]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """One action per environment from its last S frames and S - 1 actions (kept here between calls)."""
        observations = self._raw_observations(batch)
        if self._histories is None or len(self._histories) != len(observations):
            self._histories = [ObservationHistory(self.config.seq_len, self.config.action_dim) for _ in observations]
            for history, obs in zip(self._histories, observations):
                history.reset(obs)
        else:
            for history, action, obs in zip(self._histories, self._last_actions, observations):
                history.append(action, obs)
        deterministic = not (self.training or self.config.stochastic_eval)
        actions = self.slac.act_batch(self._histories, deterministic=deterministic)  # one pass for all envs
        self._last_actions = actions
        return torch.from_numpy(actions).to(batch[self.config.image_key].device)

    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        raise NotImplementedError("vt_slac acts one step at a time from its own history: use select_action")

    # --- offline training (lerobot-train) -----------------------------------------------------------------------
    def core_batch(self, batch: dict[str, Tensor]) -> tuple[dict[str, Tensor], int]:
        """A LeRobot batch of S + 1 frame windows (``VTSlacConfig.observation_delta_indices``) -> the core's batch.

        Frames before an episode's first (LeRobot repeats the first frame and marks it ``<key>_is_pad``) become
        all-zero frames with zero actions and rewards, exactly the padding of the actor's history and of the
        online replay. A window whose last frame is padding ends the episode: with ``next.terminated`` its done
        flag is 1 (the terminal step's reward is learned and nothing is bootstrapped from the padded frame); a
        time-limit end is not a transition and the window is dropped. Every window is a demonstration
        (``is_demo``: the actor's behaviour-cloning term applies).
        """
        s = self.config.seq_len
        images = batch[self.config.image_key]
        if images.ndim != 5 or images.shape[1] != s + 1:
            raise ValueError(
                f"batch[{self.config.image_key!r}] has shape {tuple(images.shape)}, expected (B, seq_len + 1 = {s + 1}, "
                f"3, H, W): train with the policy's observation_delta_indices (lerobot-train does)"
            )
        b = images.shape[0]
        rewards = batch[REWARD]
        if rewards.ndim == 2:
            rewards = rewards[..., None]
        frame_pad = batch.get(f"{self.config.image_key}_is_pad", torch.zeros(b, s + 1, dtype=torch.bool))
        frame_pad = frame_pad.to(images.device).bool()
        before_start = frame_pad.clone()
        before_start[:, -1] = False  # only the last frame can pad past the episode's end
        real = (~before_start).float()
        core = {
            C.IMAGES: to_uint8_images(images) * (~before_start).to(torch.uint8)[..., None, None, None],
            C.WRENCH: batch[OBS_WRENCH].float() * real[..., None],
            C.WRENCH_HISTORY: batch[OBS_WRENCH_HISTORY].float() * real[..., None, None],
            # the transition into frame j + 1 is padding while frame j + 1 is
            C.ACTIONS: batch[ACTION].float() * real[:, 1:, None],
            C.REWARDS: rewards.float() * real[:, 1:, None],
        }
        terminated = batch.get(TERMINATED)
        terminated = (torch.zeros(b, dtype=torch.bool, device=images.device) if terminated is None
                      else terminated.reshape(b, -1)[:, -1].bool())
        past_end = frame_pad[:, -1]
        dones = torch.zeros_like(core[C.REWARDS])
        dones[:, -1, 0] = (past_end & terminated).float()
        core[C.DONES] = dones
        core[C.IS_DEMO] = torch.ones(b, dtype=torch.bool, device=images.device)
        valid = ~past_end | terminated
        n_valid = int(valid.sum())
        if n_valid < 2:
            raise ValueError(
                f"only {n_valid} of {b} windows are transitions (a window past a time-limit end is not); SLAC needs "
                f"at least 2 (alignment negatives come from another window): use a larger --batch_size"
            )
        if n_valid < b:
            core = {k: v[valid] for k, v in core.items()}
        return core, n_valid

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """SLAC's model loss on a batch of windows (gradient on the encoder and latent model only); no weight
        changes. In training mode the windows and their features are kept for `update()`, which takes the
        actor-critic step after LeRobot's optimizer has taken the model step. The metrics carry this batch's model
        terms and the last actor-critic step's losses."""
        if reduction != "mean":
            raise ValueError(f"vt_slac computes batch-mean losses only, got reduction={reduction!r}")
        core, n_windows = self.core_batch(batch)
        slac = self.slac
        with torch.enable_grad():  # also when called under no_grad (lerobot-train's held-out loss)
            losses, metrics, features = slac.model_losses(slac.prepare_batch(core))
        check_finite(losses, int(slac.num_updates))
        if self.training:
            # as in SLAC.update: the actor-critic step reads the features from before the model step, or encodes
            # the frames itself (after it) when the critic's gradient trains the encoder
            self._actor_critic_inputs = (core, None if slac.config.critic_grad_to_encoder else features.detach())
        metrics.update({f"model/{k}": float(v.detach()) for k, v in losses.items()})
        metrics.update(self._actor_critic_metrics)
        metrics["windows"] = n_windows
        return losses["model_loss"], metrics

    def get_optim_params(self) -> list[dict]:
        """The parameter group of the core's model optimizer (encoder and latent model) with its learning rate:
        LeRobot's optimizer takes the model step. The critic, actor and temperature keep the core's own
        optimizers, which `update()` steps."""
        return [{"params": list(group["params"]), "lr": group["lr"]}
                for group in self.slac.optimizers["model"].param_groups]

    def update(self) -> None:
        """After LeRobot's optimizer step (lerobot-train calls it): the core's actor-critic step on the windows of
        the last `forward`, which also moves the target critics and counts the update."""
        if self._actor_critic_inputs is None:
            raise RuntimeError("update() takes the actor-critic step on the windows of the last forward() in "
                               "training mode; call policy.train() and forward(batch) first")
        core, features = self._actor_critic_inputs
        self._actor_critic_inputs = None
        self._actor_critic_metrics = self.slac.update_actor_critic(core, features)


__all__ = ["CheckpointMismatchError", "VTSlacPolicy", "compare_state_dict", "to_uint8_images"]
