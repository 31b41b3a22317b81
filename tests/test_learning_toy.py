"""A real learning test: SLAC with the fusion encoder beats a random policy on ToyReach by a wide margin.

ToyReach (vt_robosuite/envs/toy_reach.py): the probe starts at the centre, the goal is somewhere else and is seen
only in the pixels; touching it is felt in the wrench. Return = sum of -distance + 1 on the goal over 25 steps: a
policy that goes straight to the goal and stays scores about +25, a random one about -24 (std 11 per episode).
Short episodes and a large goal give the policy many goals to learn from in few env steps. Small sizes (32x32
images, S = 4, narrow networks) keep it to a few minutes on 2 CPU cores; the seed is fixed.

The margin is measured on paired episodes (the same 50 goals for the random and the learned policy). On an Intel
Xeon with AMX, seeds 0-3 gave margins of 18.6, 14.4, 9.5 and 14.4 (mean 14.2, std 3.7;
`uv run python benchmarks/toy_learning_margin.py --jobs 2`, results/toy_learning_margin.json): the asserted MARGIN
of 6 lies below every seed, so neither another seed's luck nor another CPU's rounding (which moved the old 50-step
test by 3.4 points between an AMD EPYC and this Xeon) can erase it, while a random policy (std of the paired mean
difference about 2) cannot reach it.
"""

import numpy as np
import pytest
import torch

from vt_robosuite.envs.toy_reach import ToyReachEnv
from vt_slac import SLAC, ObservationHistory, SequenceReplay, SlacConfig

SIZE, HISTORY = 32, 5
RANDOM_STEPS, MODEL_PRETRAIN_STEPS, TOTAL_STEPS = 1000, 1000, 5000
EPISODE_STEPS, EVAL_EPISODES = 25, 50
MARGIN = 6.0  # return points over the random policy on the same 50 goals; see the module docstring


def toy_config() -> SlacConfig:
    return SlacConfig(
        encoder="fusion", image_size=SIZE, seq_len=4, feature_dim=64, z1_dim=16, z2_dim=64, latent_hidden_dim=128,
        decoder_channels=(32, 16, 8), conv_channels=(8, 16, 16), image_feature_dim=64, lstm_hidden_dim=16,
        ac_hidden_dim=128, model_batch_size=16, ac_batch_size=64, ac_windows_per_sequence=4, lr_model=1e-3,
        gamma=0.9)


def make_env() -> ToyReachEnv:
    return ToyReachEnv(camera_size=SIZE, wrench_history_len=HISTORY, step_size=0.35, goal_radius=0.35,
                       probe_radius=0.15, max_episode_steps=EPISODE_STEPS)


def evaluate(env, config, policy, episodes=EVAL_EPISODES, first_seed=10_000) -> float:
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=first_seed + episode)
        history = ObservationHistory(config.seq_len, env.action_space.shape[0])
        history.reset(obs)
        total, done = 0.0, False
        while not done:
            action = policy(history)
            obs, reward, terminated, truncated, _ = env.step(action)
            history.append(action, obs)
            total, done = total + reward, terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def train(seed: int) -> tuple[float, float]:
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env, config = make_env(), toy_config()
    action_dim = env.action_space.shape[0]
    slac = SLAC(config, action_dim, HISTORY, precision="fp32")
    replay = SequenceReplay(TOTAL_STEPS + 200, (3, SIZE, SIZE), action_dim, HISTORY, config.seq_len, seed=seed)
    history = ObservationHistory(config.seq_len, action_dim)
    generator = torch.Generator().manual_seed(seed)

    random_return = evaluate(env, config, lambda h: rng.uniform(-1, 1, action_dim).astype(np.float32))
    obs, _ = env.reset(seed=seed)
    replay.add_first(obs)
    history.reset(obs)
    for step in range(TOTAL_STEPS):
        if step < RANDOM_STEPS:
            action = rng.uniform(-1, 1, action_dim).astype(np.float32)
        else:
            action = slac.act(history, deterministic=False)
        obs, reward, terminated, truncated, _ = env.step(action)
        replay.add(action, reward, terminated, obs, terminated or truncated)
        if terminated or truncated:
            obs, _ = env.reset()
            replay.add_first(obs)
            history.reset(obs)
        else:
            history.append(action, obs)
        if step == RANDOM_STEPS - 1:  # SLAC's model pre-training on the random data
            for _ in range(MODEL_PRETRAIN_STEPS):
                slac.update_model(replay.sample(config.model_batch_size, generator))
        if step >= RANDOM_STEPS:
            slac.update(replay, generator)
    slac.eval()
    learned_return = evaluate(env, config, lambda h: slac.act(h, deterministic=True))
    return random_return, learned_return


@pytest.mark.slow
def test_slac_fusion_learns_toy_reach():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks: one thread is faster than two
    try:
        random_return, learned_return = train(seed=0)
    finally:
        torch.set_num_threads(threads)
    assert learned_return > random_return + MARGIN, (
        f"SLAC(fusion) return {learned_return:.1f} vs random {random_return:.1f}: margin < {MARGIN}")
