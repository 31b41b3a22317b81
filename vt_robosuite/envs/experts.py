"""Scripted experts: plain state-based controllers reading privileged sim state (``env.unwrapped.task``).

``make_expert(env)`` returns an object with ``reset()`` (call it after each ``env.reset``) and
``act(obs) -> np.ndarray`` (float32, in the env's action space). ``noise`` adds Gaussian action noise (seeded by
``seed``) for more varied demonstrations. Success rates: see docs/envs.md (``benchmarks/expert_success.py``).
"""

from __future__ import annotations

import numpy as np

OSC_STEP = 0.05  # m of goal motion per unit action (robosuite OSC_POSITION output_max)


def _task_of(env):
    """The robosuite task behind a gym env (wrapped or not), or the task itself."""
    base = getattr(env, "unwrapped", env)
    return getattr(base, "task", base)


class _Expert:
    def __init__(self, env, noise: float = 0.0, seed: int | None = None):
        self.env = env
        self.noise = float(noise)
        self._rng = np.random.default_rng(seed)
        self.reset()

    @property
    def task(self):
        return _task_of(self.env)

    def reset(self) -> None:
        self.phase = 0
        self.t = 0
        self.phase_t = 0

    def _set_phase(self, p: int) -> None:
        if p != self.phase:
            self.phase, self.phase_t = p, 0

    def toward(self, target, gain: float = 1.0, max_speed: float = 1.0) -> np.ndarray:
        delta = (np.asarray(target) - self.task.eef_pos) / OSC_STEP * gain
        return np.clip(delta, -max_speed, max_speed)

    def act(self, obs=None) -> np.ndarray:
        a = np.asarray(self._act(obs), dtype=np.float64)
        self.t += 1
        self.phase_t += 1
        if self.noise > 0:
            a = a + self._rng.normal(0.0, self.noise, size=a.shape)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def _act(self, obs):
        raise NotImplementedError


class DoorOpenExpert(_Expert):
    """Over the hook point -> down into the gap behind the bar -> pull along the door's arc."""

    def _act(self, obs):
        from vt_robosuite.envs.door_open import HOOK_LOCAL

        task = self.task
        hook = task.hook_pos
        eef = task.eef_pos
        if self.phase == 0:  # above the gap behind the bar
            target = hook + np.array([0.0, 0.0, 0.06])
            if np.linalg.norm(eef - target) < 0.012:
                self._set_phase(1)
            return self.toward(target)
        if self.phase == 1:  # down into the gap
            if np.linalg.norm(eef[:2] - hook[:2]) > 0.02:  # knocked off: go back up
                self._set_phase(0)
            if abs(eef[2] - hook[2]) < 0.008:
                self._set_phase(2)
            return self.toward(hook)
        # pull: aim at the hook point further along the arc
        if eef[2] > hook[2] + 0.03 or np.linalg.norm(eef[:2] - hook[:2]) > 0.05:
            self._set_phase(0)  # lost the handle
        target = task.door_point(HOOK_LOCAL, task.door_angle + 0.3)
        return self.toward(target)


EXPERTS = {
    "VTDoorOpen": DoorOpenExpert,
}


def _register_more():
    # the other experts are defined below this table; kept in one place for make_expert
    pass


def make_expert(env, noise: float = 0.0, seed: int | None = None) -> _Expert:
    """The scripted expert of ``env``'s task (a gym env from ``vt_robosuite.make`` or a robosuite task)."""
    task = _task_of(env)
    for cls in type(task).__mro__:
        if cls.__name__ in EXPERTS:
            return EXPERTS[cls.__name__](env, noise=noise, seed=seed)
    raise ValueError(f"no expert for {type(task).__name__}; experts exist for {', '.join(EXPERTS)}")
