"""The ``loopback_hub`` fixture: a LoopbackHub (hub_server.py) with two users, and huggingface_hub's client pointed
at it in this process and in the subprocesses a test starts."""

from __future__ import annotations

import pytest
from hub_server import LoopbackHub

USER = "alice"
WRITE_TOKEN = "hf_loopback_alice_write"
READ_TOKEN = "hf_loopback_alice_read"
OTHER_USER = "bob"
OTHER_TOKEN = "hf_loopback_bob_write"


def point_client_at(endpoint: str, hf_home, monkeypatch, token: str | None) -> None:
    """Aim huggingface_hub at `endpoint` with a fresh cache under `hf_home`, in this process and in subprocesses.

    huggingface_hub 1.33 reads HF_ENDPOINT, HF_HOME, HF_HUB_OFFLINE and HF_HUB_DISABLE_XET once, into
    `huggingface_hub.constants`, when it is first imported; the functions read those module attributes at call
    time (`HfApi()` copies `constants.ENDPOINT` when constructed, hence no module-level `HfApi` singleton may be
    used). So the constants are patched for this process and the variables set for child processes. The token is
    read from HF_TOKEN on every request.
    """
    import os

    from huggingface_hub import constants

    hf_home = str(hf_home)
    cache = os.path.join(hf_home, "hub")
    env = {"HF_ENDPOINT": endpoint, "HF_HOME": hf_home, "HF_HUB_CACHE": cache, "HF_HUB_DISABLE_XET": "1",
           "HF_HUB_DISABLE_TELEMETRY": "1", "HF_LEROBOT_HOME": os.path.join(hf_home, "lerobot"),
           "HF_HUB_DISABLE_PROGRESS_BARS": "1"}
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    for name in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "HUGGING_FACE_HUB_TOKEN", "HF_TOKEN"):
        monkeypatch.delenv(name, raising=False)
    if token is not None:
        monkeypatch.setenv("HF_TOKEN", token)
    patched = {
        "ENDPOINT": endpoint,
        "HUGGINGFACE_CO_URL_TEMPLATE": endpoint + "/{repo_id}/resolve/{revision}/{filename}",
        "HF_HOME": hf_home,
        "HF_HUB_CACHE": cache,
        "HUGGINGFACE_HUB_CACHE": cache,
        "HF_XET_CACHE": os.path.join(hf_home, "xet"),
        "HF_TOKEN_PATH": os.path.join(hf_home, "token"),
        "HF_STORED_TOKENS_PATH": os.path.join(hf_home, "stored_tokens"),
        "HF_HUB_OFFLINE": False,
        "HF_HUB_DISABLE_XET": True,
    }
    for name, value in patched.items():
        if hasattr(constants, name):
            monkeypatch.setattr(constants, name, value)


@pytest.fixture
def loopback_hub(tmp_path, monkeypatch):
    """A running LoopbackHub with users alice (write and read tokens) and bob; the client logged in as alice
    (HF_TOKEN = WRITE_TOKEN) with a fresh HF_HOME. Stopped at teardown."""
    hub = LoopbackHub({WRITE_TOKEN: (USER, "write"), READ_TOKEN: (USER, "read"),
                       OTHER_TOKEN: (OTHER_USER, "write")}).start()
    try:
        point_client_at(hub.url, tmp_path / "hf_home", monkeypatch, token=WRITE_TOKEN)
        yield hub
    finally:
        hub.stop()
