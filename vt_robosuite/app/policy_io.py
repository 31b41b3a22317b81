"""Build, save and load the policy. The one place that knows how the learning core becomes a LeRobot policy."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from vt_robosuite.app.checkpoint import CheckpointError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


def build_slac(slac_config, action_dim: int, wrench_history_len: int, device: str):
    from vt_slac.algorithm import SLAC

    slac = SLAC(slac_config, action_dim, wrench_history_len).to(device)
    # Remember the shapes the module was built for; saving needs them to write a self-contained config.
    slac.vt_shapes = {"action_dim": int(action_dim), "wrench_history_len": int(wrench_history_len)}
    return slac


def save_pretrained_policy(slac, directory: Path) -> None:
    from safetensors.torch import save_model

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    config = {"type": "vt_slac", **slac.vt_shapes, "slac": dataclasses.asdict(slac.config)}
    (directory / CONFIG_FILE).write_text(json.dumps(config, indent=2, sort_keys=True))
    save_model(slac, str(directory / WEIGHTS_FILE))


def load_pretrained_policy(directory: Path, device: str = "cpu"):
    from safetensors.torch import load_model
    from vt_slac.config import SlacConfig

    directory = Path(directory)
    config_path, weights_path = directory / CONFIG_FILE, directory / WEIGHTS_FILE
    for path in (config_path, weights_path):
        if not path.is_file():
            raise CheckpointError(f"policy file {path} is missing")
    try:
        config = json.loads(config_path.read_text())
        fields = {f.name for f in dataclasses.fields(SlacConfig)}
        slac_config = SlacConfig(**{k: v for k, v in config["slac"].items() if k in fields})
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise CheckpointError(f"{config_path} is not a vt_slac policy config: {error}") from None
    slac = build_slac(slac_config, config["action_dim"], config["wrench_history_len"], device)
    try:
        load_model(slac, str(weights_path), device=str(device))
    except Exception as error:  # safetensors raises several types for truncated files or shape mismatches
        raise CheckpointError(f"{weights_path} does not match {config_path}: {error}") from None
    return slac


def policy_encoder(directory: Path) -> str | None:
    config = json.loads((Path(directory) / CONFIG_FILE).read_text())
    return config.get("slac", config).get("encoder")
