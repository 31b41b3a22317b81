"""Offline learning from demonstrations: SLAC trained only on a scripted expert's ToyReach episodes (no env step
of its own; behaviour cloning on the demo windows, the demo replay as both halves of every batch) beats the random
policy by a wide margin on the same 50 paired goals.

The expert heads straight for the goal (seen by the test in the env's state) and stays on it. Sizes as in
``test_learning_toy.py``. On an AMD EPYC (AVX2), seeds 0, 1 and 2 gave returns of 5.6, 4.9 and 7.5 against the
random policy's -25.8, -23.1 and -22.1 (margins 31.4, 28.0 and 29.6; the expert scores 24.6;
`uv run python benchmarks/toy_learning_margin.py --offline-demos --seeds 0 1 2 --jobs 2`,
results/toy_demos_margin.json), so the asserted MARGIN of 10 lies far below every seed.
"""

import numpy as np
import pytest
import torch
from test_learning_toy import HISTORY, SIZE, evaluate, make_env, toy_config

from vt_slac import SLAC, SequenceReplay

DEMO_EPISODES, PRETRAIN_UPDATES, UPDATES = 40, 300, 1200
MARGIN = 10.0


def expert_action(env) -> np.ndarray:
    """Towards the goal at full speed, then hold still on it."""
    offset = env._goal - env._probe
    return np.clip(offset / env.step_size, -1.0, 1.0).astype(np.float32)


def demo_replay(env, config, seed: int) -> SequenceReplay:
    action_dim = env.action_space.shape[0]
    capacity = DEMO_EPISODES * (env.max_episode_steps + config.seq_len)
    replay = SequenceReplay(capacity, (3, SIZE, SIZE), action_dim, HISTORY, config.seq_len, seed=seed,
                            start_padding=config.replay_start_padding)
    for episode in range(DEMO_EPISODES):
        obs, _ = env.reset(seed=50_000 + episode)
        replay.add_first(obs)
        done = False
        while not done:
            action = expert_action(env)
            obs, reward, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            replay.add(action, reward, terminated, obs, done)
    return replay


def train_offline(seed: int) -> tuple[float, float, float]:
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env, config = make_env(), toy_config()
    action_dim = env.action_space.shape[0]
    slac = SLAC(config, action_dim, HISTORY, precision="fp32")
    demos = demo_replay(env, config, seed)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(PRETRAIN_UPDATES):
        slac.update_model(slac.sample(demos, config.model_batch_size, generator, demos=demos))
    for _ in range(UPDATES):
        slac.update(demos, generator, demos=demos)
    slac.eval()
    random_return = evaluate(env, config, lambda h: rng.uniform(-1, 1, action_dim).astype(np.float32))
    expert_return = evaluate(env, config, lambda h: expert_action(env))
    learned_return = evaluate(env, config, lambda h: slac.act(h, deterministic=True))
    return random_return, expert_return, learned_return


@pytest.mark.slow
def test_slac_learns_toy_reach_offline_from_expert_demos():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        random_return, expert_return, learned_return = train_offline(seed=0)
    finally:
        torch.set_num_threads(threads)
    assert expert_return > random_return + 2 * MARGIN  # the demonstrations are worth imitating
    assert learned_return > random_return + MARGIN, (
        f"offline SLAC return {learned_return:.1f}, expert {expert_return:.1f}, random {random_return:.1f}: "
        f"margin < {MARGIN}")
