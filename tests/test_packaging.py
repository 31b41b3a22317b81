"""The wheels users install: `uv build --wheel` of the three distributions (offline: hatchling from uv's cache),
the card templates inside vt_robosuite's wheel, and the cards rendered from the installed (unpacked) layout rather
than from this checkout."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CARD_TEMPLATES = ("vt_robosuite/app/hub_cards/model_card.md", "vt_robosuite/app/hub_cards/dataset_card.md")


def _uv() -> list[str]:
    uv = os.environ.get("UV") or shutil.which("uv")  # `uv run` sets UV to its own executable
    if uv is None:
        pytest.skip("uv is not on PATH (the project is built and tested with uv)")
    return [uv]


@pytest.fixture(scope="module")
def wheels(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("wheels")
    # --offline: the build backend (hatchling) comes from uv's cache; a machine without network still builds
    result = subprocess.run([*_uv(), "build", "--wheel", "--all-packages", "--offline", "--out-dir", str(out)],
                            cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return {path.name.split("-")[0]: path for path in out.glob("*.whl")}


def test_each_distribution_builds_a_wheel_with_its_packages(wheels):
    assert set(wheels) == {"vt_robosuite", "lerobot_policy_vt_slac", "lerobot_env_vt_robosuite"}
    tops = {name: {entry.split("/")[0] for entry in zipfile.ZipFile(path).namelist() if "dist-info" not in entry}
            for name, path in wheels.items()}
    assert tops == {"vt_robosuite": {"vt_robosuite"}, "lerobot_policy_vt_slac": {"lerobot_policy_vt_slac", "vt_slac"},
                    "lerobot_env_vt_robosuite": {"lerobot_env_vt_robosuite"}}
    metadata = zipfile.ZipFile(wheels["lerobot_env_vt_robosuite"]).read(
        "lerobot_env_vt_robosuite-0.1.0.dist-info/METADATA").decode()
    assert "Name: lerobot_env_vt_robosuite" in metadata  # the prefix LeRobot's plugin loader matches
    assert "Requires-Dist: lerobot<0.7,>=0.6.1" in metadata


def test_the_wheel_carries_the_card_templates_and_renders_them_installed(wheels, tmp_path):
    wheel = zipfile.ZipFile(wheels["vt_robosuite"])
    assert set(CARD_TEMPLATES) <= set(wheel.namelist())
    installed = tmp_path / "site"
    wheel.extractall(installed)  # a pure-Python wheel unpacked is its installed layout
    code = (
        "import json, sys\n"
        "from vt_robosuite.app import cards\n"
        "card = cards.render_model_card(cards.ModelCardFacts(task='DoorOpen-v0', encoder='fusion'), 'alice/x')\n"
        "print(json.dumps({'cards': cards.__file__, 'model': 'alice/x' in card.text and 'lerobot-eval' in card.text,\n"
        "                  'dataset_template': 'visualize_dataset' in cards.DATASET_CARD_TEMPLATE.read_text()}))\n"
    )
    # the unpacked wheel first on the path, ahead of this checkout's editable install
    env = {**os.environ, "PYTHONPATH": str(installed)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert Path(report["cards"]).is_relative_to(installed), report["cards"]
    assert report["model"] and report["dataset_template"]


def test_the_pip_install_overrides_match_the_lock():
    """`overrides.txt` (for `uv pip install ... --overrides overrides.txt` into an existing environment) holds the
    same override as the uv project, so both install paths resolve mink alike."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["uv"]["override-dependencies"]
    lines = [line.strip() for line in (REPO / "overrides.txt").read_text().splitlines()]
    assert [line for line in lines if line and not line.startswith("#")] == project
