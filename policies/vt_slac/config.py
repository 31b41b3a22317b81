"""Every SLAC hyperparameter and algorithm option in one dataclass, with the defaults of the paper / the VTT
authors' SLAC code. How fast it runs is not configured here: the encoders' numeric precision is a run-time choice
of ``SLAC`` (``precision``), and the rest is chosen by device."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

# The fields that define the networks and what they compute from an observation: a trained policy fixes them
# (its weights only fit these values). The others say how it trains.
MODEL_FIELDS = (
    "encoder", "image_size", "seq_len", "feature_dim", "z1_dim", "z2_dim", "latent_hidden_dim", "decoder_std",
    "decoder_channels", "contact_threshold", "force_normalization", "conv_channels", "image_feature_dim",
    "lstm_hidden_dim", "tactile_feature_dim", "vtt_patch_size", "vtt_width", "vtt_depth", "vtt_heads",
    "vtt_mlp_ratio", "ac_hidden_dim",
)


@dataclass
class SlacConfig:
    # --- which encoder and the observation sizes -------------------------------------------------------------
    encoder: str = "fusion"  # a name of the encoder registry (vt_slac.encoders.REGISTRY)
    image_size: int = 84  # H = W of the camera image
    seq_len: int = 8  # S: the actor sees S frames and S - 1 actions; the model trains on S + 1 frames
    feature_dim: int = 288  # D: encoder output per frame, the latent model's observation

    # --- latent model (Lee et al. 2019) ---------------------------------------------------------------------
    z1_dim: int = 32  # the lower latent layer, the one the posterior filters from the features
    z2_dim: int = 256  # the upper (recurrent) latent layer
    latent_hidden_dim: int = 256  # width of the 2-hidden-layer MLPs of the priors, posteriors and reward model
    decoder_std: float = math.sqrt(0.1)  # fixed std of the Gaussian image decoder
    # channels of the transposed-conv image decoder, from the first (smallest) map to the last before RGB;
    # len(decoder_channels) upsamplings by 2 reach image_size (84: 6 -> 11 -> 21 -> 42 -> 84). Narrower than the
    # VTT authors' (256, 128, 64, 32): 288 frames are decoded per update (docs/policies.md, "SLAC").
    decoder_channels: tuple[int, ...] = (64, 32, 16, 8)
    kl_weight: float = 1.0  # weight of KL(posterior z1 || prior z1) in the model loss

    # --- visuo-tactile auxiliary losses ------------------------------------------------------------------
    alignment_loss_weight: float = 1.0  # weight of the image/tactile alignment BCE in the model loss
    contact_loss_weight: float = 1.0  # weight of the contact BCE in the model loss
    contact_threshold: float = 15.0  # N: the contact label is |F| > threshold
    force_normalization: float = 50.0  # N: encoders see wrench / force_normalization (as the original)
    # sequences of the model batch whose tactile stream is swapped with another sequence's for the alignment
    # negatives; None = all of them. Separable encoders (fusion, concat, poe) reuse the image features, so
    # negatives cost them little; VTT must run the transformer again on every negative frame.
    alignment_negatives: int | None = None

    # --- encoder architectures (see encoders/*.py) --------------------------------------------------------
    conv_channels: tuple[int, ...] = (16, 32, 64, 128)  # 6x6 stride-2 convs of fusion / concat / poe
    image_feature_dim: int = 256  # image-stream width of fusion / concat / poe / fusion_seed
    lstm_hidden_dim: int = 32  # fusion's LSTM over the K physics-rate wrench samples
    tactile_feature_dim: int = 32  # concat / poe tactile branch
    vtt_patch_size: int = 14  # VTT: pixels per side of an image patch (token)
    vtt_width: int = 384  # VTT: token width
    vtt_depth: int = 6  # VTT: transformer blocks
    vtt_heads: int = 8  # VTT: attention heads
    vtt_mlp_ratio: float = 4.0  # VTT: MLP hidden width / token width

    # --- actor-critic (SAC on the latent) ----------------------------------------------------------------
    ac_hidden_dim: int = 256  # width of the actor's and the critics' 2-hidden-layer MLPs
    gamma: float = 0.99  # discount
    tau: float = 0.005  # Polyak rate of the target critics
    target_entropy: float | None = None  # None: -|A|
    initial_alpha: float = 1.0  # the entropy temperature's start (it is learned)
    # False (the original SLAC): the encoder is trained by the model loss only, the critic sees detached
    # latents. True (as the VTT paper describes): the critic's TD loss is backpropagated through the latent
    # posterior into the encoder as well.
    critic_grad_to_encoder: bool = False

    # --- optimisation ------------------------------------------------------------------------------------
    model_batch_size: int = 32  # windows (sequences) of the model step
    ac_batch_size: int = 256  # windows of S + 1 frames of the actor-critic step
    lr_model: float = 1e-4  # Adam, encoder + latent model
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    lr_alpha: float = 3e-4  # Adam on log(alpha)

    # --- sampling of the actor-critic batch -----------------------------------------------------------------
    # The actor-critic batch of ac_batch_size windows of S + 1 frames is cut from ac_batch_size //
    # ac_windows_per_sequence sampled sequences of S + ac_windows_per_sequence frames: each sequence gives its
    # ac_windows_per_sequence overlapping windows, and every distinct frame is encoded once. Windows that run into
    # an episode's padding are masked (``SequenceReplay.sample_sequences``), so every stored transition is as likely
    # a critic target as with independent windows. 1 = ac_batch_size independent windows (the original SLAC).
    # Windows of one sequence are correlated, so this changes the sampling, not only the cost.
    ac_windows_per_sequence: int = 8
    # True: one sampled batch feeds both steps of an update. The model step trains on one uniformly drawn window
    # of S + 1 frames of each of the model_batch_size sequences (where that window ends on a transition: each
    # transition is then as likely to end a model window as in the original's model batch); the actor-critic step
    # takes all valid windows of the same sequences, with the features the encoder gave them before the model step
    # (no second encoding). False: the actor-critic batch is sampled on its own after the model step (the
    # original SLAC). Needs ac_batch_size == model_batch_size * ac_windows_per_sequence when
    # ac_windows_per_sequence > 1.
    ac_windows_from_model_batch: bool = True

    # --- demonstrations (not in the paper: SLAC learned from its own experience only) -------------------------
    # With a demo replay (``SLAC.update(replay, demos=...)``), this share of every model and actor-critic batch
    # is drawn from the demonstrations and the rest from the online replay (half and half, as RLPD).
    demo_fraction: float = 0.5
    # Behaviour cloning on the demo windows of the actor-critic batch: the actor loss gains
    # bc_weight * max(mean|Q|, 1) * (-log pi(demo action)) (TD3+BC's scaling: mean|Q| makes the weight independent
    # of the reward scale, 0.4 = TD3+BC's alpha of 2.5). The weight fades linearly to 0 over the first
    # bc_fade_updates actor-critic updates (0: it never fades). No demos, no term.
    bc_weight: float = 0.4
    bc_fade_updates: int = 0

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> None:
            raise ValueError(f"SlacConfig.{name}={getattr(self, name)!r} is invalid: expected {expected}")

        from vt_slac.encoders import REGISTRY  # the registry imports this module: read it when validating

        if self.encoder not in REGISTRY:
            fail("encoder", f"one of {', '.join(REGISTRY)}")
        for name in (
            "image_size", "seq_len", "feature_dim", "z1_dim", "z2_dim", "latent_hidden_dim", "image_feature_dim",
            "lstm_hidden_dim", "tactile_feature_dim", "vtt_patch_size", "vtt_width", "vtt_depth", "vtt_heads",
            "ac_hidden_dim", "model_batch_size", "ac_batch_size", "ac_windows_per_sequence",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                fail(name, "a positive int")
        if self.seq_len < 2:
            fail("seq_len", "an int >= 2 (the actor needs the previous action)")
        if self.model_batch_size < 2:
            fail("model_batch_size", "an int >= 2 (alignment negatives come from another sequence)")
        for name in ("decoder_std", "lr_model", "lr_actor", "lr_critic", "lr_alpha", "initial_alpha",
                     "force_normalization", "vtt_mlp_ratio"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                fail(name, "a finite number > 0")
        for name in ("kl_weight", "alignment_loss_weight", "contact_loss_weight", "contact_threshold"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                fail(name, "a finite number >= 0")
        if not (isinstance(self.demo_fraction, (int, float)) and 0.0 < self.demo_fraction < 1.0):
            fail("demo_fraction", "a number in (0, 1)")
        if not (isinstance(self.bc_weight, (int, float)) and math.isfinite(self.bc_weight) and self.bc_weight >= 0):
            fail("bc_weight", "a finite number >= 0")
        if isinstance(self.bc_fade_updates, bool) or not isinstance(self.bc_fade_updates, int) or self.bc_fade_updates < 0:
            fail("bc_fade_updates", "an int >= 0 (0: no fade)")
        if not 0.0 <= self.gamma <= 1.0:
            fail("gamma", "a number in [0, 1]")
        if not 0.0 < self.tau <= 1.0:
            fail("tau", "a number in (0, 1]")
        if self.target_entropy is not None and not math.isfinite(self.target_entropy):
            fail("target_entropy", "None (= -|A|) or a finite number")
        self.conv_channels = tuple(int(c) for c in self.conv_channels)
        self.decoder_channels = tuple(int(c) for c in self.decoder_channels)
        if not self.conv_channels or min(self.conv_channels) < 1:
            fail("conv_channels", "a non-empty tuple of positive ints")
        if not self.decoder_channels or min(self.decoder_channels) < 1:
            fail("decoder_channels", "a non-empty tuple of positive ints")
        min_size = 2 ** (len(self.conv_channels) + 1)
        if self.image_size < min_size:
            fail("image_size", f">= {min_size} for {len(self.conv_channels)} stride-2 convs")
        if self.encoder == "vtt":
            if self.image_size % self.vtt_patch_size:
                fail("image_size", f"a multiple of vtt_patch_size={self.vtt_patch_size} for the vtt encoder "
                                   f"(e.g. 84 or 56 with 14, 64 with vtt_patch_size=16)")
            if self.vtt_width % self.vtt_heads:
                fail("vtt_width", f"a multiple of vtt_heads={self.vtt_heads}")
        if self.alignment_negatives is not None and not 1 <= self.alignment_negatives <= self.model_batch_size:
            fail("alignment_negatives", f"None (all) or an int in [1, model_batch_size={self.model_batch_size}]")
        if self.ac_batch_size % self.ac_windows_per_sequence:
            fail("ac_batch_size", f"a multiple of ac_windows_per_sequence={self.ac_windows_per_sequence}")
        if self.ac_windows_from_model_batch and self.ac_windows_per_sequence > 1:
            if self.ac_batch_size != self.model_batch_size * self.ac_windows_per_sequence:
                fail("ac_windows_from_model_batch", (
                    f"False, or ac_batch_size ({self.ac_batch_size}) == model_batch_size ({self.model_batch_size})"
                    f" * ac_windows_per_sequence ({self.ac_windows_per_sequence})"))

    @property
    def samples_one_batch(self) -> bool:
        """True when one sampled batch feeds both the model and the actor-critic step (see
        ``ac_windows_from_model_batch``)."""
        return self.ac_windows_from_model_batch and self.ac_windows_per_sequence > 1

    @property
    def replay_start_padding(self) -> int:
        """Zero frames the replay writes before each episode's reset frame (``SequenceReplay.start_padding``):
        S + ac_windows_per_sequence - 2, so that the first transition of an episode can end every window of a
        sampled sequence (S - 1 with independent windows: as many as pad the actor's input at an episode's first
        step, and no window holds more of them than that)."""
        return self.seq_len + self.ac_windows_per_sequence - 2

    def original_sampling(self) -> "SlacConfig":
        """The same hyperparameters with the original SLAC's sampling: independent actor-critic windows, sampled
        apart from the model batch."""
        return SlacConfig(**{**self.to_dict(), "ac_windows_per_sequence": 1, "ac_windows_from_model_batch": False})

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "SlacConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown SlacConfig fields {unknown}; valid fields: {sorted(known)}")
        return cls(**values)


__all__ = ["MODEL_FIELDS", "SlacConfig"]
