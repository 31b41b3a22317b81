"""The task registry: one table, ``TASKS``, that every list of tasks in the project reads.

Each row is a ``TaskSpec``: the gymnasium entry point, the robosuite class and scripted expert (robosuite tasks), the
plain-language instruction and the observation and action shapes. The gymnasium ids (``vt_robosuite/<name>``),
``vt_robosuite.envs.tasks`` (robosuite's registration), ``experts.make_expert``, the LeRobot env type and the
``vt-slac`` app all look tasks up here, so a new task is one row plus its own module (docs/ARCHITECTURE.md).

Everything is named by "module:attribute" strings: ``import vt_robosuite`` runs this module and must stay cheap;
robosuite and MuJoCo are imported only when an environment is made.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

import gymnasium as gym

NAMESPACE = "vt_robosuite"
MAX_EPISODE_STEPS = 200
#: every robosuite task steps at this rate (Hz): one action, one observation, one recorded frame per step
CONTROL_FREQ = 5
#: K: wrist wrench samples per control step of the robosuite tasks (``wrench_history`` rows), spread evenly over
#: the physics steps (envs/base.py)
WRENCH_SAMPLES = 25
_GYM_ROBOSUITE = "vt_robosuite.envs.gym_env:VTRobosuiteEnv"


@dataclass(frozen=True)
class TaskSpec:
    """One task. ``camera_size``, ``wrench_history_len`` and ``action_dim`` are the env's defaults (what a LeRobot
    config or a dataset check needs without building the env; tests check them against the built envs)."""

    entry_point: str  # "module:Class" of the gymnasium env
    description: str  # the instruction: the env's `task` / `task_description`, recorded frames' `task`
    action_dim: int
    camera_size: int = 84
    wrench_history_len: int = WRENCH_SAMPLES
    max_episode_steps: int = MAX_EPISODE_STEPS
    kwargs: dict = field(default_factory=dict)  # passed by gym.make to the entry point
    robosuite_class: str | None = None  # "module:Class" of a robosuite task (None: not a robosuite task)
    expert: str | None = None  # "module:Class" of its scripted expert (envs/experts.py)

    @property
    def shapes(self) -> tuple[int, int, int]:
        """(camera size, wrench history length K, action dim)."""
        return self.camera_size, self.wrench_history_len, self.action_dim


def _robosuite_task(name: str, module: str, description: str, action_dim: int = 3) -> TaskSpec:
    return TaskSpec(entry_point=_GYM_ROBOSUITE, description=description, action_dim=action_dim,
                    kwargs={"task": name}, robosuite_class=f"vt_robosuite.envs.{module}:VT{name}",
                    expert=f"vt_robosuite.envs.experts:{name}Expert")


#: short name -> task; the gym ids are ``vt_robosuite/<short name>``
TASKS: dict[str, TaskSpec] = {
    "Push-v0": _robosuite_task("Push", "push", "Push the cube into the circular target region on the table."),
    "DoorOpen-v0": _robosuite_task("DoorOpen", "door_open",
                                   "Hook the door's handle from the side and pull the cabinet door open."),
    "Pick-v0": _robosuite_task("Pick", "pick", "Grasp the cube and lift it off the table.", action_dim=4),
    "PegInsertion-v0": _robosuite_task("PegInsertion", "peg_insertion", "Insert the held round peg into the round hole."),
    "ToyReach-v0": TaskSpec(entry_point="vt_robosuite.envs.toy_reach:ToyReachEnv",
                            description="Move the red probe onto the green goal.", action_dim=2, camera_size=64,
                            wrench_history_len=5, max_episode_steps=50),
}

#: The four robosuite tasks of the benchmark (the public ``vt_robosuite.TASK_IDS``).
TASK_IDS: tuple[str, ...] = tuple(name for name, spec in TASKS.items() if spec.robosuite_class)


def short_id(name: str) -> str:
    """``"DoorOpen-v0"`` or ``"vt_robosuite/DoorOpen-v0"`` -> ``"DoorOpen-v0"``; ValueError naming the valid ones."""
    short = name[len(NAMESPACE) + 1 :] if isinstance(name, str) and name.startswith(NAMESPACE + "/") else name
    if short not in TASKS:
        raise ValueError(f"unknown vt_robosuite environment {name!r}; valid names: {', '.join(TASKS)} "
                         f"(optionally prefixed with '{NAMESPACE}/')")
    return short


def full_id(name: str) -> str:
    """``"DoorOpen-v0"`` or ``"vt_robosuite/DoorOpen-v0"`` -> ``"vt_robosuite/DoorOpen-v0"``; ValueError if unknown."""
    return f"{NAMESPACE}/{short_id(name)}"


def task_spec(name: str) -> TaskSpec:
    """The registry row of a task (short or full id); ValueError if unknown."""
    return TASKS[short_id(name)]


def task_description(name: str) -> str:
    """The plain-language instruction of a task (short or full id); ValueError if unknown."""
    return task_spec(name).description


def load(reference: str):
    """The object a "module:attribute" string names (importing the module)."""
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


def register_envs() -> None:
    """Register every task's id with gymnasium (idempotent)."""
    for name, spec in TASKS.items():
        env_id = f"{NAMESPACE}/{name}"
        if env_id not in gym.registry:
            # no PassiveEnvChecker: after one failed first reset (a bad seed) it breaks every later step with a
            # TypeError of its own; tests/test_envs.py runs gymnasium's full check_env on every task instead
            gym.register(id=env_id, entry_point=spec.entry_point, kwargs=dict(spec.kwargs),
                         max_episode_steps=spec.max_episode_steps, disable_env_checker=True)


def make(name: str, **kwargs) -> gym.Env:
    """``gym.make("vt_robosuite/<name>", **kwargs)``; accepts the short or the full id."""
    register_envs()
    return gym.make(full_id(name), **kwargs)


register_envs()
