"""The live view of a training run: a tqdm bar over env steps that names the phase and shows updates per second and
the last evaluation's success rate; messages print above the bar, or plainly when the bar is off (--no-progress)."""

from __future__ import annotations

import time


class Progress:
    def __init__(self, total_steps: int, steps_done: int, updates_done: int, enabled: bool = True):
        from tqdm import tqdm

        self.enabled = enabled
        self._bar = tqdm(total=total_steps, initial=steps_done, unit="step", disable=not enabled, dynamic_ncols=True,
                         smoothing=0.05)
        self._started, self._updates_at_start = time.monotonic(), updates_done

    def phase(self, name: str) -> None:
        self._bar.set_description(name)

    def step(self) -> None:
        self._bar.update(1)

    def show(self, phase: str, updates_done: int, eval_success: float | None) -> None:
        """The phase, the update rate since this command started, and the last evaluation's success rate."""
        rate = (updates_done - self._updates_at_start) / max(1e-6, time.monotonic() - self._started)
        self._bar.set_description(phase)
        self._bar.set_postfix({"upd/s": f"{rate:.1f}", "eval": "-" if eval_success is None else f"{eval_success:.2f}"},
                              refresh=False)
        self._bar.refresh()

    def print(self, message: str) -> None:
        self._bar.write(message) if self.enabled else print(message, flush=True)

    def close(self) -> None:
        self._bar.close()
