"""The Hub cards: the model card of a vt_slac policy and the dataset card of a `vt-slac record` dataset.

- `collect_model_card_facts(policy_dir)`: what the model card says, read from the policy folder and the run folder
  around it (docs/hub.md lists the files and which wins).
- `render_model_card` / `render_dataset_card`: the cards, from the templates in `vt_robosuite/app/hub_cards/`.
- `lerobot_train_model_card`: the card `lerobot-train --policy.push_to_hub` writes for a vt_slac policy.

No network here: `vt_robosuite.app.hub` uploads what these render.
"""

from __future__ import annotations

import csv
import json
import shlex
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from vt_robosuite.app.dataset_info import dataset_tasks, read_dataset_info
from vt_robosuite.app.repo_ids import is_hub_repo_id

# The card templates are package data (vt_robosuite/app/hub_cards/), read through importlib.resources so that a
# wheel or any non-editable install finds them (tests/test_packaging.py builds the wheel and loads them from it).
CARDS = resources.files("vt_robosuite.app") / "hub_cards"
MODEL_CARD_TEMPLATE = CARDS / "model_card.md"
DATASET_CARD_TEMPLATE = CARDS / "dataset_card.md"
NOT_REPORTED = "not reported"
CARD_TAGS = ("robotics", "visuo-tactile", "slac")
DEFAULT_LICENSE = "apache-2.0"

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
    from vt_robosuite.envs.registration import TASKS

    spec = TASKS.get(facts.task)
    simulator = "robosuite/MuJoCo" if spec is not None and spec.robosuite_class else "numpy (the ToyReach toy task)"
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
    from vt_robosuite.envs.registration import TASKS

    task = getattr(getattr(cfg, "env", None), "task", None)
    if task is None and dataset_meta is not None:  # an offline run: the dataset's instruction names its task
        by_description = {spec.description: task_id for task_id, spec in TASKS.items()}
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
