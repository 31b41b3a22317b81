"""SLAC: which parameters each loss reaches, bad input, NaN losses, acting and the observation history."""

import copy

import numpy as np
import pytest
import torch

from vt_slac import ENCODERS, SLAC, ObservationHistory, constants as C, validate_batch
from vt_slac.synthetic import random_batch, random_replay, tiny_config

A, K = 2, 5


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _slac(**overrides):
    torch.manual_seed(0)
    return SLAC(tiny_config(**overrides), A, K)


def _record_steps(slac):
    """Wrap SLAC._step: clear every gradient, backward, remember which parameters got a gradient, then step."""
    reached = {}
    original = slac._step

    def step(name, loss):
        for p in slac.parameters():
            p.grad = None
        loss.backward(retain_graph=True)
        reached[name] = {n for n, p in slac.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
        original(name, loss)

    slac._step = step
    return reached


def _prefixes(names):
    return {n.split(".")[0] for n in names}


@pytest.mark.parametrize("encoder", ENCODERS)
def test_each_loss_reaches_exactly_its_parameters(encoder):
    slac = _slac(encoder=encoder)
    reached = _record_steps(slac)
    batch = random_batch(slac.config, 4, A, K, frames=slac.config.seq_len + 2, generator=torch.Generator().manual_seed(0))
    slac.update_model(batch)
    slac.update_actor_critic(batch)
    assert _prefixes(reached["model"]) == {"encoder", "latent"}
    assert _prefixes(reached["critic"]) == {"critic"}  # not the actor, not the encoder (original SLAC)
    assert _prefixes(reached["actor"]) <= {"actor", "critic"}  # q(z, pi(x)) flows through the critics' weights...
    assert "actor" in _prefixes(reached["actor"])
    assert _prefixes(reached["alpha"]) == {"log_alpha"}
    # the encoder's image stream and the latent decoder are trained by the model loss
    assert any(n.startswith("latent.decoder") for n in reached["model"])
    assert any(n.startswith("latent.z1_posterior") for n in reached["model"])


def test_actor_step_does_not_move_the_critics_and_critic_step_does_not_move_the_actor():
    slac = _slac()
    batch = random_batch(slac.config, 4, A, K, generator=torch.Generator().manual_seed(0))
    snapshots = {}
    original = slac._step

    def step(name, loss):
        before = copy.deepcopy(slac.state_dict())
        original(name, loss)
        snapshots[name] = (before, copy.deepcopy(slac.state_dict()))

    slac._step = step
    slac.update_actor_critic(batch)

    def moved(name):
        before, after = snapshots[name]
        return {k.split(".")[0] for k in before if not torch.equal(before[k], after[k])}

    assert moved("critic") == {"critic"}
    assert moved("actor") == {"actor"}
    assert moved("alpha") == {"log_alpha"}


def test_critic_gradient_reaches_the_encoder_when_configured():
    slac = _slac(critic_grad_to_encoder=True)
    reached = _record_steps(slac)
    slac.update_actor_critic(random_batch(slac.config, 4, A, K, generator=torch.Generator().manual_seed(0)))
    assert {"critic", "encoder"} <= _prefixes(reached["critic"])
    assert "actor" not in _prefixes(reached["critic"])
    encoder_params = {id(p) for p in slac.encoder.parameters()}
    assert encoder_params <= {id(p) for g in slac.optimizers["critic"].param_groups for p in g["params"]}


def test_polyak_moves_targets_by_tau():
    slac = _slac(tau=0.25)
    target_before = copy.deepcopy(slac.critic_target.state_dict())
    slac.update_actor_critic(random_batch(slac.config, 4, A, K, generator=torch.Generator().manual_seed(0)))
    online = slac.critic.state_dict()
    for key, old in target_before.items():
        torch.testing.assert_close(slac.critic_target.state_dict()[key], old + 0.25 * (online[key] - old))


def test_update_reports_finite_metrics_and_counts():
    slac = _slac()
    replay = random_replay(slac.config, A, K, episodes=3, steps=20)
    metrics = slac.update(replay)
    assert {"model/kl", "model/image_nll", "model/reward_nll", "model/alignment", "model/contact",
            "ac/critic_loss", "ac/actor_loss", "ac/alpha_loss"} <= set(metrics)
    assert all(np.isfinite(v) for v in metrics.values())
    assert int(slac.num_updates) == 1


# --- bad input -------------------------------------------------------------------------------------------
def _bad(key, value):
    config = tiny_config()
    batch = random_batch(config, 2, A, K)
    batch[key] = value(batch[key])
    return config, batch


@pytest.mark.parametrize("key, corrupt, error, message", [
    (C.IMAGES, lambda x: x.float(), TypeError, r"batch\['images'\] has dtype torch.float32, expected torch.uint8"),
    (C.IMAGES, lambda x: x[..., :16, :16], ValueError, r"batch\['images'\] has shape .*expected \(B, T, 3, 32, 32\)"),
    (C.WRENCH, lambda x: x[..., :3], ValueError, r"batch\['wrench'\] has shape \(2, 5, 3\), expected \(2, 5, 6\)"),
    (C.WRENCH, lambda x: x.index_fill(1, torch.tensor([2]), float("nan")), ValueError, r"batch\['wrench'\].*NaN"),
    (C.WRENCH_HISTORY, lambda x: x.index_fill(2, torch.tensor([0]), float("inf")), ValueError,
     r"batch\['wrench_history'\] \(2, 5, 5, 6\) contains NaN or inf"),
    (C.WRENCH_HISTORY, lambda x: x[:, :, :3], ValueError, r"expected \(2, 5, 5, 6\)"),
    (C.ACTIONS, lambda x: x[..., :1], ValueError, r"batch\['actions'\] has shape \(2, 4, 1\), expected \(2, 4, 2\)"),
    (C.REWARDS, lambda x: x.double(), TypeError, r"batch\['rewards'\] has dtype torch.float64"),
    (C.IMAGES, lambda x: x.numpy(), TypeError, r"batch\['images'\] is a ndarray"),
])
def test_bad_batches_raise_clear_errors(key, corrupt, error, message):
    config, batch = _bad(key, corrupt)
    with pytest.raises(error, match=message):
        validate_batch(batch, config.image_size, A, K, config.seq_len + 1)
    slac = _slac()
    with pytest.raises(error, match=message):
        slac.update_model(batch)


def test_missing_key_and_short_windows():
    config = tiny_config()
    batch = random_batch(config, 2, A, K)
    del batch[C.DONES]
    with pytest.raises(KeyError, match="missing \\['dones'\\]"):
        validate_batch(batch, config.image_size, A, K, config.seq_len + 1)
    short = random_batch(config, 2, A, K, frames=config.seq_len)
    with pytest.raises(ValueError, match="at least seq_len \\+ 1 = 5"):
        validate_batch(short, config.image_size, A, K, config.seq_len + 1)


def test_nan_model_loss_stops_before_any_weight_changes():
    slac = _slac()
    with torch.no_grad():
        slac.latent.decoder.net[-1].bias.fill_(float("nan"))
    before = copy.deepcopy(slac.state_dict())
    with pytest.raises(FloatingPointError, match=r"SLAC update 0: loss image_nll, model_loss is not finite"):
        slac.update_model(random_batch(slac.config, 2, A, K))
    after = slac.state_dict()
    assert all(torch.equal(before[k], after[k]) or torch.isnan(before[k]).any() for k in before)


def test_nan_critic_loss_stops_before_any_weight_changes():
    slac = _slac()
    with torch.no_grad():
        slac.critic.q1[-1].bias.fill_(float("inf"))
    before = copy.deepcopy(slac.state_dict())
    with pytest.raises(FloatingPointError, match="loss critic_loss is not finite"):
        slac.update_actor_critic(random_batch(slac.config, 2, A, K))
    after = slac.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)


# --- acting ----------------------------------------------------------------------------------------------
def _obs(rng, size):
    return {"pixels": rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
            "wrench": rng.normal(size=6).astype(np.float32), "wrench_history": rng.normal(size=(K, 6)).astype(np.float32),
            "agent_pos": np.zeros(4, np.float32)}


def test_observation_history_zero_pads_and_shifts():
    history = ObservationHistory(seq_len=3, action_dim=A)
    rng = np.random.default_rng(0)
    first, second = _obs(rng, 8), _obs(rng, 8)
    history.reset(first)
    assert not history.images[:2].any() and np.array_equal(history.images[2], first["pixels"].transpose(2, 0, 1))
    assert not history.actions.any() and history.actions.shape == (2, A)
    history.append(np.array([0.5, -0.5], np.float32), second)
    assert np.array_equal(history.images[1], first["pixels"].transpose(2, 0, 1))
    assert np.array_equal(history.images[2], second["pixels"].transpose(2, 0, 1))
    assert np.array_equal(history.wrench_history[2], second["wrench_history"])
    assert history.actions[-1].tolist() == [0.5, -0.5] and not history.actions[0].any()
    tensors = history.tensors()
    assert tensors[C.IMAGES].shape == (1, 3, 3, 8, 8) and tensors[C.ACTIONS].shape == (1, 2, A)


def test_act_returns_bounded_actions_and_is_deterministic_when_asked():
    slac = _slac()
    history = ObservationHistory(slac.config.seq_len, A)
    history.reset(_obs(np.random.default_rng(1), slac.config.image_size))
    a1, a2 = slac.act(history, deterministic=True), slac.act(history, deterministic=True)
    assert a1.shape == (A,) and a1.dtype == np.float32 and np.array_equal(a1, a2)
    samples = np.stack([slac.act(history, deterministic=False) for _ in range(20)])
    assert np.all(np.abs(samples) <= 1.0) and samples.std(0).min() > 0


def test_state_dict_holds_each_parameter_once():
    slac = _slac()
    keys = set(slac.state_dict())
    assert all(k.split(".")[0] in {"encoder", "latent", "actor", "critic", "critic_target", "log_alpha", "num_updates"}
               for k in keys)
    assert len(keys) == len(list(slac.parameters())) + 1  # + the num_updates buffer


# another valid value of every SlacConfig field, on top of tiny_config (ac batch sampled on its own, so that the
# batch sizes are free)
OTHER_VALUES = {
    "encoder": "concat", "image_size": 48, "seq_len": 3, "feature_dim": 24, "z1_dim": 6, "z2_dim": 12,
    "latent_hidden_dim": 24, "decoder_std": 0.5, "decoder_channels": (8, 8, 4), "kl_weight": 0.5,
    "alignment_loss_weight": 0.5, "contact_loss_weight": 0.5, "contact_threshold": 5.0, "force_normalization": 10.0,
    "alignment_negatives": 2, "conv_channels": (4, 8, 8), "image_feature_dim": 24, "lstm_hidden_dim": 6,
    "tactile_feature_dim": 6, "vtt_patch_size": 16, "vtt_width": 16, "vtt_depth": 1, "vtt_heads": 2,
    "vtt_mlp_ratio": 2.0, "ac_hidden_dim": 24, "gamma": 0.9, "tau": 0.01, "target_entropy": -1.0,
    "initial_alpha": 0.5, "critic_grad_to_encoder": True, "model_batch_size": 6, "ac_batch_size": 12,
    "lr_model": 1e-3, "lr_actor": 1e-3, "lr_critic": 1e-3, "lr_alpha": 1e-3, "ac_windows_per_sequence": 4,
    "ac_windows_from_model_batch": True, "demo_fraction": 0.25, "bc_weight": 1.0, "bc_fade_updates": 10,
}
# model fields that change what the networks compute but not their weights' shapes: input and output scales, the
# contact label, VTT's split of a token into heads
SAME_SHAPE_MODEL_FIELDS = {"decoder_std", "contact_threshold", "force_normalization", "vtt_heads"}


def _shapes(config) -> dict:
    torch.manual_seed(0)
    return {k: tuple(v.shape) for k, v in SLAC(config, A, K).state_dict().items()}


def test_model_fields_are_exactly_the_fields_a_trained_policy_fixes():
    """Changing a MODEL_FIELDS entry changes the weights' shapes for some encoder (but SAME_SHAPE_MODEL_FIELDS);
    changing any other field never does, so a policy's weights load into a run that shares its model
    fields, whatever the run's training settings."""
    from dataclasses import fields

    from vt_slac.config import MODEL_FIELDS, SlacConfig

    assert set(OTHER_VALUES) == {f.name for f in fields(SlacConfig)}
    base = {"ac_windows_from_model_batch": False, "ac_windows_per_sequence": 1}
    for name, value in OTHER_VALUES.items():
        changed = {}
        for encoder in ("fusion", "vtt", "poe", "concat"):
            before = tiny_config(**base, encoder=encoder)
            extra = {"ac_windows_per_sequence": 2, "ac_batch_size": 8} if name == "ac_windows_from_model_batch" else {}
            after = tiny_config(**{**base, "encoder": encoder, **extra, name: value})
            changed[encoder] = _shapes(before) != _shapes(after)
        if name in MODEL_FIELDS and name not in SAME_SHAPE_MODEL_FIELDS:
            assert any(changed.values()), f"{name} is a model field but changes no weight"
        else:
            assert not any(changed.values()), f"{name} changes the weights of {changed}"
