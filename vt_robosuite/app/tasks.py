"""Task and encoder names the app accepts, and how it builds training / evaluation environments."""

from __future__ import annotations

import inspect


class UsageError(ValueError):
    """Bad input from the user; the CLI prints the message and exits with status 2."""


def valid_tasks() -> tuple[str, ...]:
    """Every task of the registry (``vt_robosuite.envs.registration.TASKS``), short ids."""
    from vt_robosuite.envs.registration import TASKS

    return tuple(TASKS)


def resolve_task(name: str) -> str:
    """Short task name ("DoorOpen-v0") from a short or namespaced name; unknown names list the valid ones."""
    from vt_robosuite.envs.registration import short_id

    try:
        return short_id(name)
    except ValueError:
        raise UsageError(f"unknown task {name!r}; valid tasks: {', '.join(valid_tasks())}") from None


def valid_encoders() -> tuple[str, ...]:
    """The names of the learning core's encoder registry."""
    from vt_slac.encoders import REGISTRY

    return tuple(REGISTRY)


def resolve_encoder(name: str) -> str:
    encoders = valid_encoders()
    if name not in encoders:
        raise UsageError(f"unknown encoder {name!r}; valid encoders: {', '.join(encoders)}")
    return name


def make_env(task: str, *, camera_size: int, curriculum: bool = False, occlusion: str | None = None,
             render: bool = False):
    """A task's gymnasium env. ``curriculum``: DoorOpen's episodes start partly open (training only, when the
    schedule asks for it); evaluation envs never use it. ``occlusion``: a level of ``envs/occluders.py`` (None: the
    task's default, no occluders).

    Only keyword arguments the task's constructor accepts are passed, so the toy task (which has no occluders or
    curriculum) goes through the same path as the robosuite tasks.
    """
    import vt_robosuite
    from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION

    wanted = {"camera_size": camera_size, "curriculum": bool(curriculum)}
    if occlusion not in (None, DEFAULT_OCCLUSION):
        check_occlusion_setting(task)
    if occlusion is not None:
        wanted["occlusion"] = occlusion
    wanted = {k: v for k, v in wanted.items() if task_takes(task, k)}
    if render:
        wanted["render_mode"] = "rgb_array"
    return vt_robosuite.make(task, **wanted)


def task_takes(task: str, argument: str) -> bool:
    """Whether the task's constructor takes the keyword ``argument`` (the toy task has no occluders or curriculum)."""
    from vt_robosuite.envs.registration import load, task_spec

    parameters = inspect.signature(load(task_spec(task).entry_point)).parameters.values()
    return any(p.kind is inspect.Parameter.VAR_KEYWORD or p.name == argument for p in parameters)


def check_occlusion_setting(task: str) -> None:
    """A UsageError unless the task has occluders to set (then only the default level, none, applies to it)."""
    from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION

    if not task_takes(task, "occlusion"):
        raise UsageError(f"task {task} has no occlusion setting (it takes only occlusion={DEFAULT_OCCLUSION})")
