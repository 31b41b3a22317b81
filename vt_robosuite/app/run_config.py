"""The resolved configuration of one training run (`run.json` in its folder) and how flags and `--set` build it."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vt_robosuite.app.schedule import Schedule, make_schedule
from vt_robosuite.app.tasks import UsageError, check_occlusion_setting, resolve_encoder, resolve_task

RUN_FILE = "run.json"
FORMAT_VERSION = 1


@dataclass
class RunConfig:
    task: str
    encoder: str
    seed: int
    preset: str
    device: str
    schedule: Schedule
    slac: dict[str, Any]  # every SlacConfig field, resolved
    wandb: bool = False
    format_version: int = FORMAT_VERSION
    init: str | None = None  # the pretrained policy (folder or Hub id) the run started from (`--init`)

    def slac_config(self):
        from vt_slac.config import SlacConfig

        values = {}
        for f in dataclasses.fields(SlacConfig):
            if f.name in self.slac:
                default = getattr(SlacConfig(), f.name)
                value = self.slac[f.name]
                values[f.name] = tuple(value) if isinstance(default, tuple) and isinstance(value, list) else value
        return SlacConfig(**values)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True, default=str)

    @classmethod
    def from_dict(cls, data: dict) -> RunConfig:
        data = dict(data)
        data["schedule"] = Schedule(**data["schedule"])
        return cls(**data)


def slac_defaults() -> dict[str, Any]:
    from vt_slac.config import SlacConfig

    return asdict(SlacConfig())


def build_run_config(
    task: str,
    encoder: str,
    seed: int,
    preset: str,
    device: str,
    steps: int | None = None,
    overrides: list[str] = (),
    wandb: bool = False,
    init: tuple[str, dict] | None = None,
) -> RunConfig:
    """``init``: (the `--init` source, its policy's SlacConfig as a dict): the run takes the policy's model fields
    (``vt_slac.config.MODEL_FIELDS``: its encoder, sizes, image size), which the flags may only repeat."""
    task = resolve_task(task)
    encoder = resolve_encoder(encoder)
    schedule = make_schedule(preset, task)
    slac = slac_defaults()
    unknown = set(schedule.slac_overrides) - set(slac)
    if unknown:
        raise UsageError(f"preset {preset!r} overrides SlacConfig fields that do not exist: {sorted(unknown)}")
    slac.update(schedule.slac_overrides)
    slac["encoder"] = encoder
    config = RunConfig(task, encoder, int(seed), preset, device, schedule, slac, wandb)
    user_set_image = apply_overrides(config, overrides)
    if init is not None:
        _take_model_fields(config, *init, overrides)
        user_set_image = True
    if steps is not None:
        config.schedule.total_env_steps = steps
    # the env's camera and the model's input are one size: --set image_size (or --init's policy) sets the camera,
    # else the schedule's camera_size sets the model's
    if user_set_image:
        config.schedule.camera_size = int(config.slac["image_size"])
    else:
        config.slac["image_size"] = config.schedule.camera_size
    validate(config)
    return config


def _take_model_fields(config: RunConfig, source: str, policy: dict, overrides: list[str]) -> None:
    from vt_slac.config import MODEL_FIELDS

    given = {override_field(item) for item in overrides or ()}
    def same(a, b) -> bool:  # tuples and lists alike (a config read back from JSON holds lists)
        return json.dumps(a) == json.dumps(b)

    conflicts = [f"--set {name}={config.slac[name]!r}" for name in MODEL_FIELDS
                 if name in given and not same(config.slac[name], policy[name])]
    if "camera_size" in given and config.schedule.camera_size != policy["image_size"]:
        conflicts.append(f"--set camera_size={config.schedule.camera_size}")
    if config.encoder != policy["encoder"]:
        conflicts.append(f"--encoder {config.encoder}")
    if conflicts:
        shown = ", ".join(f"{name}={policy[name]!r}" for name in MODEL_FIELDS)
        raise UsageError(f"--init {source}: {'; '.join(conflicts)} differ from the policy, whose weights fix its "
                         f"model ({shown}); leave them out")
    for name in MODEL_FIELDS:
        config.slac[name] = policy[name]
    config.init = source


def validate(config: RunConfig) -> None:
    s = config.schedule
    for name in ("total_env_steps", "update_every", "eval_every_episodes", "eval_episodes", "checkpoint_every_steps",
                 "keep_checkpoints", "replay_capacity", "camera_size"):
        if getattr(s, name) <= 0:
            raise UsageError(f"{name} must be positive, got {getattr(s, name)}")
    for name in ("initial_random_steps", "pretrain_model_updates", "model_updates_per_round",
                 "actor_critic_updates_per_round", "baseline_episodes"):
        if getattr(s, name) < 0:
            raise UsageError(f"{name} must be >= 0, got {getattr(s, name)}")
    for name in ("curriculum", "video"):
        if not isinstance(getattr(s, name), bool):
            raise UsageError(f"{name} must be true or false, got {getattr(s, name)!r}")
    if s.eval_stochastic_episodes is not None and not s.eval_stochastic_episodes >= 0:
        raise UsageError(f"eval_stochastic_episodes must be >= 0 or none, got {s.eval_stochastic_episodes}")
    if s.checkpoint_every_minutes is not None and not s.checkpoint_every_minutes > 0:
        raise UsageError(f"checkpoint_every_minutes must be positive or none, got {s.checkpoint_every_minutes}")
    if not s.demo_noise >= 0:
        raise UsageError(f"demo_noise must be >= 0, got {s.demo_noise}")
    from vt_robosuite.envs.occluders import DEFAULT_OCCLUSION, OCCLUSION_LEVELS

    if s.occlusion not in OCCLUSION_LEVELS:
        raise UsageError(f"occlusion must be one of {', '.join(OCCLUSION_LEVELS)}, got {s.occlusion!r}")
    if s.occlusion != DEFAULT_OCCLUSION:
        check_occlusion_setting(config.task)
    from vt_robosuite.app.demos import parse_demos

    parse_demos(s.demos, config.task)
    if config.slac.get("encoder", config.encoder) != config.encoder:
        raise UsageError(f"--set encoder={config.slac['encoder']} conflicts with --encoder {config.encoder}; use --encoder")
    from vt_slac.config import SlacConfig

    try:  # the learning core's own checks, before anything is written
        SlacConfig.from_dict(dict(config.slac))
    except (TypeError, ValueError) as error:
        raise UsageError(f"{error} (change it with --set FIELD=VALUE)") from None


def override_keys(config: RunConfig) -> list[str]:
    schedule_keys = [f.name for f in dataclasses.fields(Schedule) if f.name != "slac_overrides"]
    return [f"schedule.{k}" for k in schedule_keys] + [f"slac.{k}" for k in config.slac if k != "encoder"]


def override_field(item: str) -> str:
    """The field a `--set key=value` names, without its section: "schedule.demos=none" -> "demos"."""
    return item.partition("=")[0].strip().rpartition(".")[2]


def apply_overrides(config: RunConfig, overrides: list[str]) -> bool:
    """Apply `key=value` strings (bare field name, or `schedule.x` / `slac.x` to disambiguate).

    Returns whether the user set the SlacConfig image size (then the env's camera follows it).
    """
    user_set_image = False
    schedule_keys = {f.name for f in dataclasses.fields(Schedule)} - {"slac_overrides"}
    for item in overrides or ():
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--set expects key=value, got {item!r}")
        section, _, name = key.rpartition(".")
        if section not in ("", "schedule", "slac"):
            raise UsageError(f"--set {key}: unknown section {section!r}; use schedule.<field> or slac.<field>")
        in_schedule = name in schedule_keys and section in ("", "schedule")
        in_slac = name in config.slac and section in ("", "slac")
        if not (in_schedule or in_slac):
            raise UsageError(f"--set {key}: unknown field; valid keys: {', '.join(override_keys(config))}")
        if in_schedule and in_slac and not section:
            raise UsageError(f"--set {key} is ambiguous: write schedule.{name} or slac.{name}")
        if name == "encoder":
            raise UsageError("choose the encoder with --encoder, not --set")
        optional = _optional_fields(Schedule if in_schedule else None)
        if raw.strip().lower() in ("none", "null") and name in optional:
            value = None
        else:
            value = parse_value(getattr(config.schedule, name) if in_schedule else config.slac[name], raw, key)
        if in_schedule:
            setattr(config.schedule, name, value)
        else:
            config.slac[name] = value
            user_set_image |= name == "image_size"
    return user_set_image


def _optional_fields(cls) -> set[str]:
    """Fields of `cls` (default: SlacConfig) whose type admits None, so `--set x=none` may clear them."""
    if cls is None:
        from vt_slac.config import SlacConfig as cls
    return {f.name for f in dataclasses.fields(cls) if "None" in str(f.type)}


def parse_value(current: Any, raw: str, key: str) -> Any:
    """Parse `raw` as the type of the field's current value (bool, int, float, str, sequence, dict)."""
    raw = raw.strip()
    try:
        if isinstance(current, bool):
            lowered = raw.lower()
            if lowered in ("1", "true", "yes", "on"):
                return True
            if lowered in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if isinstance(current, int):
            number = float(raw.replace("_", ""))  # accepts 1e4 and 10_000
            if not number.is_integer():
                raise ValueError
            return int(number)
        if isinstance(current, float):
            return float(raw)
        if isinstance(current, (list, tuple)):
            value = json.loads(raw) if raw.startswith("[") else [json.loads(v) for v in raw.split(",") if v.strip()]
            return type(current)(value)
        if isinstance(current, dict):
            return dict(json.loads(raw))
        if isinstance(current, str):
            return raw
        return json.loads(raw)
    except (ValueError, TypeError, json.JSONDecodeError):
        raise UsageError(f"--set {key}={raw}: expected a {type(current).__name__} (current value {current!r})") from None


def default_run_dir(config: RunConfig, root: Path = Path("runs")) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{config.task}-{config.encoder}-s{config.seed}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def write_run_config(config: RunConfig, run_dir: Path) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / f".{RUN_FILE}.tmp"
    tmp.write_text(config.to_json())
    os.replace(tmp, run_dir / RUN_FILE)


def read_run_config(run_dir: Path) -> RunConfig:
    path = Path(run_dir) / RUN_FILE
    if not path.is_file():
        raise UsageError(f"{run_dir} is not a vt-slac run folder (no {RUN_FILE})")
    try:
        return RunConfig.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, TypeError, KeyError) as error:
        raise UsageError(f"{path} is not a valid run config: {error}") from None


def check_resume_flags(stored: RunConfig, *, task=None, encoder=None, seed=None, preset=None, overrides=()) -> None:
    """Flags given with --resume must agree with the run being resumed (only --steps and --device may change)."""
    conflicts = []
    if task is not None and resolve_task(task) != stored.task:
        conflicts.append(f"--task {task} (run has {stored.task})")
    if encoder is not None and encoder != stored.encoder:
        conflicts.append(f"--encoder {encoder} (run has {stored.encoder})")
    if seed is not None and int(seed) != stored.seed:
        conflicts.append(f"--seed {seed} (run has {stored.seed})")
    if preset is not None and preset != stored.preset:
        conflicts.append(f"--preset {preset} (run has {stored.preset})")
    if overrides:
        probe = RunConfig.from_dict(json.loads(stored.to_json()))
        apply_overrides(probe, list(overrides))
        if asdict(probe) != asdict(stored):
            conflicts.append(f"--set {' '.join(overrides)} changes the stored config")
    if conflicts:
        raise UsageError("--resume: these flags conflict with the run being resumed: " + "; ".join(conflicts)
                         + ". Only --steps and --device may change on resume; nothing was written.")
