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
    schedule asks for it); evaluation envs never use it.

    Only keyword arguments the task's constructor accepts are passed, so the toy task (which has no occluders or
    curriculum) goes through the same path as the robosuite tasks.
    """
    import vt_robosuite
    from vt_robosuite.envs.registration import load, task_spec

    wanted = {"camera_size": camera_size, "curriculum": bool(curriculum)}
    if occlusion is not None:
        wanted["occlusion"] = occlusion
    parameters = inspect.signature(load(task_spec(task).entry_point)).parameters.values()
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        accepted = {p.name for p in parameters}
        if occlusion is not None and "occlusion" not in accepted:
            raise UsageError(f"task {task} has no occlusion setting")
        wanted = {k: v for k, v in wanted.items() if k in accepted}
    if render:
        wanted["render_mode"] = "rgb_array"
    return vt_robosuite.make(task, **wanted)
