"""Scripted experts: plain state-based controllers reading privileged sim state (``env.unwrapped.sim_env``).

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
    return getattr(base, "sim_env", base)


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


class PushExpert(_Expert):
    """Go behind the cube (opposite the target), lower the fingers to the cube's mid-height, push it onto the target."""

    def _act(self, obs):
        from vt_robosuite.envs.push import CUBE_HALF

        task = self.task
        cube, goal, eef = task.box.pos, task.target_pos, task.eef_pos
        to_goal = goal[:2] - cube[:2]
        dist = np.linalg.norm(to_goal)
        u = to_goal / max(dist, 1e-6)
        behind = cube[:2] - u * (CUBE_HALF + 0.03)
        push_z = task.table_offset[2] + 0.022
        safe_z = task.table_offset[2] + CUBE_HALF * 2 + 0.05
        rel = eef[:2] - cube[:2]
        along = float(np.dot(rel, u))  # < 0: behind the cube
        lateral = float(np.linalg.norm(rel - along * u))
        if self.phase == 0:  # over the pre-push point
            target = np.array([behind[0], behind[1], safe_z])
            if np.linalg.norm(eef[:2] - behind) < 0.012:
                self._set_phase(1)
            if eef[2] < safe_z - 0.02 and np.linalg.norm(eef[:2] - behind) > 0.03:
                target = np.array([eef[0], eef[1], safe_z])  # lift before travelling
            return self.toward(target)
        if self.phase == 1:  # down behind the cube
            target = np.array([behind[0], behind[1], push_z])
            if eef[2] < push_z + 0.01:
                self._set_phase(2)
            return self.toward(target)
        # push: aim through the cube at the goal, correcting the lateral offset
        if along > -0.005 or lateral > 0.025:
            self._set_phase(0)
            return self.toward(np.array([eef[0], eef[1], safe_z]))
        aim = goal[:2] - u * (CUBE_HALF + 0.012) + (goal[:2] - cube[:2]) * 0.5
        target = np.array([aim[0], aim[1], push_z])
        return self.toward(target, gain=0.6, max_speed=0.5)


class PickExpert(_Expert):
    """Open over the cube, descend around it, close, lift."""

    def _act(self, obs):
        task = self.task
        cube, eef = task.box.pos, task.eef_pos
        half = task.box.half[2]
        above = cube + np.array([0.0, 0.0, 0.08])
        grasp = cube + np.array([0.0, 0.0, -0.005])
        if self.phase == 0:  # above, open
            if np.linalg.norm(eef - above) < 0.012 and task.gripper_opening > 2 * half + 0.015:
                self._set_phase(1)
            return np.append(self.toward(above), -1.0)
        if self.phase == 1:  # descend
            if np.linalg.norm(eef[:2] - cube[:2]) > 0.02:
                self._set_phase(0)
            if abs(eef[2] - grasp[2]) < 0.006:
                self._set_phase(2)
            return np.append(self.toward(grasp), -1.0)
        if self.phase == 2:  # close
            if self.phase_t >= 8:
                self._set_phase(3)
            return np.append(self.toward(grasp), 1.0)
        # lift; if the cube stayed behind, start over
        if np.linalg.norm(eef - cube) > 0.05:
            self._set_phase(0)
            return np.append(np.zeros(3), -1.0)
        return np.append(self.toward(grasp + np.array([0.0, 0.0, 0.15]), max_speed=0.6), 1.0)


class PegInsertionExpert(_Expert):
    """Align the peg tip over the hole at a safe height, then descend, re-centring on the way."""

    def _act(self, obs):
        task = self.task
        tip, hole, eef = task.peg_tip(), task.hole_top, task.eef_pos
        err = hole[:2] - tip[:2]
        above = hole[2] + 0.015
        if self.phase == 0:  # align above the hole
            target = eef + np.array([err[0], err[1], max(above - tip[2], 0.0)])
            if np.linalg.norm(err) < 0.003 and tip[2] > hole[2]:
                self._set_phase(1)
            return self.toward(target, max_speed=0.6)
        # descend with xy correction
        if np.linalg.norm(err) > 0.008 and tip[2] > hole[2] - 0.005:
            self._set_phase(0)
        target = eef + np.array([err[0], err[1], -0.03])
        return self.toward(target, max_speed=0.4)


EXPERTS = {
    "VTDoorOpen": DoorOpenExpert,
    "VTPush": PushExpert,
    "VTPick": PickExpert,
    "VTPegInsertion": PegInsertionExpert,
}


def make_expert(env, noise: float = 0.0, seed: int | None = None) -> _Expert:
    """The scripted expert of ``env``'s task (a gym env from ``vt_robosuite.make`` or a robosuite task)."""
    task = _task_of(env)
    for cls in type(task).__mro__:
        if cls.__name__ in EXPERTS:
            return EXPERTS[cls.__name__](env, noise=noise, seed=seed)
    raise ValueError(f"no expert for {type(task).__name__}; experts exist for {', '.join(EXPERTS)}")
