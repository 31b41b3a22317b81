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
    """The SLAC module of a pretrained folder, checked tensor by tensor against the architecture its config.json
    describes (LeRobot's loader alone would skip missing tensors, e.g. weights of another encoder)."""
    from lerobot_policy_vt_slac.modeling_vt_slac import VTSlacPolicy
    from safetensors import safe_open

    directory = Path(directory)
    config_path, weights_path = directory / CONFIG_FILE, directory / WEIGHTS_FILE
    for path in (config_path, weights_path):
        if not path.is_file():
            raise CheckpointError(f"policy file {path} is missing")
    try:
        with safe_open(str(weights_path), framework="pt") as handle:
            stored = {key: tuple(handle.get_slice(key).get_shape()) for key in handle.keys()}
    except Exception as error:  # safetensors raises several types for a truncated or foreign file
        raise CheckpointError(f"{weights_path} is not a readable safetensors file: {error}") from None
    try:
        encoder = json.loads(config_path.read_text()).get("encoder")
    except (json.JSONDecodeError, AttributeError) as error:
        raise CheckpointError(f"{config_path} is not a vt_slac policy config: {error}") from None
    try:
        policy = VTSlacPolicy.from_pretrained(str(directory), strict=False)
    except RuntimeError as error:  # e.g. size mismatches
        raise CheckpointError(f"{weights_path} does not match the model that {config_path} describes (encoder "
                              f"{encoder!r}): {_first_lines(error)}") from None
    except Exception as error:  # draccus / json errors in config.json
        raise CheckpointError(f"{config_path} is not a vt_slac policy config: {_first_lines(error)}") from None
    missing, unexpected, wrong = _compare(policy, stored)
    if missing or unexpected or wrong:
        raise CheckpointError(
            f"{weights_path} does not match the model that {config_path} describes (encoder "
            f"{policy.config.encoder!r}): {len(missing)} tensors missing {missing[:3]}, {len(unexpected)} "
            f"unexpected {unexpected[:3]}, {len(wrong)} of another shape {wrong[:3]}")
    slac = policy.slac.to(device)
    object.__setattr__(slac, "_vt_policy", policy)
    return slac


def _compare(policy, stored: dict) -> tuple[list, list, list]:
    """Tensors of `policy` absent from the file (an aliased tensor counts as present under any of its names),
    file tensors the policy does not have, and shape mismatches."""
    groups: dict = {}
    state = policy.state_dict()
    for name, tensor in state.items():
        groups.setdefault((tensor.data_ptr(), tuple(tensor.shape)) if tensor.numel() else name, []).append(name)
    missing = sorted(names[0] for names in groups.values() if not any(n in stored for n in names))
    unexpected = sorted(set(stored) - set(state))
    wrong = sorted(n for n in set(stored) & set(state) if tuple(state[n].shape) != stored[n])
    return missing, unexpected, wrong


def _first_lines(error: BaseException, lines: int = 3) -> str:
    return " ".join(str(error).splitlines()[:lines])[:600]
