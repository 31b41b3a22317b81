"""SLAC (Lee et al. 2019) around any visuo-tactile encoder: the losses, the update steps and acting, top to bottom.

One update (``SLAC.update``):
1. model step: encode the S+1 frames of up to ``model_batch_size`` windows, filter the latents with the
   posterior, loss = KL(posterior z1 || prior z1) + image NLL + reward NLL + alignment BCE + contact BCE, one Adam
   step on encoder + latent model;
2. actor-critic step on ``ac_batch_size`` windows: features (no gradient by default), posterior latents z_{S-1},
   z_S, then SAC: twin-critic TD loss with target critics, actor loss, entropy temperature loss, Polyak averaging.

Every window of both steps ends on a stored transition drawn uniformly, as in the reference's buffer
(``SequenceReplay``'s docstring says how shared sequences keep that).

``model_losses`` gives the model loss without stepping, for a caller whose own optimizer takes the model step (the
LeRobot policy, which then calls ``update_actor_critic``: the same rule). A batch is validated once, where it
comes in (``prepare_batch``).
"""

from __future__ import annotations

import contextlib
import copy
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vt_slac import constants as C
from vt_slac.actor_critic import Actor, TwinCritic
from vt_slac.checks import check_finite, validate_batch
from vt_slac.config import SlacConfig
from vt_slac.encoders import contact_labels, make_encoder
from vt_slac.history import ObservationHistory
from vt_slac.latent_model import LatentModel, fixed_std_gaussian_nll_sum, gaussian_kl, gaussian_nll
from vt_slac.precision import PRECISIONS, computes_bf16_natively
from vt_slac.replay import SequenceReplay


# --- the algorithm -------------------------------------------------------------------------------------------
def windows(x: torch.Tensor, length: int) -> torch.Tensor:
    """(B, T, ...) -> (B * (T - length + 1), length, ...): every window of ``length`` consecutive steps."""
    w = x.unfold(1, length, 1)  # (B, W, ..., length)
    return w.movedim(-1, 2).flatten(0, 1)


def model_windows(batch: dict, seq_len: int) -> tuple[dict, torch.Tensor]:
    """A prepared batch of sequences with ``model_window`` and ``window_valid`` -> (the model batch: the S + 1
    frames and S transitions of each sequence's model window, for the sequences where it is valid; (B, T) bool,
    which frames of the batch those are)."""
    b, t = batch[C.IMAGES].shape[:2]
    start = batch[C.MODEL_WINDOW]
    rows = torch.arange(b, device=start.device)
    keep = batch[C.WINDOW_VALID][rows, start]
    frame_index = start[:, None] + torch.arange(seq_len + 1, device=start.device)  # (B, S+1)
    in_model = torch.zeros((b, t), dtype=torch.bool, device=start.device)
    in_model[rows[:, None], frame_index] = keep[:, None]
    kept_rows, kept_frames = rows[keep][:, None], frame_index[keep]
    out = {key: batch[key][kept_rows, kept_frames] for key in C.FRAME_KEYS}
    out.update({key: batch[key][kept_rows, kept_frames[:, :-1]] for key in C.TRANSITION_KEYS})
    if C.IS_DEMO in batch:
        out[C.IS_DEMO] = batch[C.IS_DEMO][keep]
    return out, in_model


@contextlib.contextmanager
def frozen(module: nn.Module):
    """Gradients flow through ``module`` to its inputs but not into its weights (requires_grad off, then back)."""
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class SLAC(nn.Module):
    """SLAC around the encoder ``config.encoder``.

    ``precision`` is how the encoder computes, a run-time choice that is not part of the config (nor saved with
    it): "bf16" runs its convolutions and matmuls under bfloat16 autocast (losses, latent filter, decoder, actor and
    critics stay fp32), "fp32" runs everything in float32, "auto" (the default) is bf16 where the module's device
    computes it natively (``computes_bf16_natively``) and fp32 elsewhere. It can be changed on a built module.
    """

    def __init__(self, config: SlacConfig, action_dim: int, wrench_history_len: int, precision: str = "auto"):
        super().__init__()
        if isinstance(action_dim, bool) or not isinstance(action_dim, int) or action_dim < 1:
            raise ValueError(f"action_dim={action_dim!r}: expected a positive int")
        self.config, self.action_dim, self.wrench_history_len = config, action_dim, wrench_history_len
        self.precision = precision
        cfg = config
        self.encoder = make_encoder(cfg.encoder, cfg, wrench_history_len)
        self.latent = LatentModel(cfg, action_dim)
        self.actor = Actor(cfg.seq_len, cfg.feature_dim, action_dim, cfg.ac_hidden_dim)
        self.critic = TwinCritic(cfg.z1_dim + cfg.z2_dim, action_dim, cfg.ac_hidden_dim)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.initial_alpha)))
        self.target_entropy = -float(action_dim) if cfg.target_entropy is None else cfg.target_entropy
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.int64))

        critic_params = list(self.critic.parameters())
        if cfg.critic_grad_to_encoder:
            critic_params += list(self.encoder.parameters())
        # fused: one kernel over all of a group's tensors instead of a loop per tensor; the same update
        adam = lambda params, lr: torch.optim.Adam(params, lr=lr, fused=True)  # noqa: E731
        self.optimizers = {
            "model": adam([*self.encoder.parameters(), *self.latent.parameters()], cfg.lr_model),
            "critic": adam(critic_params, cfg.lr_critic),
            "actor": adam(self.actor.parameters(), cfg.lr_actor),
            "alpha": adam([self.log_alpha], cfg.lr_alpha),
        }

    @property
    def precision(self) -> str:
        return self._precision

    @precision.setter
    def precision(self, value: str) -> None:
        if value not in PRECISIONS:
            raise ValueError(f"precision={value!r}: expected one of {', '.join(PRECISIONS)}")
        self._precision = value

    @property
    def device(self) -> torch.device:
        return self.log_alpha.device

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp()

    @property
    def uses_bf16(self) -> bool:
        """Whether the encoder runs under bfloat16 autocast on the current device ("auto" resolved)."""
        if self.precision == "auto":
            return computes_bf16_natively(self.device)
        if self.precision == "bf16" and not computes_bf16_natively(self.device):
            raise RuntimeError(f"precision='bf16': this {self.device.type} has no native bfloat16 kernels (on a CPU: "
                               "AVX-512 BF16 or AMX); use precision='auto' or 'fp32'")
        return self.precision == "bf16"

    def _encoder_precision(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.uses_bf16)

    def prepare_batch(self, batch: dict) -> dict:
        """The boundary: validate a batch (``validate_batch``) and move it to this module's device, dones as float.
        ``update``, ``update_model`` and ``update_actor_critic`` call it; ``model_losses`` takes its result."""
        validate_batch(batch, self.config.image_size, self.action_dim, self.wrench_history_len,
                       self.config.seq_len + 1)
        out = {k: batch[k].to(self.device, non_blocking=True) for k in C.BATCH_KEYS}
        out[C.DONES] = out[C.DONES].float()
        if C.WINDOW_VALID in batch:
            b, t = out[C.IMAGES].shape[:2]
            shape = (b, t - self.config.seq_len)
            valid = batch[C.WINDOW_VALID]
            if not isinstance(valid, torch.Tensor) or tuple(valid.shape) != shape:
                raise ValueError(f"batch['window_valid'] must be a {shape} tensor (a flag per window of S + 1 frames)")
            out[C.WINDOW_VALID] = valid.to(self.device).bool()
            if C.MODEL_WINDOW in batch:
                out[C.MODEL_WINDOW] = batch[C.MODEL_WINDOW].to(self.device).long()
        if C.IS_DEMO in batch:
            is_demo = batch[C.IS_DEMO]
            if not isinstance(is_demo, torch.Tensor) or tuple(is_demo.shape) != tuple(out[C.IMAGES].shape[:1]):
                raise ValueError(f"batch['is_demo'] must be a (B,) tensor, B = {out[C.IMAGES].shape[0]}")
            out[C.IS_DEMO] = is_demo.to(self.device).bool()
        return out

    def sample(self, replay: SequenceReplay, batch_size: int, generator: torch.Generator | None = None,
               demos: SequenceReplay | None = None, windows: int = 1) -> dict:
        """The one place batches are drawn for SLAC. ``windows`` = 1: ``batch_size`` independent windows of S + 1
        frames; W > 1: ``batch_size`` sequences of S + W frames with ``window_valid`` and ``model_window``
        (``SequenceReplay.sample_sequences``). With ``demos``, ``round(demo_fraction * batch_size)`` of them (at
        least one) come from the demo replay instead, first, flagged in ``batch['is_demo']``."""
        def draw(source: SequenceReplay, n: int) -> dict:
            if windows == 1:
                return source.sample(n, generator)
            return source.sample_sequences(n, windows, generator)

        if demos is None:
            return draw(replay, batch_size)
        n_demo = min(batch_size - 1, max(1, round(self.config.demo_fraction * batch_size)))
        parts = (draw(demos, n_demo), draw(replay, batch_size - n_demo))
        batch = {key: torch.cat([part[key] for part in parts]) for key in parts[0]}
        batch[C.IS_DEMO] = torch.arange(batch_size) < n_demo
        return batch

    def encode(self, images: torch.Tensor, wrench: torch.Tensor, wrench_history: torch.Tensor) -> torch.Tensor:
        """uint8 images (B, T, 3, H, W) and wrench -> float32 features (B, T, D)."""
        with self._encoder_precision():
            feature = self.encoder(torch.div(images, 255.0), wrench, wrench_history)[0]
        return feature.float()

    # --- the losses ---------------------------------------------------------------------------------------------
    def model_losses(self, batch: dict):
        """The model loss and its terms on the first S+1 frames of each sequence of a prepared batch; no step.

        Returns (losses, metrics, features): ``losses`` maps each term and ``model_loss`` (their weighted sum) to
        a tensor with gradient to the encoder and latent model; ``features`` (B, S+1, D) are the encoder features
        of those frames, with gradient.
        """
        cfg, s = self.config, self.config.seq_len
        images = torch.div(batch[C.IMAGES][:, : s + 1], 255.0)  # uint8 -> float32 in [0, 1], one pass
        wrench, history = batch[C.WRENCH][:, : s + 1], batch[C.WRENCH_HISTORY][:, : s + 1]
        actions, rewards = batch[C.ACTIONS][:, :s], batch[C.REWARDS][:, :s]
        b = images.shape[0]

        # alignment negatives: sequence i's images with the tactile stream of sequence (i + shift) mod B
        num_neg = b if cfg.alignment_negatives is None else min(cfg.alignment_negatives, b)
        shift = int(torch.randint(1, b, ()))
        negative_source = (torch.arange(num_neg, device=self.device) + shift) % b
        with self._encoder_precision():
            encoded = self.encoder.forward_with_negatives(images, wrench, history, negative_source)
        feature, align, contact, align_neg = (t.float() for t in encoded)

        # filter the latents through the window (posterior), score them against the prior, decode
        z1_mean, z1_std, z1, z2 = self.latent.posterior(feature, actions)
        prior_mean, prior_std = self.latent.z1_prior_of(z2, actions)
        z = torch.cat([z1, z2], dim=-1)
        image_mean = self.latent.decoder(z)
        reward_mean, reward_std = self.latent.reward(z[:, :-1], actions, z[:, 1:])

        # sums over latent dims / pixels and time, means over the batch (as in SLAC)
        labels = contact_labels(wrench, cfg.contact_threshold)
        losses = {
            "kl": gaussian_kl(z1_mean, z1_std, prior_mean, prior_std).sum(-1).mean(0).sum(),
            "image_nll": fixed_std_gaussian_nll_sum(images, image_mean, cfg.decoder_std) / b,
            "reward_nll": gaussian_nll(rewards, reward_mean, reward_std).sum(-1).mean(0).sum(),
            "alignment": 0.5 * (F.binary_cross_entropy_with_logits(align, torch.ones_like(align))
                                + F.binary_cross_entropy_with_logits(align_neg, torch.zeros_like(align_neg))),
            "contact": F.binary_cross_entropy_with_logits(contact, labels),
        }
        losses["model_loss"] = (cfg.kl_weight * losses["kl"] + losses["image_nll"] + losses["reward_nll"]
                                + cfg.alignment_loss_weight * losses["alignment"]
                                + cfg.contact_loss_weight * losses["contact"])
        with torch.no_grad():
            metrics = {
                "model/alignment_accuracy": float(0.5 * ((align > 0).float().mean() + (align_neg < 0).float().mean())),
                "model/contact_accuracy": float(((contact > 0).float() == labels).float().mean()),
            }
        return losses, metrics, feature

    def _latent_windows(self, batch: dict, features: torch.Tensor | None) -> dict[str, torch.Tensor]:
        """Every window of S+1 frames of the batch's sequences: features and S actions, the posterior latents at
        the last two steps, reward and done of the last transition."""
        cfg, s = self.config, self.config.seq_len
        if features is None:
            with torch.set_grad_enabled(cfg.critic_grad_to_encoder):
                features = self.encode(batch[C.IMAGES], batch[C.WRENCH], batch[C.WRENCH_HISTORY])
        elif features.shape != (*batch[C.IMAGES].shape[:2], cfg.feature_dim):
            raise ValueError(f"features has shape {tuple(features.shape)}, expected "
                             f"{(*batch[C.IMAGES].shape[:2], cfg.feature_dim)}")
        feats = windows(features, s + 1)  # (N, S+1, D)
        acts = windows(batch[C.ACTIONS], s)  # (N, S, A)
        reward, done = windows(batch[C.REWARDS], s)[:, -1], windows(batch[C.DONES], s)[:, -1]  # the last transition
        is_demo = batch.get(C.IS_DEMO)
        if is_demo is not None:  # (N,): each sequence's windows follow one another, as ``windows`` cuts them
            is_demo = is_demo.repeat_interleave(feats.shape[0] // is_demo.shape[0])
        if C.WINDOW_VALID in batch:  # only the windows that end on a transition enter the losses
            keep = batch[C.WINDOW_VALID].flatten()
            feats, acts, reward, done = feats[keep], acts[keep], reward[keep], done[keep]
            is_demo = None if is_demo is None else is_demo[keep]
        # With critic_grad_to_encoder the TD loss reaches the encoder through the posterior, but the posterior's own
        # weights belong to the model loss: frozen here so that no stray gradient lands on them.
        with torch.set_grad_enabled(cfg.critic_grad_to_encoder), frozen(self.latent):
            _, _, z1, z2 = self.latent.posterior(feats, acts)
        z = torch.cat([z1, z2], dim=-1)
        return {
            "is_demo": is_demo,  # (N,) which windows are demonstrations
            "feats": feats.detach(),  # the actor never trains the encoder
            "acts": acts,
            "z_now": z[:, -2] if cfg.critic_grad_to_encoder else z[:, -2].detach(),
            "z_next": z[:, -1].detach(),
            "reward": reward,  # (N, 1): the last transition of each window
            "done": done,
        }

    def _critic_loss(self, x: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Twin-critic TD loss against the soft target from the target critics at the next latent."""
        feats, acts = x["feats"], x["acts"]
        with torch.no_grad():
            next_action, next_log_pi = self.actor.sample(feats[:, 1:], acts[:, 1:])
            next_q = torch.min(*self.critic_target(x["z_next"], next_action)) - self.alpha * next_log_pi
            target_q = x["reward"] + (1.0 - x["done"]) * self.config.gamma * next_q
        q1, q2 = self.critic(x["z_now"], acts[:, -1])
        return (q1 - target_q).pow(2).mean() + (q2 - target_q).pow(2).mean(), q1

    def bc_weight_now(self) -> float:
        """The behaviour-cloning weight at this update: ``bc_weight``, fading linearly to 0 over
        ``bc_fade_updates`` actor-critic updates."""
        cfg = self.config
        if cfg.bc_fade_updates == 0:
            return cfg.bc_weight
        return cfg.bc_weight * max(0.0, 1.0 - int(self.num_updates) / cfg.bc_fade_updates)

    def _actor_and_alpha_losses(self, x: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Actor loss E[alpha log pi - min Q], plus on demo windows the faded behaviour-cloning term; the
        temperature loss; log pi; the BC term (0 without demos)."""
        state, previous = x["feats"][:, :-1], x["acts"][:, :-1]
        pi_action, log_pi = self.actor.sample(state, previous)
        with frozen(self.critic):  # the actor is scored by the critics, it does not train them
            q_pi = torch.min(*self.critic(x["z_now"].detach(), pi_action))
        actor_loss = (self.alpha.detach() * log_pi - q_pi).mean()
        bc = torch.zeros((), device=self.device)
        weight = self.bc_weight_now()
        if x["is_demo"] is not None and weight > 0 and bool(x["is_demo"].any()):
            demo = x["is_demo"]
            # the demonstrated action's negative log-likelihood under the policy (it fits the mean and narrows the
            # spread, so that exploring stays near the demonstrations), scaled as TD3+BC's term by mean|Q| (at
            # least 1, so that it counts while the critics are still near 0)
            bc = -self.actor.log_prob(state[demo], previous[demo], x["acts"][demo, -1]).mean()
            actor_loss = actor_loss + weight * q_pi.detach().abs().mean().clamp(min=1.0) * bc
        alpha_loss = -(self.log_alpha * (log_pi.detach() + self.target_entropy)).mean()
        return actor_loss, alpha_loss, log_pi, bc

    # --- the steps --------------------------------------------------------------------------------------------
    def update(self, replay: SequenceReplay, generator: torch.Generator | None = None,
               demos: SequenceReplay | None = None) -> dict[str, float]:
        """One model step, then one actor-critic step, on batches sampled from ``replay`` (and ``demos``, see
        ``sample``) as the config says (``ac_windows_per_sequence``, ``ac_windows_from_model_batch``)."""
        cfg, w = self.config, self.config.ac_windows_per_sequence
        if not cfg.samples_one_batch:  # a model batch, then an actor-critic batch of its own
            metrics = self.update_model(self.sample(replay, cfg.model_batch_size, generator, demos=demos))
            ac_batch = self.sample(replay, cfg.ac_batch_size // w, generator, demos=demos, windows=w)
            return {**metrics, **self.update_actor_critic(ac_batch)}
        for _ in range(100):  # the alignment negatives need two model windows (nearly always there are more)
            batch = self.prepare_batch(self.sample(replay, cfg.model_batch_size, generator, demos=demos, windows=w))
            model_batch, in_model = model_windows(batch, cfg.seq_len)
            if model_batch[C.IMAGES].shape[0] >= 2:
                break
        else:
            raise RuntimeError("SLAC.update: 100 batches in a row held fewer than 2 valid model windows")
        # the actor-critic step reads every frame's features as the encoder gives them before the model step: the
        # model pass's for the model windows' frames, one no-grad pass for the rest. With critic_grad_to_encoder
        # the critic needs features with gradient and encodes the frames itself, after the model step.
        reuse = not cfg.critic_grad_to_encoder
        if reuse:
            with torch.no_grad():  # the encoder is per frame: the other frames go through as one flat batch
                rest = self.encode(*(batch[key][~in_model].unsqueeze(1) for key in C.FRAME_KEYS))[:, 0]
        metrics, model_features = self._model_step(model_batch)
        features = None
        if reuse:
            features = rest.new_empty((*in_model.shape, rest.shape[-1]))
            features[in_model] = model_features.flatten(0, 1)
            features[~in_model] = rest
        return {**metrics, **self._actor_critic_step(batch, features)}

    def update_model(self, batch: dict) -> dict[str, float]:
        """One step of encoder + latent model on windows of S+1 frames (further frames are ignored)."""
        return self._model_step(self.prepare_batch(batch))[0]

    def update_actor_critic(self, batch: dict, features: torch.Tensor | None = None) -> dict[str, float]:
        """SAC on the latent. ``batch`` holds sequences of T >= S+1 frames; each is cut into its T-S windows of
        S+1 frames (T = S+1: one window per sequence). ``features`` (B, T, D): encoder features of the batch's
        frames computed beforehand (then the encoder is not run)."""
        return self._actor_critic_step(self.prepare_batch(batch), features)

    def _model_step(self, batch: dict) -> tuple[dict[str, float], torch.Tensor]:
        """The model step on a prepared batch -> its metrics and the (detached) features of its first S+1 frames."""
        losses, metrics, features = self.model_losses(batch)
        check_finite(losses, int(self.num_updates))
        self._step("model", losses["model_loss"])
        return {**{f"model/{k}": float(v.detach()) for k, v in losses.items()}, **metrics}, features.detach()

    def _actor_critic_step(self, batch: dict, features: torch.Tensor | None = None) -> dict[str, float]:
        x = self._latent_windows(batch, features)
        step = int(self.num_updates)
        critic_loss, q1 = self._critic_loss(x)
        check_finite({"critic_loss": critic_loss}, step)
        self._step("critic", critic_loss)
        # actor and temperature, against the just-updated critics
        actor_loss, alpha_loss, log_pi, bc = self._actor_and_alpha_losses(x)
        check_finite({"actor_loss": actor_loss, "alpha_loss": alpha_loss}, step)
        self._step("actor", actor_loss)
        self._step("alpha", alpha_loss)
        self.soft_update_targets()
        self.num_updates += 1
        values = {"critic_loss": critic_loss, "actor_loss": actor_loss, "alpha_loss": alpha_loss, "alpha": self.alpha,
                  "q": q1.mean(), "entropy": -log_pi.mean(), "reward": x["reward"].mean(), "bc": bc,
                  # the share of the critic's targets that end an episode (a success, or a task's failure)
                  "terminal_fraction": x["done"].mean()}
        return {f"ac/{k}": float(v.detach()) for k, v in values.items()}

    @torch.no_grad()
    def soft_update_targets(self) -> None:
        """Polyak: target += tau * (online - target)."""
        target, online = list(self.critic_target.parameters()), list(self.critic.parameters())
        torch._foreach_lerp_(target, online, self.config.tau)

    def _step(self, name: str, loss: torch.Tensor) -> None:
        """Backward ``loss`` and step the optimizer ``name``. Its parameters' gradients are reset before and after:
        a step leaves none behind for the next one (the LeRobot policy's model step follows an actor-critic step
        whose critic gradient, with ``critic_grad_to_encoder``, also lands on the encoder)."""
        optimizer = self.optimizers[name]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)

    # --- acting ------------------------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, history: ObservationHistory, deterministic: bool = False) -> np.ndarray:
        """An action in [-1, 1]^A from the last S frames and S-1 actions."""
        return self.act_batch([history], deterministic)[0]

    @torch.no_grad()
    def start_value(self, history: ObservationHistory, action: np.ndarray) -> float:
        """min Q(z, a) of the critics at the latent the posterior filters from ``history`` (its last frame's),
        for ``action``: right after a reset, the discounted return the critics expect the episode to bring, to
        set beside the one received (an overestimating or collapsed critic shows there first)."""
        x = {k: torch.from_numpy(v[None]).to(self.device) for k, v in history.arrays().items()}
        features = self.encode(x[C.IMAGES], x[C.WRENCH], x[C.WRENCH_HISTORY])
        _, _, z1, z2 = self.latent.posterior(features, x[C.ACTIONS])
        z = torch.cat([z1, z2], dim=-1)[:, -1]
        a = torch.as_tensor(np.asarray(action, dtype=np.float32)[None], device=self.device)
        return float(torch.min(*self.critic(z, a)))

    @torch.no_grad()
    def act_batch(self, histories: list[ObservationHistory], deterministic: bool = False) -> np.ndarray:
        """(B, A) actions, one per history (e.g. per vectorized env), from one encoder and actor pass."""
        if not histories:
            raise ValueError("act_batch needs at least one history")
        per_history = [h.arrays() for h in histories]
        x = {k: torch.from_numpy(np.stack([a[k] for a in per_history])).to(self.device) for k in per_history[0]}
        if x[C.IMAGES].shape[1] != self.config.seq_len or x[C.ACTIONS].shape[-1] != self.action_dim:
            raise ValueError(f"history holds {x[C.IMAGES].shape[1]} frames / action dim {x[C.ACTIONS].shape[-1]}, "
                             f"expected seq_len={self.config.seq_len} / {self.action_dim}")
        features = self.encode(x[C.IMAGES], x[C.WRENCH], x[C.WRENCH_HISTORY])
        if deterministic:
            action = self.actor.act(features, x[C.ACTIONS])
        else:
            action = self.actor.sample(features, x[C.ACTIONS])[0]
        return action.cpu().numpy()
