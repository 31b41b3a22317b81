"""Hugging Face Hub helpers shared by `vt-slac push`, `vt-slac eval`, `vt-slac record --push-to-hub`.

- `resolve_pretrained_path(DIR_OR_HUB_ID)`: a local folder as is, or a Hub repo downloaded through the Hub cache
  (`snapshot_download`, so a second call and `HF_HUB_OFFLINE=1` reuse the cached copy).
- `push_policy(...)` / `push_dataset(...)`: create the repo, upload the files and a card in one commit.
- The cards themselves (what they say, from which files) are `vt_robosuite.app.cards`; repo ids are checked by
  `vt_robosuite.app.repo_ids`.
- Every Hub failure a user can fix (offline, unreachable endpoint, not logged in, no permission, no such repo or
  revision) surfaces as a `HubError` subclass whose message is one paragraph saying what to do. Commands catch
  `HubError`, print it, and exit with status 1.

The endpoint, token and cache are huggingface_hub's own settings (`HF_ENDPOINT`, `HF_TOKEN` or `hf auth login`,
`HF_HOME` / `HF_HUB_CACHE`, `HF_HUB_OFFLINE`), read when each call is made; nothing here caches them.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from vt_robosuite.app.card_facts import (
    CURVE_IMAGE_IN_REPO,
    RUN_FILE,
    ModelCardFacts,
    collect_model_card_facts,
    read_json_object,
)
from vt_robosuite.app.cards import DEFAULT_LICENSE, NOT_REPORTED, render_dataset_card, render_model_card
from vt_robosuite.app.dataset_info import read_dataset_info
from vt_robosuite.app.repo_ids import is_hub_repo_id

# What `vt-slac push` uploads from a pretrained-policy folder (LeRobot's layout): the config, the weights, the
# training config LeRobot writes, and the policy processors (`policy_preprocessor.json`,
# `policy_preprocessor_step_0_normalizer_processor.safetensors`, `policy_postprocessor.json`, ...).
POLICY_REQUIRED_FILES = ("config.json", "model.safetensors")
POLICY_FILE_PATTERNS = ("config.json", "model.safetensors", "train_config.json",
                        "*processor*.json", "*processor*.safetensors")


# --- errors -----------------------------------------------------------------------------------------------------------


class HubError(RuntimeError):
    """A Hub operation failed for a reason the user can act on; `str(error)` is the advice, one paragraph."""


class HubOfflineError(HubError):
    """Offline mode is on, or the endpoint cannot be reached, and no cached copy can stand in."""


class HubAuthError(HubError):
    """401 / 403: not logged in, token rejected, or the token lacks the permission the operation needs."""


class HubNotFoundError(HubError):
    """404: the repo, revision or file does not exist (or is private and hidden from this token)."""


def _endpoint() -> str:
    from huggingface_hub import constants

    return constants.ENDPOINT


def _offline() -> bool:
    from huggingface_hub import constants

    return bool(constants.HF_HUB_OFFLINE)


def _has_token() -> bool:
    from huggingface_hub import get_token

    return get_token() is not None


def _chain(error: BaseException) -> Iterator[BaseException]:
    """The error and everything it was raised from (huggingface_hub often wraps the HTTP error it got)."""
    seen = set()
    while error is not None and id(error) not in seen:
        seen.add(id(error))
        yield error
        error = error.__cause__ or error.__context__


def _repo_url(repo_id: str, repo_type: str) -> str:
    return f"{_endpoint()}/{'datasets/' if repo_type == 'dataset' else ''}{repo_id}"


def explain_hub_error(error: BaseException, repo_id: str, repo_type: str = "model", action: str = "download",
                      revision: str | None = None) -> HubError | None:
    """The `HubError` that tells the user what to do about `error`, or None when it is not a Hub problem."""
    import httpx
    from huggingface_hub import errors as hf_errors

    what = f"{'dataset' if repo_type == 'dataset' else 'model'} repo '{repo_id}'"
    chain = list(_chain(error))
    http = next((e for e in chain if isinstance(e, hf_errors.HfHubHTTPError) and e.response is not None), None)
    status = http.response.status_code if http is not None else None
    server_says = (http.response.headers.get("X-Error-Message") if http is not None else None) or ""
    login = ("run `hf auth login` (or `huggingface-cli login`) or set HF_TOKEN to a token from "
             "https://huggingface.co/settings/tokens")

    if _offline() and any(isinstance(e, (hf_errors.OfflineModeIsEnabled, hf_errors.LocalEntryNotFoundError))
                          for e in chain):
        if action == "upload":
            return HubOfflineError(
                f"Cannot {action} {what}: HF_HUB_OFFLINE is set, so huggingface_hub makes no network requests. "
                "Unset HF_HUB_OFFLINE (or set it to 0) and try again.")
        return HubOfflineError(
            f"Cannot {action} {what}: HF_HUB_OFFLINE is set and the Hub cache holds no copy of it"
            f"{f' at revision {revision!r}' if revision else ''}. Unset HF_HUB_OFFLINE (or set it to 0) and run "
            "once with network access to fill the cache, or pass a local checkpoint folder instead of a Hub id.")
    if any(isinstance(e, hf_errors.RevisionNotFoundError) for e in chain):
        return HubNotFoundError(
            f"Cannot {action} {what}: it has no revision {revision or 'main'!r}. Check the branch, tag or commit "
            f"(`hf download {repo_id} --repo-type {repo_type} --revision ...`, or browse {_repo_url(repo_id, repo_type)}).")
    if any(isinstance(e, hf_errors.GatedRepoError) for e in chain):
        return HubAuthError(
            f"Cannot {action} {what}: it is gated. Request access on {_repo_url(repo_id, repo_type)}, then "
            f"{login}.")
    if status == 401:
        if not _has_token():
            return HubAuthError(
                f"Cannot {action} {what}: the Hub answered 401 (not authenticated). Either the repo is private, or it "
                f"does not exist{' yet' if action == 'upload' else ''}, and no token was sent: {login}. If you are "
                "logged in already, check the repo id (USER/NAME) for typos.")
        return HubAuthError(
            f"Cannot {action} {what}: the Hub answered 401 and did not accept your token ({server_says or 'no reason given'}). "
            f"It may be expired or revoked: {login} with a valid one. If the token is fine, check the repo id (USER/NAME).")
    if status == 403:
        need = "write" if action == "upload" else "read"
        return HubAuthError(
            f"Cannot {action} {what}: the Hub answered 403 ({server_says or 'forbidden'}). Your token lacks {need} "
            f"access to it: use a token with the '{need}' role for this namespace (create one at "
            "https://huggingface.co/settings/tokens and pass it with HF_TOKEN or `hf auth login`), or push to a "
            "repo under your own user name.")
    if any(isinstance(e, hf_errors.RemoteEntryNotFoundError) for e in chain):
        return HubNotFoundError(
            f"Cannot {action} {what}: a file is missing from it ({server_says or http}). A vt_slac checkpoint repo "
            f"needs {' and '.join(POLICY_REQUIRED_FILES)}; push one with `vt-slac push --policy.path DIR --repo-id "
            f"{repo_id}`.")
    if status == 404 or any(isinstance(e, hf_errors.RepositoryNotFoundError) for e in chain):
        return HubNotFoundError(
            f"Cannot {action} {what}: the Hub has no such repo ({_repo_url(repo_id, repo_type)} answered 404). Check "
            "the id (USER/NAME, case matters) and the repo type; a private repo shows only to its owner: if it is yours, "
            f"{login} as its owner.")
    if status is not None:
        return HubError(f"Cannot {action} {what}: the Hub at {_endpoint()} answered {status} "
                        f"({server_says or http}). Try again later; if it persists, check https://status.huggingface.co.")
    if any(isinstance(e, (httpx.ConnectError, httpx.TimeoutException, httpx.NetworkError,
                          hf_errors.LocalEntryNotFoundError, hf_errors.OfflineModeIsEnabled)) for e in chain):
        return HubOfflineError(
            f"Cannot {action} {what}: the Hub at {_endpoint()} cannot be reached and the cache holds no copy. "
            "Check your network connection or proxy, and HF_ENDPOINT if you set it; to work offline, download "
            "the repo once while online (then HF_HUB_OFFLINE=1 uses the cache) or pass a local folder.")
    return None


@contextlib.contextmanager
def hub_errors(repo_id: str, repo_type: str = "model", action: str = "download",
               revision: str | None = None) -> Iterator[None]:
    """Turn huggingface_hub / network exceptions raised inside the block into a `HubError` with advice."""
    try:
        yield
    except HubError:
        raise
    except Exception as error:
        explained = explain_hub_error(error, repo_id, repo_type, action, revision)
        if explained is None:
            raise
        raise explained from error


# --- pulling ----------------------------------------------------------------------------------------------------------

def resolve_pretrained_path(path_or_repo_id: str | Path, *, revision: str | None = None,
                            repo_type: str = "model", allow_patterns: list[str] | None = None) -> Path:
    """A local folder as is; otherwise download the Hub repo `USER/NAME` into the Hub cache and return that folder.

    Raises FileNotFoundError when the argument is neither an existing folder nor a Hub id, and a `HubError`
    subclass (with advice) when the Hub cannot provide it.
    """
    path = Path(path_or_repo_id).expanduser()
    if path.is_dir():
        return path
    if path.exists():
        raise FileNotFoundError(f"{path} is a file; pass the folder that holds {' and '.join(POLICY_REQUIRED_FILES)}")
    repo_id = str(path_or_repo_id)
    if not is_hub_repo_id(repo_id):
        raise FileNotFoundError(
            f"{repo_id!r} is neither an existing local folder nor a Hub repo id of the form USER/NAME")
    from huggingface_hub import snapshot_download

    try:
        with hub_errors(repo_id, repo_type, "download", revision):
            return Path(snapshot_download(repo_id=repo_id, repo_type=repo_type, revision=revision,
                                          allow_patterns=allow_patterns))
    except HubError as error:  # `data/demos` may be a mistyped folder as well as a repo id: say both
        raise type(error)(f"{error} (Read as a Hub repo id because there is no local folder {path.resolve()}.)") \
            from None


def download_policy(repo_id: str, revision: str | None = None) -> Path:
    """A policy repo's files in the Hub cache: what `vt-slac eval --policy.path USER/NAME` loads. The card, its
    curve image and `run.json` come too (small), so the caller can read the training task from `run.json`."""
    return resolve_pretrained_path(repo_id, revision=revision)


# --- pushing ----------------------------------------------------------------------------------------------------------


def _prepare_repo(api, repo_id: str, repo_type: str, private: bool | None, revision: str | None) -> None:
    api.create_repo(repo_id=repo_id, repo_type=repo_type, private=private, exist_ok=True)
    if revision and revision != "main":
        api.create_branch(repo_id=repo_id, repo_type=repo_type, branch=revision, exist_ok=True)


def upload_folder(folder: Path, repo_id: str, *, repo_type: str = "model", private: bool | None = None,
                  revision: str | None = None, commit_message: str, allow_patterns=None, ignore_patterns=None) -> str:
    """Create the repo (and branch) when missing, upload `folder` in one commit; returns the commit URL."""
    from huggingface_hub import HfApi

    api = HfApi()  # made per call: it reads HF_ENDPOINT / the token at construction
    with hub_errors(repo_id, repo_type, "upload", revision):
        _prepare_repo(api, repo_id, repo_type, private, revision)
        info = api.upload_folder(folder_path=str(folder), repo_id=repo_id, repo_type=repo_type, revision=revision,
                                 commit_message=commit_message, allow_patterns=allow_patterns,
                                 ignore_patterns=ignore_patterns)
    return str(info.commit_url)


def policy_files(policy_dir: Path) -> list[Path]:
    """The files `vt-slac push` uploads from a pretrained-policy folder (see POLICY_FILE_PATTERNS)."""
    policy_dir = Path(policy_dir)
    missing = [name for name in POLICY_REQUIRED_FILES if not (policy_dir / name).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{policy_dir} is not a pretrained policy folder: {', '.join(missing)} missing. Pass the folder written "
            "by `save_pretrained` (for a vt-slac run: <run>/checkpoints/<step>/pretrained_model).")
    config = read_json_object(policy_dir / "config.json")
    if not {"type", "input_features", "output_features"} <= set(config or {}):
        raise FileNotFoundError(
            f"{policy_dir / 'config.json'} is not a LeRobot policy config (type, input_features, output_features): "
            "pass a folder written by `save_pretrained` (vt-slac train and lerobot-train write them)")
    chosen = {p for pattern in POLICY_FILE_PATTERNS for p in policy_dir.glob(pattern) if p.is_file()}
    return sorted(chosen)


def stage_policy(policy_dir: Path, repo_id: str, staging: Path, *, license: str = DEFAULT_LICENSE,
                 dataset: str | None = None) -> ModelCardFacts:
    """Copy what `vt-slac push` uploads into `staging`: the policy files, the curve as learning_curve.png, the run's
    run.json, and README.md (the model card). No network. Returns the facts the card was rendered from."""
    policy_dir, staging = Path(policy_dir), Path(staging)
    files = policy_files(policy_dir)
    facts = collect_model_card_facts(policy_dir)
    if dataset:
        facts.dataset = dataset
    staging.mkdir(parents=True, exist_ok=True)
    for source in files:
        shutil.copy2(source, staging / source.name)
    if facts.curve_image is not None:
        shutil.copy2(facts.curve_image, staging / CURVE_IMAGE_IN_REPO)
    if facts.resolved_config is not None:
        shutil.copy2(facts.resolved_config, staging / RUN_FILE)
    uploaded = sorted([p.name for p in staging.iterdir()] + ["README.md"])
    render_model_card(facts, repo_id, license=license, uploaded=uploaded).save(staging / "README.md")
    return facts


def push_policy(policy_dir: Path, repo_id: str, *, private: bool | None = None, revision: str | None = None,
                license: str = DEFAULT_LICENSE, dataset: str | None = None) -> str:
    """Upload a pretrained policy folder with its model card (and learning curve); returns the commit URL."""
    with tempfile.TemporaryDirectory(prefix="vt-slac-push-") as staging:
        facts = stage_policy(policy_dir, repo_id, Path(staging), license=license, dataset=dataset)
        return upload_folder(Path(staging), repo_id, repo_type="model", private=private, revision=revision,
                             commit_message=f"Upload vt_slac policy ({facts.encoder or 'encoder ' + NOT_REPORTED}, "
                                            f"{facts.task or 'task ' + NOT_REPORTED}) with its model card")


def push_dataset(root: Path, repo_id: str, *, private: bool | None = None, revision: str | None = None,
                 license: str = DEFAULT_LICENSE, task: str | None = None, record_command: str | None = None,
                 tags: tuple[str, ...] = ()) -> str:
    """Upload a LeRobotDataset folder with a dataset card, tagged with its codebase version; returns the commit URL.

    The tag (e.g. `v3.0`) is what `LeRobotDataset(repo_id)` looks for when it downloads, as with LeRobot's own
    `push_to_hub`. `task` and `record_command` go into the card (helper: `vt-slac record` passes them).
    """
    from huggingface_hub import HfApi

    root = Path(root)
    info = read_dataset_info(root)
    card = render_dataset_card(root, repo_id, license=license, task=task, record_command=record_command, tags=tags)
    api = HfApi()
    with hub_errors(repo_id, "dataset", "upload", revision):
        _prepare_repo(api, repo_id, "dataset", private, revision)
        with tempfile.TemporaryDirectory(prefix="vt-slac-card-") as staging:
            card_path = Path(staging) / "README.md"
            card.save(card_path)
            # One commit: the dataset files (LeRobot never uploads its temporary `images/` folder) plus the card.
            from huggingface_hub import CommitOperationAdd

            operations = [CommitOperationAdd(path_in_repo=str(p.relative_to(root)), path_or_fileobj=str(p))
                          for p in sorted(root.rglob("*")) if p.is_file() and _dataset_file_wanted(p, root)]
            operations.append(CommitOperationAdd(path_in_repo="README.md", path_or_fileobj=str(card_path)))
            commit = api.create_commit(repo_id=repo_id, repo_type="dataset", operations=operations,
                                       revision=revision, commit_message=f"Upload LeRobotDataset ({task or 'task ' + NOT_REPORTED})")
        version = info.get("codebase_version")
        if version:
            from huggingface_hub.errors import RevisionNotFoundError

            with contextlib.suppress(RevisionNotFoundError):
                api.delete_tag(repo_id, tag=version, repo_type="dataset")
            api.create_tag(repo_id, tag=version, revision=revision or "main", repo_type="dataset")
    return str(commit.commit_url)


def _dataset_file_wanted(path: Path, root: Path) -> bool:
    parts = path.relative_to(root).parts
    return parts[0] not in ("images", ".cache") and path.name != "README.md" and not path.name.startswith(".")
