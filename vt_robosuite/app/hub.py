"""Hugging Face Hub helpers shared by `vt-slac push`, `vt-slac eval`, `vt-slac record --push-to-hub`.

- `resolve_pretrained_path(DIR_OR_HUB_ID)`: a local folder as is, or a Hub repo downloaded through the Hub cache
  (`snapshot_download`, so a second call and `HF_HUB_OFFLINE=1` reuse the cached copy).
- `push_policy(...)` / `push_dataset(...)`: create the repo, upload the files and a card in one commit.
- `collect_model_card_facts` / `render_model_card` / `render_dataset_card`: cards from the `vt_robosuite/app/hub_cards/` templates.
- Every Hub failure a user can fix (offline, unreachable endpoint, not logged in, no permission, no such repo or
  revision) surfaces as a `HubError` subclass whose message is one paragraph saying what to do. Commands catch
  `HubError`, print it, and exit with status 1.

The endpoint, token and cache are huggingface_hub's own settings (`HF_ENDPOINT`, `HF_TOKEN` or `hf auth login`,
`HF_HOME` / `HF_HUB_CACHE`, `HF_HUB_OFFLINE`), read when each call is made; nothing here caches them.
"""

from __future__ import annotations

import contextlib
import csv
import json
import shlex
import shutil
import tempfile
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Iterator

# The card templates are package data (vt_robosuite/app/hub_cards/), read through importlib.resources so that a
# wheel or any non-editable install finds them (tests/test_packaging.py builds the wheel and loads them from it).
CARDS = resources.files("vt_robosuite.app") / "hub_cards"
MODEL_CARD_TEMPLATE = CARDS / "model_card.md"
DATASET_CARD_TEMPLATE = CARDS / "dataset_card.md"
NOT_REPORTED = "not reported"
CARD_TAGS = ("robotics", "visuo-tactile", "slac")
DEFAULT_LICENSE = "apache-2.0"

# What `vt-slac push` uploads from a pretrained-policy folder (LeRobot's layout): the config, the weights, the
# training config LeRobot writes, and the policy processors (`policy_preprocessor.json`,
# `policy_preprocessor_step_0_normalizer_processor.safetensors`, `policy_postprocessor.json`, ...).
POLICY_REQUIRED_FILES = ("config.json", "model.safetensors")
POLICY_FILE_PATTERNS = ("config.json", "model.safetensors", "train_config.json",
                        "*processor*.json", "*processor*.safetensors")
CURVE_IMAGE_IN_REPO = "learning_curve.png"

# Where the card's numbers come from (see docs/hub.md). Files next to config.json win over the run folder's.
TRAIN_INFO_FILE = "train_info.json"
EVAL_SUMMARY_FILES = ("eval_summary.json", "eval.json", "eval_info.json")  # the last: what lerobot-eval writes
CURVE_FILES = ("curve.png", "learning_curve.png")
RUN_FILE = "run.json"  # vt-slac train's resolved config
RUN_SUMMARY_FILE = "summary.json"  # vt-slac train's end-of-run summary (counters, final_eval)
CHECKPOINT_MANIFEST = "manifest.json"  # vt-slac train's checkpoint manifest (meta: env_steps, task, ...)
METRICS_FILE = "metrics.csv"  # vt-slac train's learning curve, one row per evaluation
LEROBOT_TRAIN_CONFIG = "train_config.json"  # lerobot-train's resolved config
RUN_FOLDER_SEARCH_DEPTH = 3  # <run>/checkpoints/<step>/pretrained_model -> <run>
ONLINE_DATA = "none: collected online in the simulator by `vt-slac train`"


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

def check_repo_id(value: str, flag: str = "--repo-id", *, not_a_folder: bool = False) -> str:
    """`value` when it is a Hub repo id USER/NAME, else a UsageError naming `flag`, the value and the rule broken.

    The one check for every repo id that enters the app (record, push, a Hub id given to eval or record): it is
    huggingface_hub's own validator plus a required namespace. An id also names a folder
    (`$HF_LEROBOT_HOME/<id>`, the Hub cache), so `../x`, `a/b/c` or `/abs` must never pass. `not_a_folder`: the
    value could also have been a local folder, and the message says there is none.
    """
    from huggingface_hub.utils import HFValidationError, validate_repo_id

    from vt_robosuite.app.tasks import UsageError

    text = str(value)
    try:
        validate_repo_id(text)
        if text.count("/") != 1:
            raise HFValidationError(f"The namespace (a user or organisation) is missing, e.g. alice/{text}.")
    except HFValidationError as error:
        folder = "no such local folder, and " if not_a_folder else ""
        raise UsageError(f"{flag} {text!r}: {folder}not a Hub repo id of the form USER/NAME. {error}") from None
    return text


def is_hub_repo_id(value: str) -> bool:
    """Whether `check_repo_id` accepts `value`."""
    from vt_robosuite.app.tasks import UsageError

    try:
        check_repo_id(value)
    except UsageError:
        return False
    return True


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

    with hub_errors(repo_id, repo_type, "download", revision):
        return Path(snapshot_download(repo_id=repo_id, repo_type=repo_type, revision=revision,
                                      allow_patterns=allow_patterns))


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


# --- model card -------------------------------------------------------------------------------------------------------


@dataclass
class ModelCardFacts:
    """What a model card says about a checkpoint; None means the checkpoint's files did not report it."""

    policy_type: str | None = None
    task: str | None = None
    encoder: str | None = None
    env_steps: int | None = None
    gradient_updates: int | None = None
    wall_time_s: float | None = None
    hardware: str | None = None
    device: str | None = None
    seed: int | None = None
    dataset: str | None = None
    train_command: str | None = None
    eval_episodes: int | None = None
    eval_successes: int | None = None
    eval_success_rate: float | None = None
    eval_ci95: tuple[float, float] | None = None
    eval_command: str | None = None
    eval_flags: str | None = None  # `vt-slac eval` flags of the reported evaluation, rendered with the repo id
    curve_image: Path | None = None
    resolved_config: Path | None = None  # the run's full resolved config, uploaded beside the card
    image_size: int | None = None  # camera side the policy expects (lerobot-eval needs --env.camera_size)
    lerobot_format: bool = False  # config.json is LeRobot's (has input/output features): from_pretrained loads it
    sources: list[str] = field(default_factory=list)  # the files the facts came from, shown in the card


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _first(*values):
    return next((v for v in values if v not in (None, "")), None)


def _as_int(value) -> int | None:
    try:
        return int(float(value))
    except (TypeError, ValueError):
        return None


def _as_float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def find_run_folder(policy_dir: Path) -> Path | None:
    """The training run a pretrained-policy folder belongs to: itself or the nearest of its 3 parents holding
    `run.json` or `metrics.csv` (vt-slac train lays out <run>/checkpoints/<step>/pretrained_model); None if none."""
    policy_dir = Path(policy_dir).resolve()
    for candidate in [policy_dir, *policy_dir.parents][: RUN_FOLDER_SEARCH_DEPTH + 1]:
        if (candidate / RUN_FILE).is_file() or (candidate / METRICS_FILE).is_file():
            return candidate
    return None


def collect_model_card_facts(policy_dir: Path) -> ModelCardFacts:
    """Read what a checkpoint reports about itself; see docs/hub.md. All files are optional but config.json, and an
    earlier source wins over a later one for the same fact:

    1. `train_info.json` next to config.json, then in the run folder: {task, encoder, env_steps, gradient_updates,
       wall_time_s, hardware, device, seed, dataset, train_command}. The explicit way to state any fact.
    2. `config.json` (LeRobot policy config): `type`, `encoder`, `device`.
    3. `train_config.json` next to config.json (lerobot-train): dataset.repo_id, env.task, seed; the gradient
       updates are the checkpoint folder's name (`<out>/checkpoints/000500/pretrained_model`).
    4. `../manifest.json` (a vt-slac train checkpoint): meta.env_steps / task / encoder / seed of this checkpoint.
    5. The run folder (`find_run_folder`): `run.json` (task, encoder, seed, device); `summary.json` (end of run:
       counters, final_eval, hardware) and the `metrics.csv` row, each only when its env_steps are this
       checkpoint's, so an earlier checkpoint never borrows the final numbers.
    6. Evaluation: `eval_summary.json` / `eval.json` next to config.json, else in the run folder: {task, episodes,
       successes, success_rate, success_ci95 or ci95 [low, high] (or ci_low / ci_high), command}; else the
       matching summary.json final_eval or metrics.csv row.
    7. Learning curve: `curve.png` / `learning_curve.png` next to config.json, else in the run folder.

    Nothing is estimated: a value no file reports stays None and the card prints "not reported". The 95% interval
    is the one a file reports, or the Wilson interval of the reported successes and episodes.
    """
    policy_dir = Path(policy_dir)
    facts = ModelCardFacts()

    def take(source: Path, **values):
        used = False
        for name, value in values.items():
            if value not in (None, "") and getattr(facts, name) in (None, ""):
                setattr(facts, name, value)
                used = True
        if used and str(source) not in facts.sources:
            facts.sources.append(str(source))

    run_dir = find_run_folder(policy_dir)
    folders = [policy_dir] + ([run_dir] if run_dir is not None and run_dir != policy_dir.resolve() else [])

    for folder in folders:
        if (info := _read_json(folder / TRAIN_INFO_FILE)) is not None:
            take(folder / TRAIN_INFO_FILE, task=info.get("task"), encoder=info.get("encoder"),
                 env_steps=_as_int(info.get("env_steps")), gradient_updates=_as_int(info.get("gradient_updates")),
                 wall_time_s=_as_float(info.get("wall_time_s")), hardware=info.get("hardware"),
                 device=info.get("device"), seed=_as_int(info.get("seed")), dataset=info.get("dataset"),
                 train_command=info.get("train_command"))
    config = _read_json(policy_dir / "config.json") or {}
    facts.lerobot_format = "input_features" in config and "output_features" in config
    take(policy_dir / "config.json", policy_type=config.get("type"),
         encoder=_first(config.get("encoder"), (config.get("slac") or {}).get("encoder")), device=config.get("device"),
         image_size=_as_int(_first(config.get("image_size"), (config.get("slac") or {}).get("image_size"))))
    if (lerobot := _read_json(policy_dir / LEROBOT_TRAIN_CONFIG)) is not None:
        # lerobot-train names each checkpoint folder by its optimizer step (<out>/checkpoints/000500/pretrained_model);
        # the config's `steps` is the planned total, not this checkpoint's.
        step_folder = policy_dir.resolve().parent.name
        take(policy_dir / LEROBOT_TRAIN_CONFIG, dataset=(lerobot.get("dataset") or {}).get("repo_id"),
             task=(lerobot.get("env") or {}).get("task"), seed=_as_int(lerobot.get("seed")),
             gradient_updates=int(step_folder) if step_folder.isdigit() else None)
    manifest_path = policy_dir.resolve().parent / CHECKPOINT_MANIFEST
    if (manifest := _read_json(manifest_path)) is not None and isinstance(manifest.get("meta"), dict):
        meta = manifest["meta"]
        take(manifest_path, env_steps=_as_int(meta.get("env_steps")), task=meta.get("task"),
             encoder=meta.get("encoder"), seed=_as_int(meta.get("seed")))

    def same_checkpoint(env_steps) -> bool:
        return facts.env_steps is None or _as_int(env_steps) == facts.env_steps

    matched_eval: tuple[Path, dict] | None = None  # the run's own evaluation at this checkpoint, if any
    if run_dir is not None:
        if (run := _read_json(run_dir / RUN_FILE)) is not None:
            take(run_dir / RUN_FILE, task=run.get("task"), encoder=run.get("encoder"), seed=_as_int(run.get("seed")),
                 device=run.get("device"), hardware=run.get("hardware"), dataset=run.get("dataset") or ONLINE_DATA,
                 train_command=_vt_train_command(run), resolved_config=run_dir / RUN_FILE)
        summary = _read_json(run_dir / RUN_SUMMARY_FILE)
        counters = (summary or {}).get("counters") or {}
        if summary is not None and same_checkpoint(counters.get("env_steps")):
            take(run_dir / RUN_SUMMARY_FILE, env_steps=_as_int(counters.get("env_steps")),
                 gradient_updates=_as_int(counters.get("model_updates")),
                 wall_time_s=_as_float(counters.get("wall_time_s")), hardware=summary.get("hardware"))
            final = summary.get("final_eval")
            if isinstance(final, dict) and same_checkpoint(final.get("env_steps")):
                matched_eval = (run_dir / RUN_SUMMARY_FILE, final)
        if (run_dir / METRICS_FILE).is_file():
            with open(run_dir / METRICS_FILE, newline="") as handle:
                rows = [r for r in csv.DictReader(handle) if same_checkpoint(r.get("env_steps"))]
            if rows:
                row = rows[-1]
                take(run_dir / METRICS_FILE, env_steps=_as_int(row.get("env_steps")),
                     gradient_updates=_as_int(row.get("model_updates")), wall_time_s=_as_float(row.get("wall_time_s")))
                if matched_eval is None and row.get("eval_success_rate") not in (None, ""):
                    rate, episodes = _as_float(row["eval_success_rate"]), _as_int(row.get("eval_episodes"))
                    matched_eval = (run_dir / METRICS_FILE, {
                        "success_rate": rate, "episodes": episodes,
                        "successes": round(rate * episodes) if rate is not None and episodes else None})

    for folder in folders:
        found = next(((folder / n, _eval_summary(d)) for n in EVAL_SUMMARY_FILES
                      if (d := _read_json(folder / n)) is not None), None)
        if found is not None:
            _take_eval(facts, *found, take)
            break
    if facts.eval_success_rate is None and matched_eval is not None:
        _take_eval(facts, *matched_eval, take)
    for folder in folders:
        image = next((folder / n for n in CURVE_FILES if (folder / n).is_file()), None)
        if image is not None:
            take(image, curve_image=image)
            break
    return facts


def _vt_train_command(run: dict) -> str | None:
    """The `vt-slac train` command that rebuilds a run.json: its flags plus a `--set` for every schedule or SLAC
    field that differs from what those flags alone resolve to (asked of the app's own `build_run_config`)."""
    if not all(run.get(k) not in (None, "") for k in ("task", "encoder", "seed", "preset")):
        return None
    schedule = run.get("schedule") or {}
    words = ["vt-slac", "train", "--task", run["task"], "--encoder", run["encoder"], "--seed", str(run["seed"]),
             "--preset", run["preset"]]
    if schedule.get("total_env_steps"):
        words += ["--steps", str(schedule["total_env_steps"])]
    if run.get("device"):
        words += ["--device", run["device"]]
    if run.get("wandb"):
        words.append("--wandb")
    try:
        from vt_robosuite.app.run_config import build_run_config

        base = json.loads(build_run_config(run["task"], run["encoder"], int(run["seed"]), run["preset"],
                                           run.get("device") or "cpu", schedule.get("total_env_steps")).to_json())
    except Exception:  # an older or newer run.json than this app understands: the flags alone, run.json has the rest
        return shlex.join(words)
    for section in ("schedule", "slac"):
        for key, value in sorted((run.get(section) or {}).items()):
            if key not in ("total_env_steps", "slac_overrides", "encoder") and base[section].get(key) != value:
                words += ["--set", f"{section}.{key}={_flag_value(value)}"]
    return shlex.join(words)


def _flag_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def _eval_summary(data: dict) -> dict:
    """An evaluation summary in the card's terms; lerobot-eval's `eval_info.json` gives `overall.pc_success` (a
    percentage) and `overall.n_episodes`, and the per-episode `successes` under `per_task`."""
    overall = data.get("overall")
    if not isinstance(overall, dict) or "pc_success" not in overall:
        return data
    per_episode = [s for task in data.get("per_task") or [] for s in (task.get("metrics") or {}).get("successes", [])]
    episodes = _as_int(overall.get("n_episodes")) or len(per_episode) or None
    successes = sum(bool(s) for s in per_episode) if per_episode and len(per_episode) == episodes else None
    return {"episodes": episodes, "successes": successes, "success_rate": _as_float(overall["pc_success"]) / 100}


def _take_eval(facts: ModelCardFacts, source: Path, summary: dict, take) -> None:
    episodes = _as_int(_first(summary.get("episodes"), summary.get("n_episodes")))
    successes = _as_int(summary.get("successes"))
    rate = _as_float(summary.get("success_rate"))
    if rate is None and successes is not None and episodes:
        rate = successes / episodes
    interval = _first(summary.get("success_ci95"), summary.get("ci95"))
    if isinstance(interval, (list, tuple)) and len(interval) == 2:
        interval = (float(interval[0]), float(interval[1]))
    elif summary.get("ci_low") is not None and summary.get("ci_high") is not None:
        interval = (float(summary["ci_low"]), float(summary["ci_high"]))
    elif successes is not None and episodes:
        interval = _wilson(successes, episodes)
    else:
        interval = None
    take(source, task=summary.get("task"), eval_episodes=episodes, eval_successes=successes,
         eval_success_rate=rate, eval_ci95=interval, eval_command=summary.get("command"),
         eval_flags=_vt_eval_flags(summary))


def _vt_eval_flags(summary: dict) -> str | None:
    """The `vt-slac eval` flags that produced a `vt-slac eval --json` summary (it records task, episodes, seed and
    occlusion); the card puts them after `--policy.path <repo id>`."""
    if not all(summary.get(k) not in (None, "") for k in ("policy", "task", "episodes", "seed")):
        return None
    words = ["--task", str(summary["task"]), "--episodes", str(summary["episodes"]), "--seed", str(summary["seed"])]
    if summary.get("occlusion") not in (None, "", "default"):
        words += ["--occlusion", str(summary["occlusion"])]
    return shlex.join(words)


def _wilson(successes: int, trials: int) -> tuple[float, float]:
    from vt_robosuite.app.stats import wilson_interval  # the app's one home for the interval

    return wilson_interval(successes, trials)


def _or_not_reported(value, fmt: str = "{}") -> str:
    return NOT_REPORTED if value in (None, "") else fmt.format(value)


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return NOT_REPORTED
    hours, rest = divmod(int(round(seconds)), 3600)
    if hours:
        return f"{hours} h {rest // 60:02d} min"
    return f"{rest // 60} min {rest % 60:02d} s" if rest >= 60 else f"{rest} s"


# How a reader installs what the card's commands need: the policy plugin and the env plugin (with the tasks), into
# an environment that has LeRobot 0.6.x or gets it from these packages' pins. uv, not plain pip: robosuite 1.5.2 pins
# mink==0.0.5 (numpy<2) against LeRobot's numpy>=2, and only uv can override a dependency's pin (overrides.txt).
INSTALL_COMMAND = "pip install uv && uv pip install ./policies ./lerobot_env . --overrides overrides.txt"
LEROBOT_EVAL_EPISODES, LEROBOT_EVAL_BATCH = 50, 10  # the card's lerobot-eval command: 50 episodes, 10 envs at once


def lerobot_eval_command(repo_id: str, task: str, image_size: int | None) -> str:
    """The exact `lerobot-eval` command that evaluates a vt_slac checkpoint in its task (the camera size the
    policy was trained on, parallel envs)."""
    return (f"lerobot-eval --policy.path={repo_id} --env.type=vt_robosuite --env.task={task} "
            + (f"--env.camera_size={image_size} " if image_size else "")
            + f"--eval.n_episodes={LEROBOT_EVAL_EPISODES} --eval.batch_size={LEROBOT_EVAL_BATCH} --policy.device=cpu")


def _eval_results(facts: ModelCardFacts) -> list | None:
    """The model-index entry, complete or absent: a success rate with the simulated task it was measured in and how
    (episodes, command). No entry when either the rate or the task is not reported."""
    from huggingface_hub import EvalResult

    if facts.eval_success_rate is None or not facts.task:
        return None
    from vt_robosuite import TASK_IDS

    simulator = "robosuite/MuJoCo" if facts.task in TASK_IDS else "numpy (the ToyReach toy task)"
    protocol = {"simulator": simulator, "episodes": facts.eval_episodes}
    command = facts.eval_command or (f"vt-slac eval {facts.eval_flags}" if facts.eval_flags else None)
    if command:
        protocol["command"] = command
    return [EvalResult(task_type="robotics", task_name=f"simulated robot manipulation: {facts.task}",
                       dataset_type="vt_robosuite", dataset_name=f"vt_robosuite/{facts.task} (simulated rollouts)",
                       dataset_config=facts.task, dataset_split="evaluation episodes",
                       dataset_args={k: v for k, v in protocol.items() if v is not None},
                       metric_type="success_rate", metric_name="success rate",
                       metric_value=round(facts.eval_success_rate, 4))]


def render_model_card(facts: ModelCardFacts, repo_id: str, *, license: str = DEFAULT_LICENSE,
                      uploaded: list[str] | None = None, template: Traversable = MODEL_CARD_TEMPLATE,
                      tags: list[str] | tuple[str, ...] = ()):
    """A `huggingface_hub.ModelCard` from `hub_cards/model_card.md` (package data) with the metadata the Hub indexes."""
    from huggingface_hub import ModelCard, ModelCardData

    tags = list(dict.fromkeys([*CARD_TAGS, "lerobot", "vt_robosuite", *( [facts.task] if facts.task else []),
                               *([f"encoder-{facts.encoder}"] if facts.encoder else []), *tags]))
    card_data = ModelCardData(
        license=license, library_name="lerobot", pipeline_tag="robotics", tags=tags,
        datasets=[facts.dataset] if facts.dataset and is_hub_repo_id(facts.dataset) else None,
        model_name=repo_id.split("/")[-1], eval_results=_eval_results(facts),
    )
    if facts.eval_ci95 is not None:
        card_data.success_rate_ci95 = [round(facts.eval_ci95[0], 4), round(facts.eval_ci95[1], 4)]
    success = NOT_REPORTED
    if facts.eval_success_rate is not None:
        success = f"{facts.eval_success_rate:.0%}"
        if facts.eval_successes is not None and facts.eval_episodes:
            success += f" ({facts.eval_successes}/{facts.eval_episodes} episodes)"
        elif facts.eval_episodes:
            success += f" over {facts.eval_episodes} episodes"
        success += (f", 95% interval {facts.eval_ci95[0]:.0%} to {facts.eval_ci95[1]:.0%}"
                    if facts.eval_ci95 else ", 95% interval not reported")
    task = facts.task or "<TASK>"
    context = dict(
        repo_id=repo_id,
        policy_type=_or_not_reported(facts.policy_type),
        task=_or_not_reported(facts.task),
        encoder=_or_not_reported(facts.encoder),
        env_steps=_or_not_reported(facts.env_steps, "{:,}"),
        gradient_updates=_or_not_reported(facts.gradient_updates, "{:,}"),
        wall_time=_duration(facts.wall_time_s),
        hardware=_or_not_reported(facts.hardware),
        device=_or_not_reported(facts.device),
        seed=_or_not_reported(facts.seed),
        dataset=_or_not_reported(facts.dataset),
        success=success,
        curve_image=CURVE_IMAGE_IN_REPO if facts.curve_image is not None else None,
        train_command=facts.train_command,
        resolved_config=facts.resolved_config.name if facts.resolved_config is not None else None,
        eval_command=facts.eval_command or (f"vt-slac eval --policy.path {repo_id} {facts.eval_flags}"
                                            if facts.eval_flags else None),
        vt_eval_command=f"vt-slac eval --policy.path {repo_id} --task {task}",
        lerobot_format=facts.lerobot_format,
        lerobot_eval_command=lerobot_eval_command(repo_id, task, facts.image_size),
        install_command=INSTALL_COMMAND,
        lerobot_eval_episodes=LEROBOT_EVAL_EPISODES,
        lerobot_eval_batch=LEROBOT_EVAL_BATCH,
        license=license,
        uploaded=uploaded or [],
        sources=facts.sources,
    )
    return ModelCard.from_template(card_data, template_str=template.read_text(encoding="utf-8"), **context)


def lerobot_train_model_card(policy_config, dataset_repo_id: str | None, *, license: str | None = None,
                             tags: list[str] | None = None, cfg=None, dataset_meta=None):
    """The card `lerobot-train --policy.push_to_hub` uploads for a vt_slac policy (`VTSlacPolicy.generate_model_card`
    calls this): the same template as `vt-slac push`, from what lerobot-train knows at the end of its run (its
    config, which it uploads as train_config.json beside the card, and the dataset's metadata)."""
    from vt_robosuite.envs.registration import TASK_DESCRIPTIONS

    task = getattr(getattr(cfg, "env", None), "task", None)
    if task is None and dataset_meta is not None:  # an offline run: the dataset's instruction names its task
        by_description = {description: task_id for task_id, description in TASK_DESCRIPTIONS.items()}
        found = {by_description.get(str(t)) for t in dataset_meta.tasks.index}
        task = found.pop() if len(found) == 1 else None
    facts = ModelCardFacts(
        policy_type=policy_config.type, task=task, encoder=getattr(policy_config, "encoder", None),
        gradient_updates=getattr(cfg, "steps", None), device=policy_config.device,
        seed=getattr(cfg, "seed", None), dataset=dataset_repo_id, image_size=getattr(policy_config, "image_size", None),
        lerobot_format=True,
        train_command=(f"hf download {policy_config.repo_id} {LEROBOT_TRAIN_CONFIG} --local-dir .\n"
                       f"lerobot-train --config_path={LEROBOT_TRAIN_CONFIG}")
        if cfg is not None and getattr(policy_config, "repo_id", None) else None,
        resolved_config=Path(LEROBOT_TRAIN_CONFIG) if cfg is not None else None,
    )
    repo_id = getattr(policy_config, "repo_id", None) or f"USER/{policy_config.type}"
    return render_model_card(facts, repo_id, license=license or DEFAULT_LICENSE, tags=tags or ())


# --- dataset card -----------------------------------------------------------------------------------------------------


def read_dataset_info(root: Path) -> dict:
    """`meta/info.json` of a LeRobotDataset folder (fps, episodes, frames, features, codebase_version, ...)."""
    path = Path(root) / "meta" / "info.json"
    info = _read_json(path)
    if info is None:
        raise FileNotFoundError(f"{root} is not a LeRobotDataset folder: {path} is missing or unreadable")
    return info


def dataset_tasks(root: Path) -> list[str]:
    """The task strings of a LeRobotDataset folder (`meta/tasks.parquet`), in index order; [] if unreadable."""
    try:
        import pandas as pd

        return [str(t) for t in pd.read_parquet(Path(root) / "meta" / "tasks.parquet").index]
    except Exception:  # an older layout or no tasks file: the card says "not reported"
        return []


def render_dataset_card(root: Path, repo_id: str, *, license: str = DEFAULT_LICENSE, task: str | None = None,
                        record_command: str | None = None, tags: tuple[str, ...] = (),
                        template: Traversable = DATASET_CARD_TEMPLATE):
    """A `huggingface_hub.DatasetCard` from `hub_cards/dataset_card.md` for a LeRobotDataset folder."""
    from huggingface_hub import DatasetCard, DatasetCardData

    info = read_dataset_info(root)
    features = [
        {"name": name, "dtype": spec.get("dtype", "?"), "shape": tuple(spec.get("shape") or ()),
         "names": spec.get("names") if isinstance(spec.get("names"), list) else None}
        for name, spec in (info.get("features") or {}).items()
    ]
    card_data = DatasetCardData(
        license=license, task_categories=["robotics"],
        tags=list(dict.fromkeys([*CARD_TAGS, "LeRobot", "vt_robosuite", *([task] if task else []), *tags])),
        configs=[{"config_name": "default", "data_files": "data/*/*.parquet"}],
    )
    instruction = next(iter(dataset_tasks(root)), None)
    context = dict(
        repo_id=repo_id,
        task=_or_not_reported(task),
        task_id=task or "<TASK>",
        instruction=_or_not_reported(instruction),
        fps=_or_not_reported(info.get("fps")),
        episodes=_or_not_reported(info.get("total_episodes")),
        frames=_or_not_reported(info.get("total_frames")),
        robot_type=_or_not_reported(info.get("robot_type")),
        codebase_version=_or_not_reported(info.get("codebase_version")),
        features=features,
        record_command=record_command,
        license=license,
    )
    return DatasetCard.from_template(card_data, template_str=template.read_text(encoding="utf-8"), **context)
