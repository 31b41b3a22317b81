"""The `vt_slac` LeRobot policy: config flags and round trip, LeRobot's factories, lerobot-train's step equal to the core's
update steps, acting with a per-episode history, save / load. Small networks on synthetic data (no robosuite)."""

import copy
import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

import lerobot_policy_vt_slac  # noqa: F401  (registers vt_slac, as LeRobot's plugin loader does)
from lerobot_policy_vt_slac import OBS_WRENCH, OBS_WRENCH_HISTORY, VTSlacConfig, VTSlacPolicy
from vt_slac import constants as C
from vt_slac.config import SlacConfig

IMAGE_KEY = "observation.images.taskview"
IMAGE, K, A, S = 32, 5, 2, 3
TINY = dict(
    image_size=IMAGE, seq_len=S, feature_dim=16, z1_dim=4, z2_dim=8, latent_hidden_dim=16, decoder_channels=(8, 8),
    conv_channels=(4, 4, 4, 4), image_feature_dim=16, lstm_hidden_dim=4, tactile_feature_dim=4, ac_hidden_dim=16,
    device="cpu",
)


def features(action_dim: int = A, history: int = K) -> dict:
    return dict(
        input_features={
            IMAGE_KEY: PolicyFeature(FeatureType.VISUAL, (3, IMAGE, IMAGE)),
            OBS_WRENCH: PolicyFeature(FeatureType.STATE, (6,)),
            OBS_WRENCH_HISTORY: PolicyFeature(FeatureType.STATE, (history, 6)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (action_dim,))},
    )


def make_policy(**overrides) -> VTSlacPolicy:
    torch.manual_seed(0)
    policy = VTSlacPolicy(VTSlacConfig(**{**TINY, **features(), **overrides}))
    policy.slac.precision = "fp32"  # comparisons with the core at fp32 tolerances
    return policy


def lerobot_batch(b: int = 4, pad_last: bool = False, terminated: bool = False, pad_first: int = 0) -> dict:
    """What lerobot-train's dataloader yields for vt_slac's delta indices (video frames as float in [0, 1]):
    ``pad_last`` marks the last sample's window as running past its episode's end (``terminated``: a terminal
    end), ``pad_first`` its first frames as lying before its episode's start."""
    g = torch.Generator().manual_seed(1)
    batch = {
        IMAGE_KEY: torch.randint(0, 256, (b, S + 1, 3, IMAGE, IMAGE), generator=g).float() / 255,
        OBS_WRENCH: torch.randn(b, S + 1, 6, generator=g) * 20,
        OBS_WRENCH_HISTORY: torch.randn(b, S + 1, K, 6, generator=g) * 20,
        "action": torch.rand(b, S, A, generator=g) * 2 - 1,
        "next.reward": torch.randn(b, S, generator=g),
        "action_is_pad": torch.zeros(b, S, dtype=torch.bool),
        f"{IMAGE_KEY}_is_pad": torch.zeros(b, S + 1, dtype=torch.bool),
    }
    batch["next.terminated"] = torch.zeros(b, 1, dtype=torch.bool)
    if pad_last:
        batch[f"{IMAGE_KEY}_is_pad"][-1, -1] = True
        batch["next.terminated"][-1] = terminated
    if pad_first:
        batch[f"{IMAGE_KEY}_is_pad"][-1, :pad_first] = True
        batch["action_is_pad"][-1, :pad_first] = True
    return batch


def test_slac_fields_are_the_cores_and_flags_parse():
    slac_fields = {f for f in SlacConfig.__dataclass_fields__}
    assert slac_fields <= set(VTSlacConfig.__dataclass_fields__)  # every core hyperparameter, nothing re-listed
    import draccus

    config = draccus.parse(VTSlacConfig, args=["--encoder=poe", "--seq_len=5", "--conv_channels=[8,8,8,8]",
                                               "--lr_actor=0.001", "--device=cpu"])
    assert (config.encoder, config.seq_len, config.conv_channels, config.lr_actor) == ("poe", 5, (8, 8, 8, 8), 0.001)
    assert config.slac_config() == SlacConfig(encoder="poe", seq_len=5, conv_channels=(8, 8, 8, 8), lr_actor=0.001)
    assert config.observation_delta_indices == [-4, -3, -2, -1, 0, 1]  # frames t-S+1 .. t+1 for seq_len 5
    assert config.action_delta_indices == config.reward_delta_indices == [-4, -3, -2, -1, 0]
    assert config.drop_n_last_frames == 0
    with pytest.raises(ValueError, match="encoder"):  # the core's validation runs
        VTSlacConfig(encoder="resnet", device="cpu")


def test_config_json_round_trip(tmp_path):
    config = VTSlacConfig(**{**TINY, **features(), "encoder": "concat", "alignment_negatives": 2})
    config._save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["type"] == "vt_slac" and saved["encoder"] == "concat" and saved["seq_len"] == S
    loaded = PreTrainedConfig.from_pretrained(tmp_path)
    assert isinstance(loaded, VTSlacConfig) and loaded == config


def test_lerobot_factories_find_policy_and_processors():
    assert get_policy_class("vt_slac") is VTSlacPolicy
    policy = make_policy()
    pre, post = make_pre_post_processors(policy.config)
    obs = {IMAGE_KEY: torch.rand(3, IMAGE, IMAGE), OBS_WRENCH: torch.randn(1, 6), OBS_WRENCH_HISTORY: torch.randn(1, K, 6)}
    processed = pre(obs)
    assert processed[IMAGE_KEY].shape == (1, 3, IMAGE, IMAGE)  # batch dim added, identity normalization
    assert torch.equal(processed[OBS_WRENCH], obs[OBS_WRENCH])
    action = post(policy.select_action(processed))
    assert action.shape == (1, A) and action.abs().max() <= 1


def test_validate_features_names_the_problem():
    bad = features()
    del bad["input_features"][OBS_WRENCH_HISTORY]
    with pytest.raises(ValueError, match="wrench_history"):
        VTSlacPolicy(VTSlacConfig(**{**TINY, **bad}))
    with pytest.raises(ValueError, match="image_size=32 to match"):
        VTSlacPolicy(VTSlacConfig(**{**TINY, **features(), "image_size": 64}))


def lerobot_train_step(policy: VTSlacPolicy, optimizer: torch.optim.Optimizer, batch: dict) -> dict:
    """One step as lerobot-train's `update_policy` takes it."""
    policy.train()
    loss, info = policy.forward(batch)
    loss.backward()
    optimizer.step()
    optimizer.zero_grad()
    policy.update()
    return info


@pytest.mark.parametrize("critic_grad_to_encoder", [False, True])
def test_a_lerobot_train_step_is_the_cores_update(critic_grad_to_encoder):
    # the core's update on the same windows: the model step, then the actor-critic step on the features the
    # encoder gave before the model step (with critic_grad_to_encoder: encoded again, after it)
    policy = make_policy(critic_grad_to_encoder=critic_grad_to_encoder)
    reference = copy.deepcopy(policy.slac)
    batch = lerobot_batch()
    core_batch, _ = policy.core_batch(batch)
    torch.manual_seed(7)
    for _ in range(2):
        _, features = reference._model_step(reference.prepare_batch(core_batch))
        reference.update_actor_critic(core_batch, None if critic_grad_to_encoder else features)

    optimizer = torch.optim.Adam(policy.get_optim_params())  # what LeRobot's AdamConfig builds from them
    torch.manual_seed(7)
    weights_before = {k: v.clone() for k, v in policy.state_dict().items()}
    policy.train()
    loss, info = policy.forward(batch)
    assert all(torch.equal(v, policy.state_dict()[k]) for k, v in weights_before.items())  # forward changes nothing
    assert loss.item() == pytest.approx(info["model/model_loss"], rel=1e-6)
    loss.backward()
    optimizer.step()
    optimizer.zero_grad()
    policy.update()
    info = lerobot_train_step(policy, optimizer, batch)
    assert "ac/critic_loss" in info and "model/kl" in info  # the last actor-critic step's losses are logged

    expected = reference.state_dict()
    for name, value in policy.slac.state_dict().items():
        torch.testing.assert_close(value, expected[name], rtol=1e-4, atol=1e-6, msg=name)
    assert int(policy.slac.num_updates) == 2


def test_lerobots_optimizer_takes_the_model_group_and_update_the_rest():
    policy = make_policy(lr_model=1e-4, lr_critic=2e-4)
    groups = policy.get_optim_params()
    assert [g["lr"] for g in groups] == [1e-4]
    model = {id(p) for p in [*policy.slac.encoder.parameters(), *policy.slac.latent.parameters()]}
    assert {id(p) for g in groups for p in g["params"]} == model
    with pytest.raises(RuntimeError, match="forward"):  # no windows to take the actor-critic step on
        policy.update()
    policy.eval()  # a held-out loss (lerobot-train's eval) keeps nothing for update()
    policy.forward(lerobot_batch())
    with pytest.raises(RuntimeError, match="forward"):
        policy.update()


def test_a_window_past_a_time_limit_end_is_dropped():
    policy = make_policy()
    core, n = policy.core_batch(lerobot_batch(b=4, pad_last=True))
    assert n == 3 and core[C.IMAGES].shape[0] == 3 and core[C.IMAGES].dtype == torch.uint8
    assert core[C.REWARDS].shape == (3, S, 1) and not core[C.DONES].any() and core[C.IS_DEMO].all()
    with pytest.raises(ValueError, match="at least 2"):
        policy.core_batch(lerobot_batch(b=2, pad_last=True))


def test_a_window_ending_an_episode_in_success_is_kept_with_its_done_flag_and_reward():
    policy = make_policy()
    batch = lerobot_batch(b=4, pad_last=True, terminated=True)
    core, n = policy.core_batch(batch)
    assert n == 4
    assert core[C.DONES][:, :, 0].tolist() == [[0.0] * S] * 3 + [[0.0] * (S - 1) + [1.0]]
    assert torch.equal(core[C.REWARDS][-1, :, 0], batch["next.reward"][-1])  # the terminal reward included
    # the reward reaches the reward model and the critic's target sees done = 1
    x = policy.slac._latent_windows(policy.slac.prepare_batch(core), None)
    assert x["done"][-1, 0] == 1.0 and x["reward"][-1, 0] == batch["next.reward"][-1, -1]


def test_frames_before_an_episode_start_are_zeroed_as_the_actors_history_pads_them():
    policy = make_policy()
    core, _ = policy.core_batch(lerobot_batch(b=4, pad_first=2))
    assert core[C.IMAGES][-1, :2].eq(0).all() and core[C.WRENCH][-1, :2].eq(0).all()
    assert core[C.WRENCH_HISTORY][-1, :2].eq(0).all()
    assert core[C.ACTIONS][-1, :1].eq(0).all() and core[C.REWARDS][-1, :1].eq(0).all()  # transitions into padding
    assert core[C.IMAGES][-1, 2:].ne(0).any() and core[C.ACTIONS][-1, 1:].ne(0).any()  # the real part kept
    assert core[C.IMAGES][0].ne(0).any()


def test_select_action_keeps_and_resets_the_episode_history():
    policy = make_policy()
    policy.eval()

    def obs(value: float) -> dict:
        return {IMAGE_KEY: torch.full((2, 3, IMAGE, IMAGE), value), OBS_WRENCH: torch.full((2, 6), value),
                OBS_WRENCH_HISTORY: torch.full((2, K, 6), value)}

    first = policy.select_action(obs(0.2))
    assert first.shape == (2, A)
    policy.select_action(obs(0.6))
    history = policy._histories[0]
    assert history.images[-1].max() == round(0.6 * 255) and history.images[-2].max() == round(0.2 * 255)
    torch.testing.assert_close(torch.from_numpy(history.actions[-1]), first[0])
    policy.reset()
    again = policy.select_action(obs(0.2))
    torch.testing.assert_close(again, first)  # deterministic in eval mode, history restarted
    wrong_camera = {**obs(0.2), IMAGE_KEY: torch.zeros(2, 3, 2 * IMAGE, 2 * IMAGE)}
    with pytest.raises(ValueError, match=f"--env.camera_size={IMAGE}"):
        policy.select_action(wrong_camera)


def test_select_action_acts_for_the_batch_in_one_pass_as_it_would_one_env_at_a_time():
    policy = make_policy()
    policy.eval()
    g = torch.Generator().manual_seed(3)
    steps = [{IMAGE_KEY: torch.rand(3, 3, IMAGE, IMAGE, generator=g), OBS_WRENCH: torch.randn(3, 6, generator=g),
              OBS_WRENCH_HISTORY: torch.randn(3, K, 6, generator=g)} for _ in range(S + 1)]
    calls = []
    act_batch = policy.slac.act_batch
    policy.slac.act_batch = lambda histories, **kw: calls.append(len(histories)) or act_batch(histories, **kw)
    batched = torch.stack([policy.select_action(step) for step in steps])  # (T, 3, A)
    assert calls == [3] * (S + 1)  # one encoder/actor pass per step for the three envs
    for env in range(3):
        policy.reset()
        alone = torch.stack([policy.select_action({k: v[env : env + 1] for k, v in step.items()})[0] for step in steps])
        torch.testing.assert_close(batched[:, env], alone, rtol=1e-4, atol=1e-5)


def test_from_pretrained_refuses_weights_of_another_encoder_naming_the_tensors(tmp_path):
    from lerobot_policy_vt_slac.modeling_vt_slac import CheckpointMismatchError

    make_policy(encoder="concat").save_pretrained(tmp_path)
    config = json.loads((tmp_path / "config.json").read_text())
    config["encoder"] = "poe"
    (tmp_path / "config.json").write_text(json.dumps(config))
    poe = set(make_policy(encoder="poe").state_dict())
    concat = set(make_policy(encoder="concat").state_dict())
    with pytest.raises(CheckpointMismatchError) as refused:
        VTSlacPolicy.from_pretrained(tmp_path)  # LeRobot's default strict=False does not make it half-load
    message = str(refused.value)
    assert "encoder 'poe'" in message and f"{len(poe - concat)} tensors missing" in message
    assert f"{len(concat - poe)} unexpected" in message
    assert sorted(poe - concat)[0] in message and sorted(concat - poe)[0] in message


def test_save_pretrained_round_trip_is_lerobot_eval_ready(tmp_path):
    policy = make_policy()
    policy.save_pretrained(tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"} <= names
    loaded = VTSlacPolicy.from_pretrained(tmp_path)
    assert set(loaded.state_dict()) == set(policy.state_dict())
    for key, value in policy.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key
    pre, post = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    assert [type(s).__name__ for s in pre.steps][-1] == "NormalizerProcessorStep"


def test_from_slac_wraps_a_core_module_without_copying():
    from vt_slac.algorithm import SLAC

    slac = SLAC(SlacConfig(**{k: v for k, v in TINY.items() if k != "device"}), A, K)
    policy = VTSlacPolicy.from_slac(slac, device="cpu", **features())
    assert policy.slac is slac and policy.config.slac_config() == slac.config
    with pytest.raises(ValueError, match="action_dim"):
        VTSlacPolicy.from_slac(slac, device="cpu", **features(action_dim=3))
    # without features: those of the vt_robosuite tasks for the module's shapes
    default = VTSlacPolicy.from_slac(slac)
    assert default.config.image_key == IMAGE_KEY and default.config.device == "cpu"
    assert default.config.wrench_history_len == K and default.config.action_dim == A


@pytest.mark.parametrize("encoder", ["fusion", "vtt", "poe", "concat"])
def test_every_encoder_trains_and_acts_through_the_policy(encoder):
    policy = make_policy(encoder=encoder, vtt_patch_size=8, vtt_width=16, vtt_depth=1, vtt_heads=2)
    trainable = [p for p in policy.parameters() if p.requires_grad]
    before = [p.detach().clone() for p in trainable]
    lerobot_train_step(policy, torch.optim.Adam(policy.get_optim_params()), lerobot_batch())
    assert all(not torch.equal(b, p) for b, p in zip(before, trainable)), "a weight did not train"
    policy.eval()
    obs = {IMAGE_KEY: torch.rand(1, 3, IMAGE, IMAGE), OBS_WRENCH: torch.randn(1, 6), OBS_WRENCH_HISTORY: torch.randn(1, K, 6)}
    assert policy.select_action(obs).shape == (1, A)
