"""SequenceReplay: windows never cross episodes, exact round trip, memory bounds, bad input."""

import io

import numpy as np
import pytest
import torch

from vt_slac import SequenceReplay, constants as C
from vt_slac.replay import available_memory_bytes

A, K, S, SIZE = 2, 3, 4, 8


def _obs(episode, step, rng):
    """Frames that carry their identity: pixel [0,0,0] = episode, [0,0,1] = step; wrench[0] = step."""
    pixels = rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
    pixels[0, 0, 0], pixels[0, 0, 1] = episode, step
    wrench = rng.normal(size=6).astype(np.float32)
    wrench[0] = step
    return {"pixels": pixels, "wrench": wrench, "wrench_history": rng.normal(size=(K, 6)).astype(np.float32),
            "agent_pos": np.zeros(4, np.float32)}


def _fill(replay, lengths, rng, terminal_every=2):
    for episode, length in enumerate(lengths):
        replay.add_first(_obs(episode, 0, rng))
        for step in range(1, length + 1):
            end = step == length
            replay.add(np.full(A, step, np.float32), float(10 * episode + step), end and episode % terminal_every == 0,
                       _obs(episode, step, rng), end)


def test_windows_never_cross_episodes_even_after_wrapping():
    rng = np.random.default_rng(0)
    replay = SequenceReplay(97, (3, SIZE, SIZE), A, K, S, seed=1)
    lengths = rng.integers(1, 15, size=60)  # many short episodes, some shorter than a window; wraps ~5 times
    _fill(replay, lengths, rng)
    assert len(replay) == 97
    batch = replay.sample(512)
    episodes = batch[C.IMAGES][:, :, 0, 0, 0]
    steps = batch[C.IMAGES][:, :, 1, 0, 0].long()
    assert (episodes == episodes[:, :1]).all(), "a window spans two episodes"
    assert (steps - steps[:, :1] == torch.arange(S + 1)).all(), "a window is not consecutive in time"
    # transitions line up with their frames: action t and reward t led to frame t + 1
    assert torch.equal(batch[C.ACTIONS][..., 0], steps[:, 1:].float())
    assert torch.equal(batch[C.REWARDS][..., 0], 10 * episodes[:, 1:].float() + steps[:, 1:].float())
    assert torch.equal(batch[C.WRENCH][..., 0], steps.float())
    # a terminal flag only on the last transition of a terminated (even) episode
    ends = steps[:, 1:] == torch.from_numpy(lengths)[episodes[:, 1:].long()]
    assert torch.equal(batch[C.DONES][..., 0].bool(), ends & (episodes[:, 1:] % 2 == 0))


def test_sample_shapes_dtypes_and_longer_windows():
    rng = np.random.default_rng(0)
    replay = SequenceReplay(200, (3, SIZE, SIZE), A, K, S, seed=0)
    _fill(replay, [30, 30], rng)
    batch = replay.sample(6, generator=torch.Generator().manual_seed(3))
    assert batch[C.IMAGES].shape == (6, S + 1, 3, SIZE, SIZE) and batch[C.IMAGES].dtype == torch.uint8
    assert batch[C.WRENCH].shape == (6, S + 1, 6) and batch[C.WRENCH_HISTORY].shape == (6, S + 1, K, 6)
    assert batch[C.ACTIONS].shape == (6, S, A) and batch[C.REWARDS].shape == batch[C.DONES].shape == (6, S, 1)
    assert all(v.dtype == torch.float32 for k, v in batch.items() if k != C.IMAGES)
    long = replay.sample(3, seq_len=S + 7)
    assert long[C.IMAGES].shape[1] == S + 8 and long[C.ACTIONS].shape[1] == S + 7
    again = replay.sample(6, generator=torch.Generator().manual_seed(3))
    assert all(torch.equal(batch[k], again[k]) for k in batch), "a seeded generator must reproduce the batch"


def test_images_are_stored_once_chw():
    rng = np.random.default_rng(0)
    replay = SequenceReplay(50, (3, SIZE, SIZE), A, K, S, seed=0)
    obs = _obs(0, 0, rng)
    replay.add_first(obs)
    assert np.array_equal(replay.images[0], obs["pixels"].transpose(2, 0, 1))


def test_state_dict_round_trips_exactly_and_resumes_sampling():
    rng = np.random.default_rng(0)
    replay = SequenceReplay(64, (3, SIZE, SIZE), A, K, S, seed=5)
    _fill(replay, [20, 25, 30], rng)  # wrapped
    replay.add_first(_obs(9, 0, rng))  # an open episode
    buffer = io.BytesIO()
    torch.save(replay.state_dict(), buffer)
    buffer.seek(0)
    restored = SequenceReplay(64, (3, SIZE, SIZE), A, K, S, seed=123)
    restored.load_state_dict(torch.load(buffer, weights_only=True))
    assert len(restored) == len(replay)
    for name in ("images", "wrench", "wrench_history", "actions", "rewards", "terminals", "episode_step"):
        assert np.array_equal(getattr(restored, name), getattr(replay, name)), name
    a, b = replay.sample(16), restored.sample(16)
    assert all(torch.equal(a[k], b[k]) for k in a)
    # the open episode continues in both
    for r in (replay, restored):
        r.add(np.zeros(A, np.float32), 0.0, False, _obs(9, 1, np.random.default_rng(7)), False)
    assert np.array_equal(replay.episode_step, restored.episode_step)


def test_load_rejects_a_different_layout():
    replay = SequenceReplay(64, (3, SIZE, SIZE), A, K, S)
    other = SequenceReplay(64, (3, SIZE, SIZE), A + 1, K, S)
    with pytest.raises(ValueError, match="action_dim"):
        other.load_state_dict(replay.state_dict())


def test_memory_is_within_ten_percent_of_the_raw_bytes():
    replay = SequenceReplay(1000, (3, 84, 84), 3, 25, 8)
    raw = 3 * 84 * 84 + 6 * 4 + 25 * 6 * 4 + 3 * 4 + 4 + 1
    assert replay.raw_bytes_per_step() == raw
    assert replay.nbytes() <= 1.1 * raw * 1000


def test_refuses_a_capacity_that_does_not_fit_in_memory():
    too_many = int(available_memory_bytes() // (3 * 84 * 84)) * 2
    with pytest.raises(MemoryError, match=r"needs .* GiB .* available; use capacity <= \d+"):
        SequenceReplay(too_many, (3, 84, 84), 3, 25, 8)


def test_bad_use_raises_clear_errors():
    rng = np.random.default_rng(0)
    replay = SequenceReplay(50, (3, SIZE, SIZE), A, K, S)
    with pytest.raises(RuntimeError, match="before add_first"):
        replay.add(np.zeros(A, np.float32), 0.0, False, _obs(0, 1, rng), False)
    with pytest.raises(RuntimeError, match="valid windows"):
        replay.sample(1)
    bad = _obs(0, 0, rng)
    bad["pixels"] = bad["pixels"].astype(np.float32)
    with pytest.raises(TypeError, match="pixels.*expected uint8"):
        replay.add_first(bad)
    bad = _obs(0, 0, rng)
    bad["wrench_history"] = np.zeros((K + 1, 6), np.float32)
    with pytest.raises(ValueError, match=r"wrench_history.*\(4, 6\), expected \(3, 6\)"):
        replay.add_first(bad)
    bad = _obs(0, 0, rng)
    bad["wrench"][2] = np.nan
    with pytest.raises(ValueError, match="wrench.*NaN"):
        replay.add_first(bad)
    replay.add_first(_obs(0, 0, rng))
    with pytest.raises(ValueError, match=r"action has shape \(3,\), expected \(2,\)"):
        replay.add(np.zeros(3, np.float32), 0.0, False, _obs(0, 1, rng), False)
    with pytest.raises(ValueError, match="capacity"):
        SequenceReplay(0, (3, SIZE, SIZE), A, K, S)


def test_start_padding_gives_windows_of_short_episodes_padded_as_the_actor_sees_them():
    from vt_slac.history import ObservationHistory

    rng = np.random.default_rng(0)
    padding = S - 1  # SlacConfig.replay_start_padding
    replay = SequenceReplay(200, (3, SIZE, SIZE), A, K, S, seed=0, start_padding=padding)
    lengths = [2, 1, 3]  # every episode shorter than a window of S + 1 frames
    _fill(replay, lengths, rng, terminal_every=1)
    assert len(replay) == sum(lengths) + len(lengths) * (padding + 1)
    assert replay.num_valid_starts() == sum(lengths) and replay.num_valid_starts(S + 3) == 1
    batch = replay.sample(256)
    steps, episodes = batch[C.IMAGES][:, :, 1, 0, 0].long(), batch[C.IMAGES][:, :, 0, 0, 0].long()
    real = batch[C.WRENCH][..., 1] != 0  # padding frames are all zero
    pads = (~real).sum(1)
    # leading padding only, at most S - 1 frames of it (the reset frame and one transition are always real)
    assert torch.equal(real, torch.arange(S + 1) >= pads[:, None])
    assert pads.max() == S - 1 and pads.min() >= S - 1 - max(lengths) + 1
    assert int(batch[C.IMAGES][~real].max()) == 0
    assert torch.all(batch[C.ACTIONS][~real[:, 1:]] == 0) and torch.all(batch[C.REWARDS][~real[:, 1:]] == 0)
    # every window ends inside its episode, the episode's last reward and terminal flag included
    episode = episodes[:, -1]
    assert torch.equal(steps[:, -1], S - pads)
    rewards = (10 * episode[:, None] + steps[:, 1:]).float()
    stepped = real[:, 1:] & (steps[:, 1:] > 0)  # transitions into a frame after the reset frame
    assert torch.equal(batch[C.REWARDS][..., 0][stepped], rewards[stepped])
    assert torch.all(batch[C.REWARDS][..., 0][~stepped] == 0)
    ends = steps[:, -1] == torch.tensor(lengths)[episode]
    assert ends.any() and torch.all(batch[C.DONES][ends, -1] == 1)
    # the actor's input at an episode's first step: S - 1 zero frames, then the reset frame
    history = ObservationHistory(S, A)
    history.reset(_obs(0, 0, rng))
    first_step = batch[C.IMAGES][pads == S - 1][0, :S]
    assert torch.equal(first_step[:-1], torch.from_numpy(history.images[:-1]))
    assert first_step[-1, 1, 0, 0] == 0  # the reset frame (step 0)


def test_start_padding_is_part_of_the_state():
    rng = np.random.default_rng(0)
    padded = SequenceReplay(64, (3, SIZE, SIZE), A, K, S, start_padding=3)
    _fill(padded, [5, 6], rng)
    with pytest.raises(ValueError, match="start_padding"):
        SequenceReplay(64, (3, SIZE, SIZE), A, K, S).load_state_dict(padded.state_dict())
    with pytest.raises(ValueError, match="start_padding=-1"):
        SequenceReplay(64, (3, SIZE, SIZE), A, K, S, start_padding=-1)
