"""Imports flow one way: envs know nothing of policies, the learning core knows nothing of robosuite."""

import subprocess
import sys

import pytest


def _modules_after_import(module: str) -> set[str]:
    code = f"import sys, {module}; print('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return set(out.split())


@pytest.mark.parametrize(
    "module, forbidden",
    [
        ("vt_slac", {"robosuite", "mujoco", "lerobot", "vt_robosuite"}),
        ("vt_robosuite", {"torch", "vt_slac", "lerobot", "robosuite"}),  # registration alone stays light
        ("vt_robosuite.envs.gym_env", {"torch", "vt_slac", "lerobot", "lerobot_policy_vt_slac"}),
    ],
)
def test_import_direction(module, forbidden):
    loaded = {name.split(".")[0] for name in _modules_after_import(module)}
    assert not (loaded & forbidden), f"importing {module} pulled in {sorted(loaded & forbidden)}"


@pytest.mark.parametrize(
    "module, forbidden",
    [
        # the cards say what a policy or dataset is, from local files; moving files is hub.py's (which imports them)
        ("vt_robosuite.app.cards", {"vt_robosuite.app.hub", "vt_robosuite.app.trainer", "torch"}),
        # what a card says is read from files; how it looks is the cards' own
        ("vt_robosuite.app.card_facts", {"vt_robosuite.app.cards", "vt_robosuite.app.hub", "huggingface_hub", "torch"}),
        # a run's report and its resumable state are the trainer's parts, not the other way round
        ("vt_robosuite.app.report", {"vt_robosuite.app.trainer", "torch"}),
        ("vt_robosuite.app.run_state", {"vt_robosuite.app.trainer"}),
        ("vt_robosuite.app.progress", {"vt_robosuite.app.trainer", "torch"}),
        # the env's parts (controller, wrist readout, rendering, objects) know no learning code
        ("vt_robosuite.envs.base", {"torch", "vt_slac", "lerobot", "vt_robosuite.app"}),
        ("vt_robosuite.app.repo_ids", {"vt_robosuite.app.hub", "vt_robosuite.app.cards", "torch"}),
        ("vt_robosuite.app.dataset_info", {"vt_robosuite.app.hub", "vt_robosuite.app.cards", "torch", "lerobot"}),
        # the LeRobot env type needs nothing of the policy
        ("vt_robosuite.lerobot_env", {"vt_slac", "lerobot_policy_vt_slac"}),
    ],
)
def test_module_dependencies(module, forbidden):
    loaded = _modules_after_import(module)
    assert not (loaded & forbidden), f"importing {module} pulled in {sorted(loaded & forbidden)}"
