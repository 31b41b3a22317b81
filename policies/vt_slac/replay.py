"""Replay for online SLAC: every frame stored once in preallocated arrays, windows sampled by index arithmetic.

Slot ``i`` of the ring holds one frame (image CHW uint8, wrench, wrench history) together with the transition
that led *into* it (action, reward, terminal flag) and the frame's step number inside its episode (0 for the
reset frame). A window of T frames starting at slot ``j`` is valid iff it does not cross the write head and
``episode_step[j + T - 1] == episode_step[j] + T - 1``: the step numbers are consecutive only inside one episode
(any reset in between makes the last one smaller), so a window never spans two episodes.

``start_padding`` P > 0 writes P all-zero frames (zero action, reward and flags) before every reset frame, numbered
0..P-1, the reset frame P: windows may then begin before an episode's first frame, zero-padded exactly as
``ObservationHistory`` pads the actor's input at an episode start. So the first steps of an episode train the
actor on the input it acts from, and an episode shorter than a window (a success after a few steps) still gives
windows, its last reward included. A window's first ``seq_len + 1`` frames hold at most ``seq_len - 1`` of them
(as many as the actor ever sees): the reset frame and its first transition are always real.

Two ways to draw (both give every stored transition the same chance to end a window, as the reference SLAC's
buffer does, where each transition is stored as the last step of its own zero-padded window):

- ``sample``: independent windows of S + 1 frames, uniformly among those that end on a transition.
- ``sample_sequences``: sequences of S + W frames, each holding W overlapping windows of S + 1 frames (so that
  a frame shared by W windows is encoded once). A sequence may run into padding on either side of its episode:
  ``window_valid`` (B, W) says which of its windows end on a transition; the others are masked out of every loss.
  Sequence starts are uniform among those with at least one valid window, and the replay writes
  ``start_padding = S + W - 2`` zero frames before each reset frame (``SlacConfig.replay_start_padding``), so every
  transition ends window k of exactly one start for each k: all transitions are equally likely targets, those of
  an episode shorter than W included, and the last W - 1 transitions of every episode too. After an episode's last
  frame a sequence reads the next episode's zero padding. ``model_window`` (B,) is one of the W windows of each
  sequence drawn uniformly: where it is valid (a transition uniformly drawn, as the reference's model batch), it
  is the sequence's model window.
"""

from __future__ import annotations

import os

import numpy as np
import torch

from vt_slac import constants as C

MEMORY_HEADROOM = 0.8  # refuse a capacity that needs more than this fraction of the available memory


def available_memory_bytes() -> int:
    try:
        import psutil  # noqa: PLC0415  (optional: the core must import with torch + numpy only)

        return int(psutil.virtual_memory().available)
    except ImportError:  # pragma: no cover - psutil is installed with the app
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def _check_obs(obs: dict, image_shape: tuple[int, int, int], history_len: int) -> None:
    channels, height, width = image_shape
    expected = {
        C.OBS_PIXELS: ((height, width, channels), np.uint8),
        C.OBS_WRENCH: ((6,), np.float32),
        C.OBS_WRENCH_HISTORY: ((history_len, 6), np.float32),
    }
    for key, (shape, dtype) in expected.items():
        if key not in obs:
            raise KeyError(f"observation has no {key!r}; expected keys {sorted(expected)} (got {sorted(obs)})")
        value = np.asarray(obs[key])
        if value.shape != shape:
            raise ValueError(f"observation[{key!r}] has shape {value.shape}, expected {shape}")
        if dtype == np.uint8 and value.dtype != np.uint8:
            raise TypeError(f"observation[{key!r}] has dtype {value.dtype}, expected uint8")
        if dtype != np.uint8 and not np.all(np.isfinite(value)):
            raise ValueError(f"observation[{key!r}] contains NaN or inf")


class SequenceReplay:
    def __init__(self, capacity: int, image_shape: tuple[int, int, int], action_dim: int, wrench_history_len: int,
                 seq_len: int, seed: int | None = None, start_padding: int = 0):
        for name, value in (("capacity", capacity), ("action_dim", action_dim),
                            ("wrench_history_len", wrench_history_len), ("seq_len", seq_len)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"SequenceReplay {name}={value!r}: expected a positive int")
        if isinstance(start_padding, bool) or not isinstance(start_padding, (int, np.integer)) or start_padding < 0:
            raise ValueError(f"SequenceReplay start_padding={start_padding!r}: expected an int >= 0")
        self.start_padding = int(start_padding)
        # the earliest step number a window may start at: at most seq_len - 1 padding frames in its first S + 1
        self._first_start_step = max(0, self.start_padding - (int(seq_len) - 1))
        image_shape = tuple(int(s) for s in image_shape)
        if len(image_shape) != 3 or image_shape[0] != 3 or min(image_shape) < 1:
            raise ValueError(f"SequenceReplay image_shape={image_shape}: expected (3, H, W)")
        if capacity < seq_len + 1:
            raise ValueError(f"SequenceReplay capacity={capacity} is smaller than one window of seq_len+1={seq_len + 1}")
        self.capacity, self.image_shape = int(capacity), image_shape
        self.action_dim, self.wrench_history_len, self.seq_len = int(action_dim), int(wrench_history_len), int(seq_len)

        needed = self.capacity * self.bytes_per_step()
        available = available_memory_bytes()
        if needed > MEMORY_HEADROOM * available:
            fits = int(MEMORY_HEADROOM * available // self.bytes_per_step())
            raise MemoryError(
                f"SequenceReplay(capacity={self.capacity}) needs {needed / 2**30:.2f} GiB "
                f"({self.bytes_per_step()} bytes per step) but only {available / 2**30:.2f} GiB is available; "
                f"use capacity <= {fits}")

        cap = self.capacity
        self.images = np.empty((cap, *image_shape), dtype=np.uint8)
        self.wrench = np.empty((cap, 6), dtype=np.float32)
        self.wrench_history = np.empty((cap, wrench_history_len, 6), dtype=np.float32)
        self.actions = np.empty((cap, action_dim), dtype=np.float32)  # action that led into the frame
        self.rewards = np.empty((cap,), dtype=np.float32)
        self.terminals = np.empty((cap,), dtype=np.uint8)
        self.episode_step = np.full((cap,), -1, dtype=np.int32)
        self._pos = 0  # next slot to write
        self._size = 0
        self._current_step = -1  # step number of the last frame of the open episode; -1: no episode open
        self._generator = torch.Generator().manual_seed(seed if seed is not None else int(np.random.SeedSequence().entropy % 2**63))

    # sizes -------------------------------------------------------------------------------------------------
    def raw_bytes_per_step(self) -> int:
        """The bytes of one step's data: image, wrench, wrench history, action, reward, terminal flag."""
        return (int(np.prod(self.image_shape)) + 4 * 6 + 4 * 6 * self.wrench_history_len + 4 * self.action_dim
                + 4 + 1)

    def bytes_per_step(self) -> int:
        """What the replay stores per step: the raw bytes plus the 4-byte episode step number."""
        return self.raw_bytes_per_step() + 4

    def nbytes(self) -> int:
        arrays = (self.images, self.wrench, self.wrench_history, self.actions, self.rewards, self.terminals,
                  self.episode_step)
        return sum(a.nbytes for a in arrays)

    def __len__(self) -> int:
        return self._size

    # writing -----------------------------------------------------------------------------------------------
    def _write(self, obs: dict, action, reward: float, terminal: bool, step: int) -> None:
        _check_obs(obs, self.image_shape, self.wrench_history_len)
        i = self._pos
        self.images[i] = np.asarray(obs[C.OBS_PIXELS]).transpose(2, 0, 1)
        self.wrench[i] = obs[C.OBS_WRENCH]
        self.wrench_history[i] = obs[C.OBS_WRENCH_HISTORY]
        self.actions[i] = action
        self.rewards[i] = reward
        self.terminals[i] = terminal
        self.episode_step[i] = step
        self._pos = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        self._current_step = step

    def add_first(self, obs: dict) -> None:
        """The reset observation of a new episode (closes an open one), after ``start_padding`` zero frames."""
        if self.start_padding:
            zeros = {key: np.zeros_like(np.asarray(obs[key])) for key in (C.OBS_PIXELS, C.OBS_WRENCH,
                                                                          C.OBS_WRENCH_HISTORY)}
            for step in range(self.start_padding):
                self._write(zeros, 0.0, 0.0, False, step)
        self._write(obs, 0.0, 0.0, False, self.start_padding)

    def add(self, action, reward: float, terminated: bool, next_obs: dict, episode_end: bool) -> None:
        """One transition: ``action`` taken, ``reward`` and ``next_obs`` received. ``terminated``: a true terminal
        state (bootstrapping stops); ``episode_end``: the episode is over (terminated or truncated), the next
        call must be ``add_first``."""
        if self._current_step < 0:
            raise RuntimeError("SequenceReplay.add before add_first: start every episode with add_first(obs)")
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (self.action_dim,):
            raise ValueError(f"action has shape {action.shape}, expected ({self.action_dim},)")
        if not (np.all(np.isfinite(action)) and np.isfinite(reward)):
            raise ValueError(f"action {action} or reward {reward} contains NaN or inf")
        self._write(next_obs, action, float(reward), bool(terminated), self._current_step + 1)
        if episode_end or terminated:
            self._current_step = -1

    # sampling ----------------------------------------------------------------------------------------------
    def _oldest(self) -> int:
        return self._pos if self._size == self.capacity else 0

    def _valid(self, logical_starts: np.ndarray, frames: int) -> np.ndarray:
        first = (self._oldest() + logical_starts) % self.capacity
        last = (first + frames - 1) % self.capacity
        return ((self.episode_step[last] - self.episode_step[first] == frames - 1)
                & (self.episode_step[first] >= self._first_start_step))

    def num_valid_starts(self, frames: int | None = None) -> int:
        """How many windows of ``frames`` (default seq_len + 1) frames can be sampled now (O(size))."""
        frames = self.seq_len + 1 if frames is None else frames
        if self._size < frames:
            return 0
        return int(self._valid(np.arange(self._size - frames + 1), frames).sum())

    def sample(self, batch_size: int, generator: torch.Generator | None = None,
               seq_len: int | None = None) -> dict[str, torch.Tensor]:
        """``batch_size`` windows of ``seq_len + 1`` frames (default the replay's seq_len), uniformly among the
        valid ones, as the batch dict of ``vt_slac.constants``."""
        frames = (self.seq_len if seq_len is None else int(seq_len)) + 1
        generator = self._generator if generator is None else generator
        starts = self._draw_starts(batch_size, frames, generator, lambda c: self._valid(c, frames))
        if starts.shape[0] < batch_size:
            raise RuntimeError(
                f"SequenceReplay.sample: {self.num_valid_starts(frames)} valid windows of {frames} frames among "
                f"{self._size} stored steps; collect more (episodes need >= {frames} frames)")
        return self._gather(starts[:batch_size], frames)

    def window_valid(self, logical_starts: np.ndarray, windows: int) -> np.ndarray:
        """(N, W) bool: window k of the sequence of S + W frames starting at each logical index ends on a
        transition (not on padding, nor on a reset frame) and lies inside one episode."""
        first = (self._oldest() + logical_starts[:, None] + np.arange(windows)) % self.capacity
        last = (first + self.seq_len) % self.capacity
        step_last = self.episode_step[last]
        return (step_last - self.episode_step[first] == self.seq_len) & (step_last > self.start_padding)

    def num_sequence_starts(self, windows: int) -> int:
        """How many sequences of S + ``windows`` frames hold at least one valid window now (O(size))."""
        frames = self.seq_len + windows
        if self._size < frames:
            return 0
        return int(self.window_valid(np.arange(self._size - frames + 1), windows).any(1).sum())

    def sample_sequences(self, batch_size: int, windows: int,
                         generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """``batch_size`` sequences of S + ``windows`` frames, uniformly among those with a valid window, with
        ``window_valid`` (B, W) and a uniformly drawn ``model_window`` (B,) (the module docstring says why)."""
        if isinstance(windows, bool) or not isinstance(windows, (int, np.integer)) or windows < 1:
            raise ValueError(f"sample_sequences windows={windows!r}: expected a positive int")
        frames = self.seq_len + int(windows)
        generator = self._generator if generator is None else generator
        starts = self._draw_starts(batch_size, frames, generator, lambda c: self.window_valid(c, windows).any(1))
        if starts.shape[0] < batch_size:
            raise RuntimeError(
                f"SequenceReplay.sample_sequences: {self.num_sequence_starts(windows)} sequences of {frames} frames "
                f"with a window that ends on a transition, among {self._size} stored steps; collect more")
        starts = starts[:batch_size]
        batch = self._gather(starts, frames)
        batch[C.WINDOW_VALID] = torch.from_numpy(self.window_valid(starts, windows))
        batch[C.MODEL_WINDOW] = torch.randint(windows, (batch_size,), generator=generator)
        return batch

    def _draw_starts(self, batch_size: int, frames: int, generator: torch.Generator, accept) -> np.ndarray:
        """Logical start indices drawn uniformly, kept where ``accept`` says (rejection sampling, vectorised;
        episodes much longer than a window accept most candidates)."""
        starts = np.empty((0,), dtype=np.int64)
        if self._size >= frames:
            high = self._size - frames + 1
            for _ in range(64):
                candidates = torch.randint(high, (2 * batch_size + 8,), generator=generator).numpy()
                starts = np.concatenate([starts, candidates[accept(candidates)]])
                if starts.shape[0] >= batch_size:
                    break
        return starts

    def _gather(self, starts: np.ndarray, frames: int) -> dict[str, torch.Tensor]:
        first = (self._oldest() + starts) % self.capacity
        index = (first[:, None] + np.arange(frames)) % self.capacity  # (B, T)
        nxt = index[:, 1:]
        return {
            C.IMAGES: torch.from_numpy(self.images[index]),
            C.WRENCH: torch.from_numpy(self.wrench[index]),
            C.WRENCH_HISTORY: torch.from_numpy(self.wrench_history[index]),
            C.ACTIONS: torch.from_numpy(self.actions[nxt]),
            C.REWARDS: torch.from_numpy(self.rewards[nxt][..., None]),
            C.DONES: torch.from_numpy(self.terminals[nxt][..., None].astype(np.float32)),
        }

    # checkpointing -----------------------------------------------------------------------------------------
    _ARRAYS = ("images", "wrench", "wrench_history", "actions", "rewards", "terminals", "episode_step")

    def state_dict(self) -> dict:
        """Everything needed to resume exactly (tensors and ints, loadable with ``torch.load(weights_only=True)``)."""
        state = {name: torch.from_numpy(getattr(self, name)[: self._size].copy()) for name in self._ARRAYS}
        state.update(capacity=self.capacity, image_shape=list(self.image_shape), action_dim=self.action_dim,
                     wrench_history_len=self.wrench_history_len, seq_len=self.seq_len,
                     start_padding=self.start_padding, pos=self._pos,
                     size=self._size, current_step=self._current_step, generator=self._generator.get_state())
        return state

    def load_state_dict(self, state: dict) -> None:
        for name in ("capacity", "action_dim", "wrench_history_len", "seq_len", "start_padding"):
            if int(state.get(name, 0)) != getattr(self, name):
                raise ValueError(f"replay state has {name}={state[name]}, this replay has {getattr(self, name)}")
        if tuple(state["image_shape"]) != self.image_shape:
            raise ValueError(f"replay state has image_shape={tuple(state['image_shape'])}, this replay has "
                             f"{self.image_shape}")
        size = int(state["size"])
        for name in self._ARRAYS:
            value = state[name].numpy() if isinstance(state[name], torch.Tensor) else np.asarray(state[name])
            target = getattr(self, name)
            if value.shape != (size, *target.shape[1:]):
                raise ValueError(f"replay state {name!r} has shape {value.shape}, expected {(size, *target.shape[1:])}")
            target[:size] = value
        self.episode_step[size:] = -1
        self._pos, self._size, self._current_step = int(state["pos"]), size, int(state["current_step"])
        self._generator.set_state(state["generator"])
