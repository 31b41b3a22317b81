"""SLAC with demonstrations: batches mix demo and online sequences at the configured share, the behaviour-cloning
term reaches only the actor, pulls the actor's action towards the demonstrated one and fades out."""

import numpy as np
import pytest
import torch

from vt_slac import SLAC, constants as C
from vt_slac.synthetic import random_batch, random_replay, tiny_config

A, K = 2, 5

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _demo_replay(config, value: float, episodes: int = 6, steps: int = 12):
    """A replay whose every action is ``value`` on each axis (so demo rows are recognisable)."""
    replay = random_replay(config, A, K, episodes=episodes, steps=steps, seed=1)
    replay.actions[:] = value
    return replay


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75])
def test_batches_mix_demo_and_online_sequences_at_the_configured_share(fraction):
    config = tiny_config(model_batch_size=8, ac_batch_size=16, demo_fraction=fraction)
    slac = SLAC(config, A, K)
    online = random_replay(config, A, K, episodes=6, steps=12)
    online.actions[:] = -0.5
    demos = _demo_replay(config, 0.5)
    batch = slac.sample(online, 8, torch.Generator().manual_seed(0), demos=demos, windows=2)
    from_demos = (batch[C.ACTIONS][:, :, 0] == 0.5).all(1)
    assert torch.equal(from_demos, batch[C.IS_DEMO])
    assert int(from_demos.sum()) == round(fraction * 8)
    assert batch[C.IMAGES].shape[:2] == (8, config.seq_len + 2)


def test_update_with_demos_draws_from_both_and_reports_the_bc_term():
    config = tiny_config()
    slac = SLAC(config, A, K)
    online, demos = random_replay(config, A, K, episodes=4, steps=10), _demo_replay(config, 0.3)
    metrics = slac.update(online, demos=demos)
    assert metrics["ac/bc"] > 0 and np.isfinite(list(metrics.values())).all()
    assert slac.update(online)["ac/bc"] == 0.0  # no demos, no term


def test_bc_gradient_reaches_only_the_actor():
    config = tiny_config(bc_weight=1.0)
    slac = SLAC(config, A, K)
    batch = random_batch(config, 4, A, K, generator=torch.Generator().manual_seed(0))
    batch[C.IS_DEMO] = torch.tensor([True, True, False, False])
    x = slac._latent_windows(slac.prepare_batch(batch), None)
    _, _, _, bc = slac._actor_and_alpha_losses(x)
    slac.zero_grad(set_to_none=True)
    bc.backward()
    reached = {name.split(".")[0] for name, p in slac.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert reached == {"actor"}


def _demo_action_error_after(updates: int, **overrides) -> float:
    config = tiny_config(lr_actor=3e-3, **overrides)
    torch.manual_seed(0)
    slac = SLAC(config, A, K, precision="fp32")
    online, demos = random_replay(config, A, K, episodes=4, steps=10), _demo_replay(config, 0.6)
    for _ in range(updates):
        slac.update(online, demos=demos, generator=torch.Generator().manual_seed(len(demos) + _))
    probe, s = demos.sample(8, torch.Generator().manual_seed(5)), config.seq_len
    with torch.no_grad():
        features = slac.encode(probe[C.IMAGES][:, :s], probe[C.WRENCH][:, :s], probe[C.WRENCH_HISTORY][:, :s])
        return float((slac.actor.act(features, probe[C.ACTIONS][:, : s - 1]) - 0.6).abs().mean())


def test_bc_pulls_the_actor_to_the_demonstrated_action():
    with_bc, without = _demo_action_error_after(60, bc_weight=1.0), _demo_action_error_after(60, bc_weight=0.0)
    assert with_bc < 0.5 * without


def test_bc_weight_fades_linearly_to_zero():
    slac = SLAC(tiny_config(bc_weight=0.4, bc_fade_updates=100), A, K)
    assert slac.bc_weight_now() == pytest.approx(0.4)
    slac.num_updates.fill_(25)
    assert slac.bc_weight_now() == pytest.approx(0.3)
    slac.num_updates.fill_(150)
    assert slac.bc_weight_now() == 0.0
    assert SLAC(tiny_config(bc_weight=0.4), A, K).bc_weight_now() == 0.4  # bc_fade_updates=0: no fade


def test_demo_settings_are_checked():
    with pytest.raises(ValueError, match="demo_fraction"):
        tiny_config(demo_fraction=1.0)
    with pytest.raises(ValueError, match="bc_weight"):
        tiny_config(bc_weight=-1.0)
    with pytest.raises(ValueError, match="bc_fade_updates"):
        tiny_config(bc_fade_updates=-5)


def test_log_prob_of_a_sampled_action_is_the_samples_own():
    from vt_slac.actor_critic import Actor

    torch.manual_seed(0)
    actor = Actor(3, 8, A, 16)
    features, actions = torch.randn(64, 3, 8), torch.rand(64, 2, A) * 2 - 1
    action, log_prob = actor.sample(features, actions)
    inside = (action.abs() < 0.999).all(-1)  # where the clip of the given action does not bite
    torch.testing.assert_close(actor.log_prob(features, actions, action)[inside], log_prob[inside], rtol=1e-3,
                               atol=1e-3)
