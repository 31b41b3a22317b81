"""Gymnasium ids of the tasks, registered lazily (entry-point strings: nothing heavy is imported here).

``import vt_robosuite`` runs this module; robosuite/MuJoCo are imported only when an environment is made.
"""

from __future__ import annotations

import gymnasium as gym

NAMESPACE = "vt_robosuite"
MAX_EPISODE_STEPS = 200
#: every robosuite task steps at this rate (Hz): one action, one observation, one recorded frame per step
CONTROL_FREQ = 5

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

#: A plain-language instruction per task: the envs' `task` / `task_description` (what LeRobot's evaluation passes
#: language-conditioned policies) and the `task` of every frame `vt-slac record` stores, so both read the same.
TASK_DESCRIPTIONS: dict[str, str] = {
    "Push-v0": "Push the cube into the circular target region on the table.",
    "DoorOpen-v0": "Hook the door's handle from the side and pull the cabinet door open.",
    "Pick-v0": "Grasp the cube and lift it off the table.",
    "PegInsertion-v0": "Insert the held round peg into the round hole.",
    "ToyReach-v0": "Move the red probe onto the green goal.",
}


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


def task_description(name: str) -> str:
    """The plain-language instruction of a task (short or full id); ValueError if unknown."""
    return TASK_DESCRIPTIONS[full_id(name)[len(NAMESPACE) + 1 :]]


def make(name: str, **kwargs) -> gym.Env:
    """``gym.make("vt_robosuite/<name>", **kwargs)``; accepts the short or the full id."""
    register_envs()
    return gym.make(full_id(name), **kwargs)


register_envs()
