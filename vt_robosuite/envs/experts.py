"""Scripted experts: plain state-based controllers reading privileged sim state (``env.unwrapped.sim_env``).

``make_expert(env)`` returns an object with ``reset()`` (call it after each ``env.reset``) and
``act(obs) -> np.ndarray`` (float32, in the env's action space). ``noise`` adds Gaussian action noise (seeded by
``seed``) for more varied demonstrations. Success rates: see docs/envs.md (``benchmarks/expert_success.py``).
"""

from __future__ import annotations

import numpy as np

ACTION_STEP = 0.06  # m of target offset per unit action (vt_robosuite.envs.controller.ACTION_STEP; a test checks)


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
        delta = (np.asarray(target) - self.task.eef_pos) / ACTION_STEP * gain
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
    """Beside the handle's slot (hinge side) -> sideways into the slot -> pull along the door's arc.

    The phases are decided in the horizontal plane: the handle is as tall as the door, so a hand anywhere in the
    workspace's height band hooks it once it is in the slot. A phase acts from the step that enters it. (A
    policy that imitates an expert which pauses at a phase change, or which keeps aiming at one height of the
    slot, meets states where the demonstrations disagree or stop; their average, a pull too weak for the hinge's
    friction, is a fixed point where a deterministic policy stalls.)
    """

    def _act(self, obs):
        from vt_robosuite.envs.door_open import FLANGE_Y, HOOK_LOCAL, LIP_WIDTH

        task = self.task
        eef, angle = task.eef_pos, task.door_angle
        entry = task.door_point((HOOK_LOCAL[0], FLANGE_Y - LIP_WIDTH - 0.03, HOOK_LOCAL[2]))
        hook = task.hook_pos

        def apart(point) -> float:
            return float(np.linalg.norm((eef - point)[:2]))

        if self.phase == 0 and apart(entry) < 0.01:  # in line with the slot, beside it
            self._set_phase(1)
        if self.phase == 1 and apart(hook) < 0.01:  # in the slot, against the flange
            self._set_phase(2)
        if self.phase == 2 and apart(hook) > 0.03:  # lost the handle
            self._set_phase(0)
        if self.phase == 0:
            return self.toward(entry)
        if self.phase == 1:  # sideways into the slot
            return self.toward(hook)
        return self.toward(task.door_point(HOOK_LOCAL, angle + 0.25), max_speed=0.7)


class PushExpert(_Expert):
    """In the table plane (the workspace is 2.5 cm tall): get behind the cube (going round it if needed), then push
    it onto the target, correcting the lateral offset."""

    def _act(self, obs):
        from vt_robosuite.envs.push import CUBE_HALF

        task = self.task
        cube, goal, eef = task.box.pos[:2], task.target_pos[:2], task.eef_pos
        z = task.table_offset[2] + 0.02
        to_goal = goal - cube
        u = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        n = np.array([-u[1], u[0]])
        rel = eef[:2] - cube
        along, lateral = float(rel @ u), float(rel @ n)
        behind = cube - u * (CUBE_HALF + 0.03)
        if self.phase == 0:  # get behind the cube
            if along > -(CUBE_HALF + 0.015):  # beside or in front of it: go round on the hand's side
                side = 1.0 if lateral >= 0 else -1.0
                target = cube + n * side * (CUBE_HALF + 0.06) - u * (CUBE_HALF + 0.03)
            else:
                target = behind
            if np.linalg.norm(eef[:2] - behind) < 0.01:
                self._set_phase(1)
            return self.toward(np.array([target[0], target[1], z]), max_speed=0.6)
        if along > -0.005 or abs(lateral) > 0.02:  # lost the cube
            self._set_phase(0)
        aim = cube + u * 0.04 - n * lateral * 1.5
        return self.toward(np.array([aim[0], aim[1], z]), max_speed=0.5)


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


def make_expert(env, noise: float = 0.0, seed: int | None = None) -> _Expert:
    """The scripted expert of ``env``'s task (a gym env from ``vt_robosuite.make`` or a robosuite task), as the
    task registry (``registration.TASKS``) names it."""
    from vt_robosuite.envs.registration import TASKS, load

    experts = {spec.robosuite_class: spec.expert for spec in TASKS.values() if spec.robosuite_class and spec.expert}
    task = _task_of(env)
    for cls in type(task).__mro__:
        expert = experts.get(f"{cls.__module__}:{cls.__name__}")
        if expert is not None:
            return load(expert)(env, noise=noise, seed=seed)
    known = ", ".join(name.rpartition(":")[2] for name in experts)
    raise ValueError(f"no expert for {type(task).__name__}; experts exist for {known}")
