"""Gymnasium ids of the tasks, registered lazily (entry-point strings: nothing heavy is imported here).

``import vt_robosuite`` runs this module; robosuite/MuJoCo are imported only when an environment is made.
"""

from __future__ import annotations

import gymnasium as gym

NAMESPACE = "vt_robosuite"
MAX_EPISODE_STEPS = 200

#: The four robosuite tasks (short names; the gym ids are ``vt_robosuite/<name>``).
TASK_IDS: tuple[str, ...] = ("Push-v0", "DoorOpen-v0", "Pick-v0", "PegInsertion-v0")

# short name -> (entry point, kwargs, max_episode_steps)
_SPECS: dict[str, tuple[str, dict, int]] = {
    "Push-v0": ("vt_robosuite.envs.gym_env:VTRobosuiteEnv", {"task": "Push"}, MAX_EPISODE_STEPS),
    "DoorOpen-v0": ("vt_robosuite.envs.gym_env:VTRobosuiteEnv", {"task": "DoorOpen"}, MAX_EPISODE_STEPS),
    "Pick-v0": ("vt_robosuite.envs.gym_env:VTRobosuiteEnv", {"task": "Pick"}, MAX_EPISODE_STEPS),
    "PegInsertion-v0": ("vt_robosuite.envs.gym_env:VTRobosuiteEnv", {"task": "PegInsertion"}, MAX_EPISODE_STEPS),
    "ToyReach-v0": ("vt_robosuite.envs.toy_reach:ToyReachEnv", {}, 50),
}
ALL_IDS: tuple[str, ...] = tuple(_SPECS)


def register_envs() -> None:
    """Register every id with gymnasium (idempotent)."""
    for name, (entry_point, kwargs, steps) in _SPECS.items():
        env_id = f"{NAMESPACE}/{name}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs), max_episode_steps=steps)


def full_id(name: str) -> str:
    """``"DoorOpen-v0"`` or ``"vt_robosuite/DoorOpen-v0"`` -> ``"vt_robosuite/DoorOpen-v0"``; ValueError if unknown."""
    short = name[len(NAMESPACE) + 1 :] if isinstance(name, str) and name.startswith(NAMESPACE + "/") else name
    if short not in _SPECS:
        valid = ", ".join(ALL_IDS)
        raise ValueError(
            f"unknown vt_robosuite environment {name!r}; valid names: {valid} "
            f"(optionally prefixed with '{NAMESPACE}/')"
        )
    return f"{NAMESPACE}/{short}"


def make(name: str, **kwargs) -> gym.Env:
    """``gym.make("vt_robosuite/<name>", **kwargs)``; accepts the short or the full id."""
    register_envs()
    return gym.make(full_id(name), **kwargs)


register_envs()
