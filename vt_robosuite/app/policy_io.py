"""Build, save and load the policy: the learning core (`vt_slac.SLAC`) stored as the LeRobot plugin's
`VTSlacPolicy` (`config.json` + `model.safetensors`), so a vt-slac checkpoint runs in `lerobot-eval` as it is."""

from __future__ import annotations

import json
from pathlib import Path

from vt_robosuite.app.checkpoint import CheckpointError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


def build_slac(slac_config, action_dim: int, wrench_history_len: int, device: str):
    from vt_slac.algorithm import SLAC

    return SLAC(slac_config, int(action_dim), int(wrench_history_len)).to(device)


def _policy_for(slac):
    """The VTSlacPolicy wrapping `slac` (made once per module and cached outside its module tree)."""
    policy = slac.__dict__.get("_vt_policy")
    if policy is None or policy.slac is not slac:
        from lerobot_policy_vt_slac.configuration_vt_slac import VTSlacConfig
        from lerobot_policy_vt_slac.modeling_vt_slac import VTSlacPolicy

        config = VTSlacConfig.from_slac_config(slac.config, device=str(slac.device))
        config.set_default_features(action_dim=slac.action_dim, wrench_history_len=slac.wrench_history_len)
        policy = VTSlacPolicy.from_slac(slac, config.input_features, config.output_features)
        object.__setattr__(slac, "_vt_policy", policy)  # not a submodule: keeps slac's state_dict unchanged
    return policy


def save_pretrained_policy(slac, directory: Path) -> None:
    _policy_for(slac).save_pretrained(Path(directory))


def load_pretrained_policy(directory: Path, device: str = "cpu"):
    """The SLAC module of a pretrained folder. `VTSlacPolicy.from_pretrained` loads strictly (it refuses weights
    of another architecture than config.json describes, naming the tensors); its errors become CheckpointError."""
    from lerobot_policy_vt_slac.modeling_vt_slac import VTSlacPolicy

    directory = Path(directory)
    config_path, weights_path = directory / CONFIG_FILE, directory / WEIGHTS_FILE
    for path in (config_path, weights_path):
        if not path.is_file():
            raise CheckpointError(f"policy file {path} is missing")
    from safetensors import safe_open

    try:
        with safe_open(str(weights_path), framework="pt"):
            pass
    except Exception as error:  # safetensors raises several types for a truncated or foreign file
        raise CheckpointError(f"{weights_path} is not a readable safetensors file: {error}") from None
    try:
        encoder = json.loads(config_path.read_text()).get("encoder")
    except (json.JSONDecodeError, AttributeError) as error:
        raise CheckpointError(f"{config_path} is not a vt_slac policy config: {error}") from None
    try:
        policy = VTSlacPolicy.from_pretrained(str(directory))
    except RuntimeError as error:  # CheckpointMismatchError: names the missing / unexpected tensors
        raise CheckpointError(_first_lines(error)) from None
    except Exception as error:  # draccus / json errors in config.json
        raise CheckpointError(f"{config_path} is not a vt_slac policy config (encoder {encoder!r}): "
                              f"{_first_lines(error)}") from None
    slac = policy.slac.to(device)
    object.__setattr__(slac, "_vt_policy", policy)
    return slac


def _first_lines(error: BaseException, lines: int = 3) -> str:
    return " ".join(str(error).splitlines()[:lines])[:600]
