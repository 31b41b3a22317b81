"""Task and encoder names the app accepts, and how it builds training / evaluation environments."""

from __future__ import annotations

import inspect

TOY_TASK = "ToyReach-v0"
ENCODERS = ("fusion", "vtt", "poe", "concat")


class UsageError(ValueError):
    """Bad input from the user; the CLI prints the message and exits with status 2."""


def valid_tasks() -> tuple[str, ...]:
    import vt_robosuite

    return tuple(vt_robosuite.TASK_IDS) + (TOY_TASK,)


def resolve_task(name: str) -> str:
    """Short task name ("DoorOpen-v0") from a short or namespaced name; unknown names list the valid ones."""
    short = name.split("/", 1)[1] if name.startswith("vt_robosuite/") else name
    tasks = valid_tasks()
    if short not in tasks:
        raise UsageError(f"unknown task {name!r}; valid tasks: {', '.join(tasks)}")
    return short


def resolve_encoder(name: str) -> str:
    encoders = valid_encoders()
    if name not in encoders:
        raise UsageError(f"unknown encoder {name!r}; valid encoders: {', '.join(encoders)}")
    return name


def valid_encoders() -> tuple[str, ...]:
    """The learning core's registry when it exposes one, else the four encoders of the contract."""
    try:
        from vt_slac import encoders as registry
    except ImportError:
        return ENCODERS
    for attribute in ("ENCODERS", "ENCODER_NAMES", "REGISTRY"):
        names = getattr(registry, attribute, None)
        if names:
            return tuple(names)
    return ENCODERS


def make_env(task: str, *, train: bool, camera_size: int, occlusion: str | None = None, render: bool = False):
    """A task's gymnasium env. Training envs use the curriculum (DoorOpen starts partly open); eval envs never do.

    Only keyword arguments the task's constructor accepts are passed, so the toy task (which has no occluders or
    curriculum) goes through the same path as the robosuite tasks.
    """
    import gymnasium as gym

    import vt_robosuite

    env_id = f"vt_robosuite/{task}"
    wanted = {"camera_size": camera_size, "curriculum": bool(train)}
    if occlusion is not None:
        wanted["occlusion"] = occlusion
    if render:
        wanted["render_mode"] = "rgb_array"
    accepted = _accepted_kwargs(env_id)
    if occlusion is not None and accepted is not None and "occlusion" not in accepted:
        raise UsageError(f"task {task} has no occlusion setting")
    kwargs = {k: v for k, v in wanted.items() if accepted is None or k in accepted or k == "render_mode"}
    if task == TOY_TASK:
        return gym.make(env_id, **kwargs)
    return vt_robosuite.make(task, **kwargs)


def _accepted_kwargs(env_id: str) -> set[str] | None:
    """Constructor keyword names of a registered env, or None when they cannot be read (then pass everything)."""
    import gymnasium as gym

    spec = gym.spec(env_id)
    entry = spec.entry_point
    if isinstance(entry, str):
        module_name, _, attr = entry.partition(":")
        import importlib

        entry = getattr(importlib.import_module(module_name), attr)
    try:
        parameters = inspect.signature(entry).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        return None
    return {p.name for p in parameters}
