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

    return SLAC(slac_config, int(action_dim), int(wrench_history_len)).to(device)


def _unique_state(module) -> dict:
    """state_dict without aliases (a submodule reachable under two names stores its tensors once), contiguous
    (channels_last conv weights are not), as safetensors requires."""
    state, seen = {}, set()
    for name, tensor in module.state_dict().items():
        key = (tensor.data_ptr(), tuple(tensor.shape), tensor.dtype)
        if tensor.numel() and key in seen:
            continue
        seen.add(key)
        state[name] = tensor.detach().contiguous()
    return state


def save_pretrained_policy(slac, directory: Path) -> None:
    from safetensors.torch import save_file

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    config = {"type": "vt_slac", "action_dim": slac.action_dim, "wrench_history_len": slac.wrench_history_len,
              "slac": dataclasses.asdict(slac.config)}
    (directory / CONFIG_FILE).write_text(json.dumps(config, indent=2, sort_keys=True))
    save_file(_unique_state(slac), str(directory / WEIGHTS_FILE), metadata={"format": "pt"})


def load_pretrained_policy(directory: Path, device: str = "cpu"):
    from safetensors.torch import load_file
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
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"{config_path} is not a vt_slac policy config: {error}") from None
    slac = build_slac(slac_config, config["action_dim"], config["wrench_history_len"], device)
    try:
        state = load_file(str(weights_path), device=str(device))
    except Exception as error:  # safetensors raises several types for a truncated or foreign file
        raise CheckpointError(f"{weights_path} is not a readable safetensors file: {error}") from None
    expected = _unique_state(slac)
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    wrong = sorted(k for k in set(expected) & set(state) if expected[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        raise CheckpointError(
            f"{weights_path} does not match the model that {config_path} describes (encoder "
            f"{slac_config.encoder!r}): {len(missing)} missing tensors {missing[:3]}, {len(unexpected)} unexpected "
            f"{unexpected[:3]}, {len(wrong)} with other shapes {wrong[:3]}")
    slac.load_state_dict(state, strict=False)  # aliases are filled through their first name
    return slac


def policy_encoder(directory: Path) -> str | None:
    config = json.loads((Path(directory) / CONFIG_FILE).read_text())
    return config.get("slac", config).get("encoder")
