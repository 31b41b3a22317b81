"""Every stored transition is sampled as the reference SLAC samples it: as often as any other the last step of an
actor-critic window (the critic's target) and the end of a model window, episodes shorter than a window and the
last transitions of every episode included; and each frame lies inside model windows as often as the reference's
independent windows put it there.

The batches come from the trainer's path: ``SLAC.sample`` (shared sequences of S + W frames) and
``model_windows`` (the model step's windows), counted over many draws.
"""

import numpy as np
import pytest
import torch

from vt_slac import SLAC, SequenceReplay, constants as C
from vt_slac.algorithm import model_windows
from vt_slac.synthetic import tiny_config

A, K, SIZE = 2, 3, 8
LENGTHS = [1, 2, 3, 5, 30, 60, 3, 1, 100, 7, 12]  # transitions per episode: many shorter than S + W frames


def _replay(config) -> SequenceReplay:
    rng = np.random.default_rng(0)
    capacity = sum(LENGTHS) + (len(LENGTHS) + 1) * (1 + config.replay_start_padding)
    replay = SequenceReplay(capacity, (3, SIZE, SIZE), A, K, config.seq_len, seed=0,
                            start_padding=config.replay_start_padding)

    def obs(episode, step):  # wrench[0] = episode + 1, wrench[1] = step: padding frames are all zero
        wrench = np.zeros(6, np.float32)
        wrench[0], wrench[1] = episode + 1, step
        return {"pixels": rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8), "wrench": wrench,
                "wrench_history": np.zeros((K, 6), np.float32)}

    for episode, length in enumerate(LENGTHS):
        replay.add_first(obs(episode, 0))
        for step in range(1, length + 1):
            replay.add(np.zeros(A, np.float32), 0.0, step == length, obs(episode, step), step == length)
    replay.add_first(obs(len(LENGTHS), 0))  # the next episode's padding follows the last one, as in a run
    return replay


def _count(ids: torch.Tensor, counts: dict) -> None:
    """ids (N, 2) of (episode + 1, step) frames; zeros (padding) are skipped."""
    for (episode, step), n in zip(*np.unique(ids.numpy().astype(int), axis=0, return_counts=True)):
        if episode > 0:
            counts[(episode - 1, step)] = counts.get((episode - 1, step), 0) + n


@pytest.mark.parametrize("seq_len,windows", [(4, 4), (8, 8)])
def test_each_transition_is_a_critic_target_and_a_model_window_end_equally_often(seq_len, windows):
    config = tiny_config(seq_len=seq_len, ac_windows_per_sequence=windows, model_batch_size=32,
                         ac_batch_size=32 * windows)
    slac = SLAC(config, A, K)
    replay, generator = _replay(config), torch.Generator().manual_seed(1)
    s = seq_len
    targets, model_ends, model_frames = {}, {}, {}
    for _ in range(3000):
        batch = slac.sample(replay, config.model_batch_size, generator, windows=windows)
        ids = batch[C.WRENCH][..., :2]  # (B, S + W, 2)
        ends = ids[:, s:][batch[C.WINDOW_VALID]]  # the last frame of every valid window
        _count(ends, targets)
        model, _ = model_windows(batch, s)
        _count(model[C.WRENCH][:, -1, :2], model_ends)
        _count(model[C.WRENCH][..., :2].flatten(0, 1), model_frames)

    transitions = [(e, t) for e, length in enumerate(LENGTHS) for t in range(1, length + 1)]
    assert set(targets) == set(transitions)  # the critic never trains on padding or a reset frame
    for name, counts in (("critic target", targets), ("model window end", model_ends)):
        got = np.array([counts.get(key, 0) for key in transitions], dtype=float)
        mean = got.mean()
        worst = transitions[int(np.argmax(np.abs(got - mean)))]
        # >= 200 draws per transition (the model's at W = 8, the fewest): 35 % is over 5 standard deviations
        assert np.all(np.abs(got - mean) < 0.35 * mean), (
            f"{name}: transition {worst} drawn {counts.get(worst, 0)} times, the mean is {mean:.0f}")

    # frames inside model windows: as often as the reference's windows ending uniformly on transitions put them
    # there (a frame at step t lies in the windows ending at steps t .. t + S of its episode)
    frames = [(e, t) for e, length in enumerate(LENGTHS) for t in range(0, length + 1)]
    expected = np.array([len(range(max(t, 1), min(t + s, LENGTHS[e]) + 1)) for e, t in frames], dtype=float)
    got = np.array([model_frames.get(key, 0) for key in frames], dtype=float)
    ratio = got / (expected * got.sum() / expected.sum())
    assert np.all(np.abs(ratio - 1) < 0.35), f"model frames: ratio to the reference {ratio.min():.2f}..{ratio.max():.2f}"


def test_a_window_into_padding_is_masked_and_a_sequence_always_holds_one():
    config = tiny_config(seq_len=4, ac_windows_per_sequence=4, model_batch_size=8, ac_batch_size=32)
    replay = _replay(config)
    batch = replay.sample_sequences(512, 4, torch.Generator().manual_seed(0))
    assert batch[C.IMAGES].shape[1] == 8 and batch[C.WINDOW_VALID].shape == (512, 4)
    assert batch[C.WINDOW_VALID].any(1).all() and not batch[C.WINDOW_VALID].all()
    last = batch[C.WRENCH][:, 4:, 1]  # the step number of each window's last frame
    assert torch.all(last[batch[C.WINDOW_VALID]] >= 1)  # a transition, never the reset frame or padding
    assert replay.num_sequence_starts(4) == sum(LENGTHS) + len(LENGTHS) * 3  # T + W - 1 starts per episode
    with pytest.raises(ValueError, match="windows=0"):
        replay.sample_sequences(4, 0)
