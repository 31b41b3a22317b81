"""Offline, unreachable, 401, 403 and 404: a typed error with one paragraph of advice, and exit 1 from the CLI."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
from hub_fixture import OTHER_USER, READ_TOKEN, USER, loopback_hub  # noqa: F401 - the fixture
from test_hub_push_pull import write_policy_files

from vt_robosuite.app import cli, hub


@pytest.fixture
def policy(tmp_path):
    folder = tmp_path / "policy"
    write_policy_files(folder)
    return folder


def push_cli(policy, repo_id, capsys) -> tuple[int, str]:
    code = cli.main(["push", "--policy.path", str(policy), "--repo-id", repo_id])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def test_offline_without_a_cached_copy(loopback_hub, monkeypatch):  # noqa: F811
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    with pytest.raises(hub.HubOfflineError, match="HF_HUB_OFFLINE is set and the Hub cache holds no copy") as err:
        hub.resolve_pretrained_path(f"{USER}/never-downloaded")
    assert "Unset HF_HUB_OFFLINE" in str(err.value)


def test_offline_push_says_to_unset_offline_mode(loopback_hub, monkeypatch, policy, capsys):  # noqa: F811
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", True)
    code, err = push_cli(policy, f"{USER}/anything", capsys)
    assert code == 1 and "HF_HUB_OFFLINE is set" in err and "Unset HF_HUB_OFFLINE" in err


def test_record_with_a_missing_hub_policy_exits_1_with_advice(loopback_hub, tmp_path, capsys):  # noqa: F811
    code = cli.main(["record", "--task", "ToyReach-v0", "--policy", f"{USER}/no-such-policy", "--episodes", "1",
                     "--repo-id", f"{USER}/rollouts", "--root", str(tmp_path / "rollouts"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err and f"{USER}/no-such-policy" in err


def test_unreachable_endpoint(loopback_hub, monkeypatch):  # noqa: F811
    from huggingface_hub import constants

    with socket.socket() as sock:  # a port nobody listens on once the socket is closed
        sock.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{sock.getsockname()[1]}"
    monkeypatch.setattr(constants, "ENDPOINT", dead)
    with pytest.raises(hub.HubOfflineError, match="cannot be reached") as err:
        hub.resolve_pretrained_path(f"{USER}/anything")
    assert dead in str(err.value) and "HF_ENDPOINT" in str(err.value)


def test_private_repo_without_a_token_asks_to_log_in(loopback_hub, monkeypatch, policy):  # noqa: F811
    hub.push_policy(policy, f"{USER}/secret", private=True)
    monkeypatch.delenv("HF_TOKEN")
    with pytest.raises(hub.HubAuthError) as err:
        hub.resolve_pretrained_path(f"{USER}/secret")
    message = str(err.value)
    assert "401" in message and "hf auth login" in message and "HF_TOKEN" in message
    assert "\n" not in message  # one paragraph


def test_push_without_a_token_exits_1_with_advice(loopback_hub, monkeypatch, policy, capsys):  # noqa: F811
    monkeypatch.delenv("HF_TOKEN")
    code, err = push_cli(policy, f"{USER}/new", capsys)
    assert code == 1 and "401" in err and "hf auth login" in err


def test_push_with_a_read_token_explains_the_missing_write_role(loopback_hub, monkeypatch, policy, capsys):  # noqa: F811
    hub.push_policy(policy, f"{USER}/existing")
    monkeypatch.setenv("HF_TOKEN", READ_TOKEN)
    code, err = push_cli(policy, f"{USER}/existing", capsys)
    assert code == 1 and "403" in err and "'write' role" in err
    # the refused upload left the client's keep-alive connection usable: reading still works
    assert (hub.resolve_pretrained_path(f"{USER}/existing") / "model.safetensors").is_file()


def test_push_into_someone_elses_namespace(loopback_hub, policy, capsys):  # noqa: F811
    code, err = push_cli(policy, f"{OTHER_USER}/not-mine", capsys)
    assert code == 1 and "403" in err and "your own user name" in err


def test_missing_repo_and_missing_revision(loopback_hub, policy):  # noqa: F811
    with pytest.raises(hub.HubNotFoundError, match="no such repo") as err:
        hub.resolve_pretrained_path(f"{USER}/does-not-exist")
    assert "check the id" in str(err.value).lower()
    # a mistyped relative folder reads as a repo id too: the message says there was no such folder either
    assert f"there is no local folder {Path.cwd() / USER / 'does-not-exist'}" in str(err.value)
    hub.push_policy(policy, f"{USER}/real")
    with pytest.raises(hub.HubNotFoundError, match="no revision 'v9'"):
        hub.resolve_pretrained_path(f"{USER}/real", revision="v9")


def test_push_of_a_folder_that_is_not_a_policy(loopback_hub, tmp_path, capsys):  # noqa: F811
    code, err = push_cli(tmp_path, f"{USER}/x", capsys)
    assert code == 2 and "config.json, model.safetensors missing" in err
    write_policy_files(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"type": "vt_slac", "encoder": "fusion"}))  # not LeRobot's
    code, err = push_cli(tmp_path, f"{USER}/x", capsys)
    assert code == 2 and "is not a LeRobot policy config" in err
    code, err = push_cli(tmp_path, "not-a-repo-id", capsys)
    assert code == 2 and "USER/NAME" in err
